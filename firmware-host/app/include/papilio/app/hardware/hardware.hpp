#pragma once
// The assembled hardware of a sculpture, built from a config: the loop's clock, the [gpio] lines
// (e-stop, power relay, status LED, reset, triggers; simulated, libgpiod or none), and one servo
// bus per [[bus]], each made by its backend in the registry. The simulated parts (a sim bus, sim
// GPIO) live on a timeline of their own that follows the loop's nominal one. The CLI, the bench,
// the tests and the benchmarks all build their sculpture through this.
#include <memory>
#include <vector>

#include "papilio/app/config/settings.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"
#include "papilio/sim/virtual_clock.hpp"

namespace papilio::app {

class GpioWorld;  // gpio_world.hpp: the [gpio] lines (simulated, libgpiod or none)

class Hardware {
 public:
  /// `lockstep`: the loop runs on a virtual clock; otherwise on CLOCK_MONOTONIC. Throws
  /// std::runtime_error when a bus cannot be made.
  Hardware(const Settings& settings, bool lockstep);
  ~Hardware();
  Hardware(const Hardware&) = delete;  // the buses hold references into it
  Hardware& operator=(const Hardware&) = delete;

  /// The sculpture for `model`, ready for a ControlLoop.
  control::Sculpture sculpture(flight::FlightModel& model) const;
  /// Moves the simulated hardware to `elapsed_ns` after the loop's start. Call it after each tick
  /// with the next tick's time (the loop's nominal timeline), in real time as in lockstep.
  void advance_to(std::int64_t elapsed_ns) { sim_time_.sleep_until(elapsed_ns); }

  hal::Clock& clock() { return *clock_; }
  /// The loop's clock when lockstep, else null.
  sim::VirtualClock* virtual_clock() { return lockstep_clock_; }
  sim::SimDigitalOut& relay() { return relay_; }
  /// Null unless [gpio] backend = "sim".
  sim::SimDigitalIn* estop() { return estop_.get(); }
  hal::ServoBus& bus(std::size_t i) { return *buses_.at(i); }
  /// The simulated board behind bus i, or null for a hardware bus.
  sim::SimServoBus* sim_bus(std::size_t i) { return sim_buses_.at(i); }
  /// The [gpio] lines: e-stop, relay, status LED, reset and triggers.
  GpioWorld& gpio() { return *gpio_; }
  std::size_t bus_count() const { return buses_.size(); }

 private:
  const Settings& settings_;
  std::unique_ptr<hal::Clock> clock_;
  sim::VirtualClock* lockstep_clock_ = nullptr;
  // The simulated hardware lives on the loop's nominal timeline, so feedback is the same whether
  // the loop runs in real time or in lockstep.
  sim::VirtualClock sim_time_;
  sim::SimDigitalOut relay_;
  std::unique_ptr<sim::SimDigitalIn> estop_;
  std::vector<std::unique_ptr<hal::ServoBus>> buses_;
  std::vector<sim::SimServoBus*> sim_buses_;
  std::unique_ptr<GpioWorld> gpio_;  // after the sim lines it may hand out
};

}  // namespace papilio::app
