# The PCA9685 servo backend over an I2C transport: an MCP2221A through hidapi (hidraw), or the
# kernel's /dev/i2c-N. hidapi and the i2c-dev ioctl each sit behind a thin seam (docs/pca9685.md).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HIDAPI_HIDRAW REQUIRED IMPORTED_TARGET hidapi-hidraw)

add_library(papilio_pca9685 STATIC
  src/backend.cpp
  src/bus_config.cpp
  src/hidapi_port.cpp
  src/i2c_dev_transport.cpp
  src/mcp2221_transport.cpp
  src/pca9685_servo_bus.cpp
  src/protocol.cpp)
target_include_directories(papilio_pca9685 PUBLIC include)
target_link_libraries(papilio_pca9685 PUBLIC papilio_hal PRIVATE PkgConfig::HIDAPI_HIDRAW spdlog::spdlog fmt::fmt
                      Threads::Threads)
papilio_bus_backend(papilio_pca9685)
