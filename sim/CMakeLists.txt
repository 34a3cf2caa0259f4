# The simulated world: HAL backends for a sculpture that exists only in software.
add_library(papilio_sim STATIC
  src/servo_plant.cpp
  src/sim_backend.cpp
  src/sim_gpio.cpp
  src/sim_servo_bus.cpp)
target_include_directories(papilio_sim PUBLIC include)
target_link_libraries(papilio_sim PUBLIC papilio_hal)

# The Modbus servo-board emulator (`papilio emulate modbus`): the real protocol over TCP or a serial
# line, through libmodbus, with a servo plant per channel, a watchdog and fault injection.
add_library(papilio_modbus_emulator STATIC src/modbus_emulator.cpp)
target_include_directories(papilio_modbus_emulator PUBLIC include)
target_link_libraries(papilio_modbus_emulator PUBLIC papilio_sim papilio_modbus PRIVATE fmt::fmt Threads::Threads)

# The Pololu Maestro model (USB control requests and the serial command port, bytes in and out)
# and its serial emulator (`papilio emulate maestro`).
add_library(papilio_maestro_device STATIC src/maestro_device.cpp)
target_include_directories(papilio_maestro_device PUBLIC include)
target_link_libraries(papilio_maestro_device PUBLIC papilio_sim papilio_maestro_protocol)
add_library(papilio_maestro_emulator STATIC src/maestro_serial_emulator.cpp)
target_link_libraries(papilio_maestro_emulator PUBLIC papilio_maestro_device PRIVATE fmt::fmt util)

# The MCP2221A USB-HID I2C bridge and the PCA9685 PWM controller behind it, as pure models (HID
# reports in and out, no I/O): the fake HID seam in the tests and the uhid emulator in the lab use them.
add_library(papilio_hid_models STATIC src/mcp2221_model.cpp src/pca9685_model.cpp)
target_include_directories(papilio_hid_models PUBLIC include)
