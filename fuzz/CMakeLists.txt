# The fuzz targets (README.md): one per parser of outside bytes, each a source with
# LLVMFuzzerTestOneInput, its seed corpus in corpus/<target>/ and, where it helps, a dictionary
# in dict/<target>.dict. Built two ways:
#   - the fuzz build (PAPILIO_FUZZ, clang, the `fuzz` preset): libFuzzer programs
#     build-fuzz/bin/fuzz_<target>, which `make fuzz` runs (run.sh);
#   - every other build with the tests (Release, ASan+UBSan, arm64): the same source linked with
#     replay_main.cpp, replaying its committed corpus as the ctest test fuzz-replay.<target>, so a
#     parser that regresses on any corpus input fails in every preset.
add_custom_target(fuzz_targets)

function(papilio_fuzz_target name)
  cmake_parse_arguments(arg "" "" "SOURCES;LINK;INCLUDE" ${ARGN})
  if(NOT PAPILIO_FUZZ AND NOT PAPILIO_BUILD_TESTS)
    return()
  endif()
  set(exe fuzz_${name})
  add_executable(${exe} ${arg_SOURCES})
  target_link_libraries(${exe} PRIVATE ${arg_LINK})
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${arg_INCLUDE})
  if(PAPILIO_FUZZ)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzz_targets ${exe})
  else()
    target_sources(${exe} PRIVATE replay_main.cpp)
    add_test(NAME fuzz-replay.${name} COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz-replay.${name} PROPERTIES LABELS fuzz TIMEOUT 300)
  endif()
endfunction()

# The config loader and its section readers; the files papilio bench keeps; the trace behind plot.
papilio_fuzz_target(config SOURCES config_fuzz.cpp LINK papilio_app)
papilio_fuzz_target(bus_section SOURCES bus_section_fuzz.cpp LINK papilio_app)
papilio_fuzz_target(calibration SOURCES calibration_fuzz.cpp LINK papilio_app)
papilio_fuzz_target(bench_state SOURCES bench_state_fuzz.cpp LINK papilio_app)
papilio_fuzz_target(trace SOURCES trace_fuzz.cpp LINK papilio_app)
# The service's status file, as `papilio status` reads it.
papilio_fuzz_target(status SOURCES status_fuzz.cpp LINK papilio_app)
# What comes back from the servo boards: Modbus replies (through libmodbus), Maestro serial and USB
# replies, MCP2221A HID reports.
papilio_fuzz_target(modbus_reply SOURCES modbus_reply_fuzz.cpp LINK papilio_app papilio_modbus)
papilio_fuzz_target(maestro_reply SOURCES maestro_reply_fuzz.cpp LINK papilio_app papilio_maestro
                    INCLUDE ${PROJECT_SOURCE_DIR}/hal/maestro/src)
papilio_fuzz_target(mcp2221_reply SOURCES mcp2221_reply_fuzz.cpp LINK papilio_app papilio_pca9685
                    INCLUDE ${PROJECT_SOURCE_DIR}/hal/maestro/src)

# What a lighting console or show controller sends (docs/show-control.md): E1.31 (sACN) and
# Art-Net datagrams, through their decoders and the receiver's handling, and OSC messages.
papilio_fuzz_target(e131 SOURCES e131_fuzz.cpp LINK papilio_show)
papilio_fuzz_target(artnet SOURCES artnet_fuzz.cpp LINK papilio_show)
# OSC messages through liblo's deserialiser (liblo itself is not instrumented) and the address map.
papilio_fuzz_target(osc SOURCES osc_fuzz.cpp LINK papilio_show)

# What a live panel's client sends on its WebSocket (docs/panel.md): JSON-RPC 2.0 through the
# panel's handling, nlohmann-json's parser included (header-only, so instrumented too).
papilio_fuzz_target(panel_rpc SOURCES panel_rpc_fuzz.cpp LINK papilio_panel)

# The seed generator of the reply targets (not a test: its output is committed in corpus/).
if(PAPILIO_BUILD_TESTS AND NOT PAPILIO_FUZZ)
  add_executable(fuzz_make_seeds make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE papilio_app papilio_modbus papilio_maestro papilio_pca9685
                        papilio_maestro_device papilio_hid_models)
  target_include_directories(fuzz_make_seeds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/hal/maestro/src)
endif()
