#pragma once
// The Modbus backends in the bus registry: [[bus]] types "modbus-tcp" and "modbus-rtu", whose keys
// are read here, beside the backend (docs/modbus.md).
#include "papilio/hal/bus_backend.hpp"

namespace papilio::hal::modbus {

/// Registers "modbus-tcp" and "modbus-rtu".
void register_backends(BusBackendRegistry& registry);

}  // namespace papilio::hal::modbus
