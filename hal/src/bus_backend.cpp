#include "papilio/hal/bus_backend.hpp"

#include <stdexcept>

namespace papilio::hal {

void BusBackendRegistry::add(const BusBackend& backend) {
  if (find(backend.type)) throw std::logic_error("bus type \"" + std::string(backend.type) + "\" registered twice");
  backends_.push_back(backend);
}

const BusBackend* BusBackendRegistry::find(std::string_view type) const {
  for (const BusBackend& b : backends_)
    if (b.type == type) return &b;
  return nullptr;
}

std::vector<std::string_view> BusBackendRegistry::types() const {
  std::vector<std::string_view> out;
  for (const BusBackend& b : backends_) out.push_back(b.type);
  return out;
}

std::unique_ptr<ServoBus> BusBackendRegistry::make(const BusBackend& backend, const BusBackendConfig& config,
                                                   const BusContext& context, std::string& error) {
  // Real hardware lives in real time: a lockstep run would hand it frames as fast as the CPU makes
  // them, and its timeouts and watchdog would mean nothing.
  if (!backend.real_time_family.empty() && context.loop_clock.is_virtual()) {
    error = "a " + std::string(backend.real_time_family) +
            " bus runs in real time only. Fix: run without --fast (or fly config/sim.toml for lockstep)";
    return nullptr;
  }
  auto bus = backend.make(config, context);
  if (!bus) error = "type \"" + std::string(backend.type) + "\" has no backend in this build";
  return bus;
}

}  // namespace papilio::hal
