# libgpiod >= 2 on Debian 12, whose own libgpiod is 1.6.3: the IMPORTED targets
#   papilio::gpiod2     the C library (libgpiod.a, static: no extra .so in the lab's guest or tests)
#   papilio::gpiodcxx2  its C++ bindings (libgpiodcxx.a), linking papilio::gpiod2
# from the folder scripts/fetch-libgpiod2.sh fills (bookworm-backports' libgpiod-dev, unpacked into
# the cache, never installed). Include it from any directory: the targets are GLOBAL.
#   PAPILIO_LIBGPIOD2        fetch at configure time when the folder is missing (default ON)
#   PAPILIO_LIBGPIOD2_DIR    the unpacked folder (default: the cache's libgpiod2/)
# Without it no target is defined and PAPILIO_LIBGPIOD2_MISSING says why, so a test that needs v2
# can fail with that reason instead of disappearing.
include_guard(GLOBAL)

option(PAPILIO_LIBGPIOD2 "Fetch libgpiod >= 2 at configure time (scripts/fetch-libgpiod2.sh)" ON)
if(DEFINED ENV{PAPILIO_CACHE_DIR})
  set(_papilio_cache "$ENV{PAPILIO_CACHE_DIR}")
elseif(DEFINED ENV{XDG_CACHE_HOME})
  set(_papilio_cache "$ENV{XDG_CACHE_HOME}/papilio")
else()
  set(_papilio_cache "$ENV{HOME}/.cache/papilio")
endif()
set(PAPILIO_LIBGPIOD2_DIR "${_papilio_cache}/libgpiod2" CACHE PATH "libgpiod >= 2, unpacked")

set(_fetch "${CMAKE_CURRENT_LIST_DIR}/../scripts/fetch-libgpiod2.sh")
set(_missing "")
if(NOT EXISTS "${PAPILIO_LIBGPIOD2_DIR}/READY")
  if(PAPILIO_LIBGPIOD2 AND NOT CMAKE_CROSSCOMPILING)
    message(STATUS "papilio: fetching libgpiod >= 2 (scripts/fetch-libgpiod2.sh)")
    execute_process(COMMAND "${_fetch}" RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(NOT _rc EQUAL 0)
      set(_missing "scripts/fetch-libgpiod2.sh failed: ${_err}")
    endif()
  else()
    set(_missing "${PAPILIO_LIBGPIOD2_DIR} is missing; run scripts/fetch-libgpiod2.sh (or configure with PAPILIO_LIBGPIOD2=ON)")
  endif()
endif()

set(_lib "${PAPILIO_LIBGPIOD2_DIR}/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}")
if(NOT _missing AND NOT EXISTS "${_lib}/libgpiod.a")
  set(_missing "${_lib}/libgpiod.a is missing (the fetched libgpiod-dev is for another architecture?)")
endif()

if(_missing)
  message(WARNING "papilio: no libgpiod >= 2: ${_missing}")
else()
  add_library(papilio::gpiod2 STATIC IMPORTED GLOBAL)
  set_target_properties(papilio::gpiod2 PROPERTIES
    IMPORTED_LOCATION "${_lib}/libgpiod.a"
    INTERFACE_INCLUDE_DIRECTORIES "${PAPILIO_LIBGPIOD2_DIR}/usr/include")
  add_library(papilio::gpiodcxx2 STATIC IMPORTED GLOBAL)
  set_target_properties(papilio::gpiodcxx2 PROPERTIES
    IMPORTED_LOCATION "${_lib}/libgpiodcxx.a"
    INTERFACE_LINK_LIBRARIES papilio::gpiod2)
  file(STRINGS "${PAPILIO_LIBGPIOD2_DIR}/VERSION" _version LIMIT_COUNT 1)
  message(STATUS "papilio: libgpiod v2 from ${PAPILIO_LIBGPIOD2_DIR}: ${_version}")
endif()
# A cache value holds one line: the fetch script's reason and fix, which take several, as one.
string(REGEX REPLACE "[ \t\r\n]+" " " _missing "${_missing}")
string(STRIP "${_missing}" _missing)
set(PAPILIO_LIBGPIOD2_MISSING "${_missing}" CACHE INTERNAL "why papilio::gpiod2 is not defined")
unset(_papilio_cache)
unset(_fetch)
unset(_lib)
unset(_missing)
