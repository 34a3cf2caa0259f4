include(GoogleTest)

# A cross build (the arm64 preset) runs its test programs under qemu-user (ctest and
# gtest_discover_tests prefix CMAKE_CROSSCOMPILING_EMULATOR); tests that start papilio themselves
# put it in front too (support/process.hpp, exec_program).
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  add_compile_definitions(PAPILIO_TEST_EMULATOR="${CMAKE_CROSSCOMPILING_EMULATOR}")
endif()

# Unit tests of the flight model (pure; no files, no clock).
add_executable(flight_tests
  unit/flight/maneuver_test.cpp
  unit/flight/aero_test.cpp
  unit/flight/noise_test.cpp
  unit/flight/target_test.cpp
  unit/flight/spline_test.cpp
  unit/flight/path_test.cpp
  unit/flight/wing_test.cpp
  unit/flight/model_test.cpp)
target_link_libraries(flight_tests PRIVATE papilio_flight GTest::gtest_main)
gtest_discover_tests(flight_tests DISCOVERY_TIMEOUT 60)

# The flock (docs/model.md §7): pure, but its worker pool starts threads (so it runs under TSan too).
add_executable(flock_tests unit/flock/flock_test.cpp)
target_link_libraries(flock_tests PRIVATE papilio_flight fmt::fmt GTest::gtest_main)
gtest_discover_tests(flock_tests DISCOVERY_TIMEOUT 60)

# Unit tests of the HAL's shared bus bookkeeping (failure tracking, rate-limited warnings) and of the
# threaded-bus base (ThreadedServoBus) with a fake device.
add_executable(hal_tests unit/hal/bus_bookkeeping_test.cpp unit/hal/threaded_servo_bus_test.cpp unit/hal/wire_log_test.cpp)
target_link_libraries(hal_tests PRIVATE papilio_hal GTest::gtest_main)
gtest_discover_tests(hal_tests DISCOVERY_TIMEOUT 60)

# Unit tests of the app layer: config, the trace writer, plot, motion.
add_executable(app_tests
  unit/app/config_test.cpp
  unit/app/flock_config_test.cpp
  unit/app/flock_tools_test.cpp
  unit/app/init_test.cpp
  unit/app/motion_test.cpp
  unit/app/plot_test.cpp
  unit/app/safety_notices_test.cpp
  unit/app/trace_test.cpp
  unit/app/config_surface_test.cpp)
