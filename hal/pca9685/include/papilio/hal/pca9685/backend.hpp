#pragma once
// The PCA9685 backends in the bus registry: [[bus]] types "pca9685-mcp2221" and "pca9685-i2c",
// whose keys are read here, beside the backend (docs/pca9685.md).
#include "papilio/hal/bus_backend.hpp"

namespace papilio::hal::pca9685 {

/// Registers "pca9685-mcp2221" and "pca9685-i2c".
void register_backends(BusBackendRegistry& registry);

}  // namespace papilio::hal::pca9685
