# The HAL interfaces, the board's monotonic clock, and the backend registry the [[bus]] types
# register in (each backend reads its own keys through papilio_configfile).
add_library(papilio_hal STATIC src/monotonic_clock.cpp src/bus_backend.cpp)
target_include_directories(papilio_hal PUBLIC include)
target_link_libraries(papilio_hal PUBLIC papilio_configfile)
