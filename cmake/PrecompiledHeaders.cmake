# Precompiled headers. Nearly every translation unit here parses the same heavy headers: the
# standard library, Eigen (the flight model's types are in most interfaces) and toml++ (through
# config/settings.hpp), and every test GoogleTest as well. Parsing them took 3 to 4 s of a typical 7 to 10 s
# compile, and CI builds the project three times (Release, ASan+UBSan, arm64). So they are compiled
# once per build, in two carriers, and every target reuses one (REUSE_FROM):
#   papilio_pch        libraries, programs, the hardware lab's programs, the benchmarks
#   papilio_pch_tests  the same plus GoogleTest, for the test programs (those linking GTest)
# The carriers are compiled with the same options as every target (the directory-wide ones of the
# top-level CMakeLists.txt). Per-target -D macros (PAPILIO_SOURCE_DIR, FMT_SHARED, ...) do not
# invalidate a header that never reads them; -Winvalid-pch reports one that is refused, and the
# compile still succeeds then, only slower. -DPAPILIO_PCH=OFF builds without them, which also shows
# a source that forgot an #include the precompiled header supplied.
option(PAPILIO_PCH "Precompile the standard library, Eigen, toml++ and GoogleTest headers once per build" ON)

set(PAPILIO_PCH_HEADERS
  <algorithm> <array> <atomic> <chrono> <cmath> <cstdint> <cstring> <filesystem> <fstream>
  <functional> <map> <memory> <mutex> <optional> <sstream> <string> <string_view> <thread> <vector>
  <Eigen/Core> <Eigen/Geometry> <toml++/toml.h>)

# What compiling those headers takes (include folders, and the -DTOML_SHARED_LIB=1 that Debian's
# shared toml++ adds as a compile option), and nothing to link: every reusing target gets it, so a header compiled
# with the carrier's macros is valid for it too.
add_library(papilio_pch_usage INTERFACE)
foreach(dep Eigen3::Eigen tomlplusplus::tomlplusplus)
  target_include_directories(papilio_pch_usage SYSTEM INTERFACE $<TARGET_PROPERTY:${dep},INTERFACE_INCLUDE_DIRECTORIES>)
  target_compile_definitions(papilio_pch_usage INTERFACE $<TARGET_PROPERTY:${dep},INTERFACE_COMPILE_DEFINITIONS>)
  target_compile_options(papilio_pch_usage INTERFACE $<TARGET_PROPERTY:${dep},INTERFACE_COMPILE_OPTIONS>)
endforeach()

# A carrier: an object library of one empty source that owns a precompiled header.
function(papilio_add_pch_carrier name)
  cmake_parse_arguments(arg "" "" "HEADERS;LINK" ${ARGN})
  set(src ${CMAKE_CURRENT_BINARY_DIR}/${name}.cpp)
  file(CONFIGURE OUTPUT ${src} CONTENT "// Owns the precompiled header (cmake/PrecompiledHeaders.cmake).\n")
  add_library(${name} OBJECT ${src})
  target_precompile_headers(${name} PRIVATE ${arg_HEADERS})
  target_link_libraries(${name} PRIVATE papilio_pch_usage ${arg_LINK})
  target_compile_options(${name} PRIVATE -Winvalid-pch)
endfunction()

# Every C++ target defined under `dirs` (recursively) reuses a carrier's header.
function(papilio_reuse_pch_in)
  if(NOT PAPILIO_PCH)
    return()
  endif()
  foreach(dir IN LISTS ARGN)
    get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
    foreach(t IN LISTS targets)
      get_target_property(type ${t} TYPE)
      if(t MATCHES "^papilio_pch" OR NOT type MATCHES "^(STATIC_LIBRARY|OBJECT_LIBRARY|EXECUTABLE)$")
        continue()
      endif()
      get_target_property(libs ${t} LINK_LIBRARIES)
      if(TARGET papilio_pch_tests AND "${libs}" MATCHES "GTest::")
        target_precompile_headers(${t} REUSE_FROM papilio_pch_tests)
      else()
        target_precompile_headers(${t} REUSE_FROM papilio_pch)
      endif()
      target_link_libraries(${t} PRIVATE papilio_pch_usage)
      target_compile_options(${t} PRIVATE -Winvalid-pch)
    endforeach()
    get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
    if(subdirs)
      papilio_reuse_pch_in(${subdirs})
    endif()
  endforeach()
endfunction()

if(PAPILIO_PCH)
  papilio_add_pch_carrier(papilio_pch HEADERS ${PAPILIO_PCH_HEADERS})
endif()
