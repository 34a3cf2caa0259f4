cmake_minimum_required(VERSION 3.25)
project(papilio VERSION 0.1.0 DESCRIPTION "Controller for kinetic butterfly sculptures" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# ISO mode keeps -ffp-contract=off, so the flight model is bit-reproducible for a given binary.
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(PAPILIO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PAPILIO_TSAN "Build with ThreadSanitizer, and only the test programs that start threads (tests/CMakeLists.txt)" OFF)
option(PAPILIO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PAPILIO_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(PAPILIO_WERROR "Treat compiler warnings as errors (CI's make test: WERROR=ON)" OFF)
option(PAPILIO_FUZZ "Build fuzz/'s targets for libFuzzer, everything instrumented (clang: the fuzz preset)" OFF)

# The presets build in unity mode (CMAKE_UNITY_BUILD: a target's sources compiled eight to a
# translation unit), with precompiled headers (cmake/PrecompiledHeaders.cmake): a clean Release
# build on 2 cores took 5m16 without either and 3m00 with both, and make test builds three times.
# Sources therefore keep their file-local names distinct within a target. For quick edit-compile
# cycles on one file, configure with -DCMAKE_UNITY_BUILD=OFF.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

add_compile_options(-Wall -Wextra -Wpedantic
  # Math functions never set errno here, which lets the compiler vectorise sqrt in the aero kernel.
  -fno-math-errno
  # No code here traps on FP exceptions; this lets the vectoriser if-convert selects. Values are unchanged.
  -fno-trapping-math
  # Lets `#pragma omp simd reduction` vectorise the per-triangle force sums; no OpenMP runtime.
  -fopenmp-simd)
if(PAPILIO_WERROR)
  # A precompiled header a target refuses stays a warning: that compile is only slower
  # (cmake/PrecompiledHeaders.cmake). `papilio` refuses it: ncursesw's pkg-config flags
  # (-D_DEFAULT_SOURCE -D_XOPEN_SOURCE=600) differ from the carrier's.
  add_compile_options(-Werror -Wno-error=invalid-pch)
endif()

if(PAPILIO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  # libstdc++'s own checks: ASan does not see an empty std::optional dereferenced, or operator[]
  # past a vector's size inside its capacity.
  add_compile_definitions(_GLIBCXX_ASSERTIONS)
  add_link_options(-fsanitize=address,undefined)
endif()
if(PAPILIO_TSAN)
  # ThreadSanitizer cannot share a process with ASan: its own preset (tsan), its own build tree.
  if(PAPILIO_SANITIZE)
    message(FATAL_ERROR "PAPILIO_TSAN and PAPILIO_SANITIZE exclude each other: configure the tsan and asan presets apart")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
if(PAPILIO_FUZZ)
  include(fuzz/instrument.cmake)  # before the precompiled headers: they take the same flags
endif()
include(cmake/PrecompiledHeaders.cmake)

add_subdirectory(configfile)
add_subdirectory(firmware-host/flight)
add_subdirectory(hal)
# The HAL's rooms: one folder of hal/ per backend. A servo-bus backend's CMakeLists.txt names its
# library with papilio_bus_backend(), and the papilio program links every one so named; its
# register_backends() goes on one line of firmware-host/app/src/config/backends.cpp
# (docs/architecture.md, "Adding a backend").
function(papilio_bus_backend target)
  set_property(GLOBAL APPEND PROPERTY PAPILIO_BUS_BACKENDS ${target})
endfunction()
file(GLOB papilio_hal_rooms ${PROJECT_SOURCE_DIR}/hal/*/CMakeLists.txt)
foreach(room_cmake IN LISTS papilio_hal_rooms)
  get_filename_component(room ${room_cmake} DIRECTORY)
  add_subdirectory(${room})
endforeach()
add_subdirectory(sim)
add_subdirectory(firmware-host/control)
add_subdirectory(firmware-host/show)
add_subdirectory(firmware-host/panel)
add_subdirectory(firmware-host/app)
# The .deb (install rules, CPack): `cmake --build <dir> --target package`.
include(packaging/deb.cmake)

if(PAPILIO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  if(PAPILIO_PCH)
    papilio_add_pch_carrier(papilio_pch_tests HEADERS ${PAPILIO_PCH_HEADERS} <gtest/gtest.h>
                            LINK GTest::gtest)
  endif()
  add_subdirectory(tests)
endif()
if(PAPILIO_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
# The fuzz targets: libFuzzer programs in the fuzz build, corpus replays (ctest) in every other.
add_subdirectory(fuzz)
papilio_reuse_pch_in(${PROJECT_SOURCE_DIR})
