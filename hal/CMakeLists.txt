# The HAL interfaces, the board's monotonic clock, the backend registry the [[bus]] types register in
# (each backend reads its own keys through papilio_configfile), and the threaded-bus base
# (ThreadedServoBus) that the Modbus, Maestro and PCA9685 buses derive from.
add_library(papilio_hal STATIC src/monotonic_clock.cpp src/bus_backend.cpp src/threaded_servo_bus.cpp)
target_include_directories(papilio_hal PUBLIC include)
target_link_libraries(papilio_hal PUBLIC papilio_configfile Threads::Threads PRIVATE spdlog::spdlog fmt::fmt)
