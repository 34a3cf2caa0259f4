# The Pololu Maestro backends: native USB through libusb-1.0, and the serial command port (termios).
# papilio_maestro_protocol is pure bytes (no I/O), shared with the device model in sim/.
add_library(papilio_maestro_protocol STATIC src/protocol.cpp)
target_include_directories(papilio_maestro_protocol PUBLIC include)
target_link_libraries(papilio_maestro_protocol PRIVATE fmt::fmt)

# The ServoBus over native USB (libusb-1.0 behind the UsbSeam) or the serial command port.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
add_library(papilio_maestro STATIC
  src/backend.cpp
  src/bus_config.cpp
  src/libusb_seam.cpp
  src/maestro_servo_bus.cpp
  src/serial_link.cpp
  src/usb_link.cpp)
target_include_directories(papilio_maestro PUBLIC include)
target_link_libraries(papilio_maestro PUBLIC papilio_hal papilio_maestro_protocol PkgConfig::LIBUSB
                      PRIVATE spdlog::spdlog fmt::fmt Threads::Threads)
papilio_bus_backend(papilio_maestro)