target_link_libraries(app_tests PRIVATE papilio_app GTest::gtest_main)
target_compile_definitions(app_tests PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(app_tests DISCOVERY_TIMEOUT 60)

# End to end: the papilio binary as a user runs it.
add_executable(e2e_tests e2e/cli_test.cpp e2e/flight_e2e_test.cpp e2e/sculpture_e2e_test.cpp)
target_link_libraries(e2e_tests PRIVATE papilio_app GTest::gtest_main)
target_compile_definitions(e2e_tests PRIVATE
  PAPILIO_BINARY="$<TARGET_FILE:papilio>"
  PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(e2e_tests papilio)
gtest_discover_tests(e2e_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)

# Unit and property tests of the control layer and the sim backends.
add_executable(control_tests
  unit/control/bus_skew_test.cpp
  unit/control/supervisor_test.cpp
  unit/control/limiter_test.cpp
  unit/control/joint_test.cpp
  unit/control/loop_test.cpp
  unit/control/flock_loop_test.cpp
  unit/control/performer_test.cpp
  unit/control/safety_io_test.cpp
  unit/control/tracking_check_test.cpp
  unit/sim/sim_test.cpp)
target_link_libraries(control_tests PRIVATE papilio_app papilio_control papilio_sim GTest::gtest_main)
target_compile_definitions(control_tests PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(control_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-ControlLoopProperty.*" PROPERTIES TIMEOUT 900)
# The property tests check one property each over the same forty random flights, made once per
# process: one ctest test for the suite flies them once, where a test per property would fly them
# nine times. gtest still reports each property that fails by name.
add_test(NAME ControlLoopProperty COMMAND control_tests --gtest_filter=ControlLoopProperty.*)
set_tests_properties(ControlLoopProperty PROPERTIES TIMEOUT 900)

# The show-control inputs (issue 19, docs/show-control.md): the E1.31 and Art-Net decoders, a
# universe's holder, the control personality; OSC through liblo and the address map.
add_executable(show_tests
  unit/show/artnet_test.cpp
  unit/show/control_personality_test.cpp
  unit/show/direct_test.cpp
  unit/show/e131_test.cpp
  unit/show/osc_test.cpp
  unit/show/phase_lock_test.cpp
  unit/show/show_settings_test.cpp
  unit/show/show_inputs_test.cpp
  unit/show/universe_input_test.cpp)
target_link_libraries(show_tests PRIVATE papilio_show papilio_liblo GTest::gtest_main)
gtest_discover_tests(show_tests DISCOVERY_TIMEOUT 60)

# The live panel (issue 20, docs/panel.md): the JSON-RPC handling as a pure function and [panel];
# the server over loopback with hand-written WebSocket clients (a never-reader, a frame over the
# limit, no token, another site's page).
add_executable(panel_tests unit/panel/panel_rpc_test.cpp unit/panel/panel_server_test.cpp)
target_link_libraries(panel_tests PRIVATE papilio_panel GTest::gtest_main)
target_compile_definitions(panel_tests PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(panel_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

# The show-control inputs against OLA (olad with its E1.31 or Art-Net plugin, ola_streaming_client
# as the console), each test in a network namespace of its own; against liblo's oscsend; and
# ShowReceiver's sockets and thread over loopback.
add_executable(show_interop_tests integration/show/show_ola_test.cpp integration/show/show_receiver_test.cpp
  integration/show/sacn_sender_test.cpp)
target_link_libraries(show_interop_tests PRIVATE papilio_app GTest::gtest_main)
target_compile_definitions(show_interop_tests PRIVATE
  PAPILIO_BINARY="$<TARGET_FILE:papilio>"
  PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(show_interop_tests papilio)
gtest_discover_tests(show_interop_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Two hosts: a conductor and a node `papilio run`, each in a network namespace of its own, joined by
# a veth pair; their traces give the skew. Real time: label native-timing, run by the release
# preset only (CMakePresets.json says why).
add_executable(show_two_hosts_tests integration/show/show_two_hosts_test.cpp)
target_link_libraries(show_two_hosts_tests PRIVATE papilio_app GTest::gtest_main)
target_compile_definitions(show_two_hosts_tests PRIVATE
  PAPILIO_BINARY="$<TARGET_FILE:papilio>"
  PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(show_two_hosts_tests papilio)
gtest_discover_tests(show_two_hosts_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120 LABELS native-timing)

# Counts heap allocations in the steady-state tick (its own binary: it replaces operator new).
add_executable(alloc_tests alloc/alloc_test.cpp)
target_link_libraries(alloc_tests PRIVATE papilio_app papilio_control papilio_sim GTest::gtest_main)
target_compile_definitions(alloc_tests PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(alloc_tests DISCOVERY_TIMEOUT 60)

# Modbus RTU and TCP for real: papilio against its emulator over TCP loopback and pty pairs,
# fault injection, the watchdog, and third-party peers (pymodbus as a server, mbpoll as a client).
add_executable(modbus_tests
  integration/modbus/modbus_unit_test.cpp
  integration/modbus/modbus_run_test.cpp
  integration/modbus/modbus_faults_test.cpp
  integration/modbus/modbus_interop_test.cpp)
target_link_libraries(modbus_tests PRIVATE papilio_app papilio_modbus papilio_modbus_emulator GTest::gtest_main)
target_compile_definitions(modbus_tests PRIVATE
  PAPILIO_BINARY="$<TARGET_FILE:papilio>"
  PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(modbus_tests papilio)
gtest_discover_tests(modbus_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# The skew between buses in real time: six Modbus TCP buses at 100 Hz for 2 s through
# control::BusSkew (issue 18). Label native-timing: the asan and arm64 presets leave it out
# (CMakePresets.json); the tsan preset runs it without its bound on the skew (the test says why).
add_executable(bus_skew_tests integration/modbus/modbus_skew_test.cpp)
target_link_libraries(bus_skew_tests PRIVATE papilio_control papilio_modbus papilio_modbus_emulator GTest::gtest_main)
gtest_discover_tests(bus_skew_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60 LABELS native-timing)

# The Pololu Maestro (protocol, device model, USB and serial backends): its own folder.
add_subdirectory(unit/maestro)

# The MCP2221A + PCA9685 (device models, the pca9685 backend and its transports): its own folder.
add_subdirectory(unit/pca9685)

# The libgpiod backend behind its seam, and the GPIO wiring of papilio run: its own folder.
add_subdirectory(unit/gpiod)

# The hardware lab: real kernel drivers (gpio-sim, uhid, dummy_hcd + FunctionFS) under QEMU.
# Off by default under the sanitizers: ASan binaries in a 512 MB guest aren't worth it.
if(PAPILIO_SANITIZE)
  set(hwlab_default OFF)
else()
  set(hwlab_default ON)
endif()
option(PAPILIO_HWLAB "Run the QEMU hardware-lab suites (tests/hwlab/README.md)" ${hwlab_default})
if(PAPILIO_HWLAB)
  add_subdirectory(hwlab)
endif()

# The documentation against the sources (troubleshooting.md quotes every message with a fix).
add_subdirectory(unit/docs)

# The .deb packages and the systemd unit (inspection, a scratch-root install, systemd-analyze verify).
add_subdirectory(packaging)

# `papilio bench`: the atomic writer, the rig, the subcommands and the full-screen tool.
add_subdirectory(unit/bench)

# The soak: an hour of simulated flight (a few minutes in make test) under random faults (soak/README.md).
add_subdirectory(soak)

# ThreadSanitizer (PAPILIO_TSAN, the tsan preset) builds only the test programs whose tests start
# threads: the bus threads (hal_tests: BusWorker, ThreadedServoBus, WireLog; modbus_tests;
# bus_skew_tests; maestro_tests; pca9685_tests), the GPIO reader (gpiod_tests, gpio_run_tests), the lock-free queue and the loop in
# real time (control_tests), the trace writer's thread (app_tests), telemetry, trace and the service (service_tests, and the papilio runs
# of e2e_tests and soak_tests, whose papilio is built with TSan too), the show receiver's thread (the
# papilio runs of show_interop_tests). The others are left out of
# `all`; their placeholder tests (NAME_NOT_BUILT) and the slow ones are filtered out by the tsan test
# preset (CMakePresets.json), which says why.
if(PAPILIO_TSAN)
  set(papilio_tsan_programs hal_tests flock_tests modbus_tests bus_skew_tests maestro_tests pca9685_tests gpiod_tests gpio_run_tests
                            control_tests app_tests service_tests e2e_tests soak_tests show_interop_tests
                            panel_tests)
  function(papilio_tsan_select dir)
    get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
    foreach(t IN LISTS targets)
      get_target_property(type ${t} TYPE)
      if(type STREQUAL "EXECUTABLE" AND NOT t IN_LIST papilio_tsan_programs)
        set_target_properties(${t} PROPERTIES EXCLUDE_FROM_ALL ON)
      endif()
    endforeach()
    get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
    foreach(d IN LISTS subdirs)
      papilio_tsan_select(${d})
    endforeach()
  endfunction()
  papilio_tsan_select(${CMAKE_CURRENT_SOURCE_DIR})
endif()

# Every command README.md and docs/ show, run as written (tests/docs/doc_commands.py).
add_subdirectory(docs)

# The live panel in headless Chromium (tests/panel): native Release only.
add_subdirectory(panel)
