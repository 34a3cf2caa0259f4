# The papilio program, in rooms (docs/architecture.md):
#   config/    the sculpture's config: Settings, the [gpio] keys, the backends' registration, check
#   hardware/  the assembled hardware: clock, [gpio] lines and one bus per [[bus]], from the registry
#   run/       papilio run and the service: the flight, telemetry, the trace, systemd, status, signals
#   bench/     papilio bench: the calibration rig, its files, the full-screen tool
#   files/     files written atomically and read whole
#   tools/     plot, motion (and the trace reader they share), the emulators, devices
#   cli/       what every subcommand's numbers must be (finite, in range)
# The library holds what the tests use; the binary adds the subcommands' front ends.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(NCURSESW REQUIRED IMPORTED_TARGET ncursesw)
pkg_check_modules(DEVICES_HIDAPI REQUIRED IMPORTED_TARGET hidapi-hidraw)

add_library(papilio_app STATIC
  src/cli/numbers.cpp
  src/config/backends.cpp
  src/config/calibration_file.cpp
  src/config/check.cpp
  src/config/gpio_settings.cpp
  src/config/init.cpp
  src/config/settings.cpp
  src/hardware/gpio_world.cpp
  src/hardware/hardware.cpp
  src/run/run.cpp
  src/run/show_network.cpp
  src/run/service.cpp
  src/run/panel_model.cpp
  src/run/show_driver.cpp
  src/run/status.cpp
  src/run/stop_signals.cpp
  src/run/telemetry.cpp
  src/run/trace.cpp
  src/bench/files.cpp
  src/bench/rig.cpp
  src/files/atomic_file.cpp
  src/files/read_file.cpp
  src/tools/motion.cpp
  src/tools/plot.cpp
  src/tools/reversals.cpp
  src/tools/trace_csv.cpp)
target_include_directories(papilio_app PUBLIC include)
# The example configs, built in for papilio init (config/init.cpp): regenerated when one changes.
set(papilio_examples sim modbus-rtu modbus-tcp maestro-usb maestro-serial pca9685-mcp2221 pca9685-i2c gpiod-raspberrypi)
list(TRANSFORM papilio_examples PREPEND "${PROJECT_SOURCE_DIR}/config/" OUTPUT_VARIABLE papilio_example_files)
list(TRANSFORM papilio_example_files APPEND ".toml")
set(papilio_examples_cpp "${CMAKE_CURRENT_BINARY_DIR}/generated/examples.cpp")
string(REPLACE ";" "," papilio_example_names "${papilio_examples}")
add_custom_command(
  OUTPUT "${papilio_examples_cpp}"
  COMMAND "${CMAKE_COMMAND}" "-DOUT=${papilio_examples_cpp}" "-DDIR=${PROJECT_SOURCE_DIR}/config"
          "-DNAMES=${papilio_example_names}" -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_examples.cmake"
  DEPENDS ${papilio_example_files} "${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_examples.cmake"
  COMMENT "Building the example configs into papilio init"
  VERBATIM)
target_sources(papilio_app PRIVATE "${papilio_examples_cpp}")
set_source_files_properties("${papilio_examples_cpp}" PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# Every servo-bus backend is linked in (papilio_bus_backend() in hal/<backend>/CMakeLists.txt), and
# config/backends.cpp registers each; the sim bus is papilio_sim's. GPIO is papilio_gpiod's.
get_property(papilio_bus_backends GLOBAL PROPERTY PAPILIO_BUS_BACKENDS)
target_link_libraries(papilio_app PUBLIC papilio_control papilio_show papilio_panel papilio_sim papilio_flight papilio_configfile
                      ${papilio_bus_backends} papilio_gpiod tomlplusplus::tomlplusplus fmt::fmt Threads::Threads)
# The calibration file's checksum (config/calibration_file.cpp): zlib's crc32().
target_link_libraries(papilio_app PRIVATE ZLIB::ZLIB)
# Running as a systemd service: sd_notify and the watchdog (libsystemd), log levels for the journal.
target_link_libraries(papilio_app PRIVATE PkgConfig::SYSTEMD spdlog::spdlog)
set_source_files_properties(src/run/service.cpp src/run/panel_model.cpp PROPERTIES COMPILE_DEFINITIONS PAPILIO_VERSION="${PROJECT_VERSION}")

add_executable(papilio
  src/main.cpp
  src/run/status_command.cpp
  src/bench/command.cpp
  src/bench/interactive.cpp
  src/tools/devices.cpp
  src/tools/emulate.cpp
  src/tools/emulate_maestro.cpp)
target_compile_definitions(papilio PRIVATE PAPILIO_VERSION="${PROJECT_VERSION}")
target_link_libraries(papilio PRIVATE papilio_app CLI11::CLI11
  papilio_modbus_emulator              # papilio emulate modbus
  papilio_maestro_emulator             # papilio emulate maestro
  PkgConfig::DEVICES_HIDAPI            # papilio devices lists MCP2221As
  PkgConfig::NCURSESW                  # papilio bench interactive
  # main.cpp logs too. Every translation unit must see spdlog configured alike (the shared library,
  # the external fmt): one that takes it header-only gets a registry of its own, whose default
  # logger (timestamps, stdout) never saw init_logging().
  spdlog::spdlog)
# GPIO through the system's libgpiod (hal/gpiod/CMakeLists.txt: one seam variant per program).
if(TARGET papilio_gpiod_system)
  target_link_libraries(papilio PRIVATE papilio_gpiod_system)
endif()
