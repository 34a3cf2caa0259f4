#include "papilio/app/hardware/hardware.hpp"

#include <stdexcept>

#include "papilio/app/hardware/gpio_world.hpp"

namespace papilio::app {

Hardware::Hardware(const Settings& settings, bool lockstep) : settings_(settings) {
  if (lockstep) {
    auto c = std::make_unique<sim::VirtualClock>();
    lockstep_clock_ = c.get();
    clock_ = std::move(c);
  } else {
    clock_ = std::make_unique<hal::MonotonicClock>();
  }
  const bool gpio = settings.gpio.backend == "sim";
  if (gpio) estop_ = std::make_unique<sim::SimDigitalIn>(sim_time_);
  gpio_ = std::make_unique<GpioWorld>(settings.gpio, sim_time_, estop_.get(), gpio ? &relay_ : nullptr);
  const hal::BusContext context{*clock_, sim_time_, gpio ? &relay_ : nullptr};
  for (const BusSettings& b : settings.buses) {
    std::string error;
    auto bus = hal::BusBackendRegistry::make(*b.backend, *b.config, context, error);
    if (!bus) throw std::runtime_error("bus \"" + b.name + "\": " + error);
    sim_buses_.push_back(dynamic_cast<sim::SimServoBus*>(bus.get()));
    buses_.push_back(std::move(bus));
  }
}

Hardware::~Hardware() = default;

control::Sculpture Hardware::sculpture(flight::FlightModel& model) const {
  control::Sculpture s;
  s.flight = &model;
  s.joints = settings_.joints;
  s.calibration = settings_.calibration;
  for (const auto& b : buses_) s.buses.push_back(b.get());
  s.clock = clock_.get();
  s.estop = gpio_->estop();
  s.power_relay = gpio_->power_relay();
  s.reset_button = gpio_->reset();
  s.status_led = gpio_->status_led();
  for (const BusSettings& b : settings_.buses) {
    s.bus_names.push_back(b.name);
    s.bus_critical.push_back(b.critical);
  }
  return s;
}

}  // namespace papilio::app
