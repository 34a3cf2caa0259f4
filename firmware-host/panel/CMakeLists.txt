# The live panel (issue 20, docs/panel.md): a web server inside `papilio run` with the page's
# static files and a JSON-RPC 2.0 API over a WebSocket. The API's handling (rpc.cpp) is pure and
# fuzzed (fuzz/panel_rpc_fuzz.cpp); the server and its threads sit beside it, on civetweb (Debian
# libcivetweb-dev: HTTP and WebSocket in one small C library, kept in Debian, built with WebSocket
# support); JSON through nlohmann-json (Debian nlohmann-json3-dev, header-only).
add_library(papilio_panel STATIC
  src/panel_link.cpp      # the loop's side: status out, controls in
  src/panel_server.cpp    # civetweb: files, the WebSocket, a writer thread per client
  src/panel_settings.cpp  # [panel], and the token file's checks
  src/rpc.cpp)            # the API: a frame in, a reply out
target_include_directories(papilio_panel PUBLIC include)
find_package(nlohmann_json 3.10 REQUIRED)
# By its header and library, not find_package: Debian 12's civetweb-targets.cmake names the server
# program /usr/bin/civetweb, which only the civetweb package installs, and fails without it.
find_path(PAPILIO_CIVETWEB_INCLUDE civetweb.h REQUIRED)
find_library(PAPILIO_CIVETWEB_LIBRARY NAMES civetweb REQUIRED)
add_library(papilio_civetweb INTERFACE)
target_include_directories(papilio_civetweb SYSTEM INTERFACE ${PAPILIO_CIVETWEB_INCLUDE})
target_link_libraries(papilio_civetweb INTERFACE ${PAPILIO_CIVETWEB_LIBRARY} ${CMAKE_DL_LIBS})
target_link_libraries(papilio_panel PUBLIC papilio_control papilio_show papilio_hal papilio_configfile
                      nlohmann_json::nlohmann_json PRIVATE papilio_civetweb spdlog::spdlog Threads::Threads)
