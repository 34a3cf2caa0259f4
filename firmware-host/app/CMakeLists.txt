add_library(papilio_app STATIC
  src/backends.cpp
  src/check.cpp
  src/config.cpp
  src/hardware.cpp
  src/plot.cpp
  src/run.cpp
  src/stop_signals.cpp
  src/telemetry.cpp
  src/trace.cpp)
target_include_directories(papilio_app PUBLIC include)
target_link_libraries(papilio_app PUBLIC papilio_control papilio_sim papilio_flight tomlplusplus::tomlplusplus fmt::fmt Threads::Threads)
# The Modbus backend (config keys, the bus factory, `papilio check`'s bus rates).
target_link_libraries(papilio_app PUBLIC papilio_modbus)

add_executable(papilio src/main.cpp src/emulate_command.cpp)
target_link_libraries(papilio PRIVATE papilio_app CLI11::CLI11)
target_link_libraries(papilio PRIVATE papilio_modbus_emulator)  # `papilio emulate modbus`
# The Pololu Maestro (docs/maestro.md): its [[bus]] keys and the factory branch in the library; in the
# binary, `papilio emulate maestro` and `papilio devices` (which also asks hidapi for MCP2221As).
target_link_libraries(papilio_app PUBLIC papilio_maestro)
find_package(PkgConfig REQUIRED)
pkg_check_modules(DEVICES_HIDAPI REQUIRED IMPORTED_TARGET hidapi-hidraw)
target_sources(papilio PRIVATE src/emulate_maestro_command.cpp src/devices_command.cpp)
target_link_libraries(papilio PRIVATE papilio_maestro_emulator PkgConfig::DEVICES_HIDAPI)
target_compile_definitions(papilio PRIVATE PAPILIO_VERSION="${PROJECT_VERSION}")

# Running as a systemd service: sd_notify and the watchdog (libsystemd), the status file and
# `papilio status`, log levels for the journal (spdlog).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
target_sources(papilio_app PRIVATE src/service.cpp src/status.cpp)
target_link_libraries(papilio_app PRIVATE PkgConfig::SYSTEMD spdlog::spdlog)
# main.cpp logs too. Every translation unit must see spdlog configured alike (the shared library,
# the external fmt): one that takes it header-only gets a registry of its own, whose default
# logger (timestamps, stdout) never saw init_logging().
target_link_libraries(papilio PRIVATE spdlog::spdlog)
set_source_files_properties(src/service.cpp PROPERTIES COMPILE_DEFINITIONS PAPILIO_VERSION="${PROJECT_VERSION}")
target_sources(papilio PRIVATE src/status_command.cpp)

# `papilio bench`: the calibration tool (docs/bench.md): the rig, its files and the atomic writer in
# the library (the tests use them); the subcommands and the full-screen tool (ncursesw) in the binary.
pkg_check_modules(NCURSESW REQUIRED IMPORTED_TARGET ncursesw)
target_sources(papilio_app PRIVATE src/atomic_file.cpp src/bench_files.cpp src/bench_rig.cpp)
target_sources(papilio PRIVATE src/bench_command.cpp src/bench_interactive.cpp)
target_link_libraries(papilio PRIVATE PkgConfig::NCURSESW)

# GPIO (issue 7, docs/gpio.md): the [gpio] keys and the sculpture's lines in the library; in the
# binary, the seam over the system's libgpiod (hal/gpiod/CMakeLists.txt: one variant per program).
target_sources(papilio_app PRIVATE src/gpio_settings.cpp src/gpio_world.cpp)
target_link_libraries(papilio_app PUBLIC papilio_gpiod)
if(TARGET papilio_gpiod_system)
  target_link_libraries(papilio PRIVATE papilio_gpiod_system)
endif()

# The PCA9685 servo backend (MCP2221A over hidapi, or /dev/i2c-N): its [[bus]] keys and the factory branch.
target_link_libraries(papilio_app PUBLIC papilio_pca9685)
