#pragma once
// The sculpture's GPIO, built from [gpio] (docs/gpio.md): the e-stop input, the servo power relay
// and status LED outputs, a reset input and the trigger inputs, simulated or on real lines through
// libgpiod; and the observer that, between ticks, turns the triggers into their behaviours.
#include <memory>
#include <string>
#include <vector>

#include "papilio/app/config/gpio_settings.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/control/status_led.hpp"
#include "papilio/control/triggers.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/digital_io.hpp"
#include "papilio/hal/gpiod/seam.hpp"
#include "papilio/sim/sim_gpio.hpp"

namespace papilio::hal::gpiod {
class GpiodBank;
}  // namespace papilio::hal::gpiod

namespace papilio::app {

class GpioWorld {
 public:
  /// The lines of `gpio`'s backend. "sim": `sim_estop` and `sim_relay` (the simulated sculpture's),
  /// a simulated LED, and simulated reset and trigger inputs stamped by `sim_clock`. "gpiod": real
  /// lines through `seam` (null: the libgpiod this program was linked with), watched by a reader
  /// thread. Throws std::runtime_error, with the file, line, key and a fix, when a line cannot be
  /// had (chip or line not found, busy, permission) or the e-stop is pressed at start-up.
  GpioWorld(const GpioSettings& gpio, const hal::Clock& sim_clock, sim::SimDigitalIn* sim_estop,
            sim::SimDigitalOut* sim_relay, std::unique_ptr<hal::gpiod::Seam> seam = nullptr);
  ~GpioWorld();
  GpioWorld(const GpioWorld&) = delete;
  GpioWorld& operator=(const GpioWorld&) = delete;

  /// Null when there is none.
  hal::DigitalIn* estop() const { return estop_; }
  hal::DigitalOut* power_relay() const { return relay_; }
  hal::DigitalOut* status_led() const { return led_; }
  hal::DigitalIn* reset() const { return reset_; }
  /// One per [[gpio.trigger]], in config order.
  const std::vector<hal::DigitalIn*>& triggers() const { return triggers_; }

  /// The simulated trigger input called `name` (sim backend only; null otherwise).
  sim::SimDigitalIn* sim_trigger(const std::string& name);
  /// The simulated reset button (sim backend with [gpio.reset]; null otherwise).
  sim::SimDigitalIn* sim_reset() { return sim_reset_.get(); }
  /// The simulated status LED (sim backend; null otherwise).
  sim::SimDigitalOut* sim_status_led() { return sim_led_.get(); }
  /// One line for the start-up banner: the library and the lines (empty for the sim backend).
  const std::string& banner() const { return banner_; }

 private:
  const GpioSettings& settings_;
  hal::DigitalIn* estop_ = nullptr;
  hal::DigitalOut* relay_ = nullptr;
  hal::DigitalOut* led_ = nullptr;
  hal::DigitalIn* reset_ = nullptr;
  std::vector<hal::DigitalIn*> triggers_;
  std::unique_ptr<sim::SimDigitalOut> sim_led_;
  std::unique_ptr<sim::SimDigitalIn> sim_reset_;
  std::vector<std::unique_ptr<sim::SimDigitalIn>> sim_triggers_;
  std::unique_ptr<hal::gpiod::GpiodBank> bank_;
  std::string banner_;
};

/// Between ticks, on the loop's thread: trigger presses steer the butterfly while it runs. (The reset
/// input and the status LED are the loop's own, in control::SafetyIo: the tick reads the reset.)
class TriggerDriver final : public control::TickObserver {
 public:
  /// `base_speed`: the run's manual speed (--speed), which the butterfly returns to once awake.
  TriggerDriver(GpioWorld& gpio, flight::FlightModel& model, const Settings& settings,
                std::optional<double> base_speed);
  /// The same for a flock: a trigger reaches the butterflies its [[gpio.trigger]] addresses.
  TriggerDriver(GpioWorld& gpio, flight::Flock& flock, const Settings& settings, std::optional<double> base_speed);

  void on_tick(const control::TickSample& sample) override;

  /// Butterfly b's behaviour (the only one's, without a flock).
  const control::VisitorBehaviour& behaviour(int b = 0) const { return visitors_.behaviour(b); }
  /// Every butterfly's, for the show's cues (run/show_driver.hpp) to steer on the loop's thread.
  control::Visitors& visitors() { return visitors_; }

 private:
  GpioWorld& gpio_;
  control::Visitors visitors_;
  std::vector<bool> fired_;
};

}  // namespace papilio::app
