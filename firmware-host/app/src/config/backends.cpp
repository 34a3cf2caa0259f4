// Every servo-bus backend of the papilio program, one registration line each, in the order messages
// and docs list them. A new backend is a folder in hal/ with its bus, its keys and its
// register_backends(), and one line here (docs/architecture.md, "Adding a backend").
#include "papilio/app/config/settings.hpp"
#include "papilio/hal/maestro/backend.hpp"
#include "papilio/hal/modbus/backend.hpp"
#include "papilio/hal/pca9685/backend.hpp"
#include "papilio/sim/sim_servo_bus.hpp"

namespace papilio::app {

const hal::BusBackendRegistry& bus_backends() {
  static const hal::BusBackendRegistry registry = [] {
    hal::BusBackendRegistry r;
    sim::register_backend(r);
    hal::modbus::register_backends(r);
    hal::pca9685::register_backends(r);
    hal::maestro::register_backends(r);
    return r;
  }();
  return registry;
}

}  // namespace papilio::app
