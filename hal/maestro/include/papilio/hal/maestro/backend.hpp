#pragma once
// The Pololu Maestro backends in the bus registry: [[bus]] types "maestro-usb" and
// "maestro-serial", whose keys are read here, beside the backend (docs/maestro.md).
#include "papilio/hal/bus_backend.hpp"

namespace papilio::hal::maestro {

/// Registers "maestro-usb" and "maestro-serial".
void register_backends(BusBackendRegistry& registry);

}  // namespace papilio::hal::maestro
