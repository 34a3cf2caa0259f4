# The Modbus RTU/TCP servo backend, over libmodbus (docs/contracts.md: no hand-written Modbus framing or CRC).
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)

add_library(papilio_modbus STATIC
  src/backend.cpp
  src/bus_config.cpp
  src/errors.cpp
  src/modbus_link.cpp
  src/modbus_servo_bus.cpp)
target_include_directories(papilio_modbus PUBLIC include)
target_link_libraries(papilio_modbus PUBLIC papilio_hal PkgConfig::MODBUS PRIVATE spdlog::spdlog fmt::fmt Threads::Threads)
papilio_bus_backend(papilio_modbus)
