#pragma once
// The sculpture's safety I/O, in one piece for everything that drives the servos: the control loop
// of `papilio run` and the bench's rig. It opens the buses (and holds them to the loop's rate),
// switches servo power in the one safe order, and samples the e-stop and the reset button for the
// supervisor in the tick itself, as it drives the status LED.
//
// What its power states mean for the sculpture:
//   off  the relay is open (if there is one) and every bus's outputs are off: no servo holds or
//        moves. The state at open(), after an e-stop, while idle or parked.
//   on   every bus's outputs are on and then the relay is closed: the servos hold their commands.
// Going off opens the relay first, so power is cut even if a bus does not answer; going on closes
// it last, once every bus has its frame. An e-stop line that cannot be read counts as pressed.
#include <atomic>
#include <optional>
#include <string>
#include <string_view>

#include "papilio/control/status_led.hpp"
#include "papilio/control/supervisor.hpp"
#include "papilio/hal/digital_io.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::control {

struct Sculpture;  // loop.hpp

/// The loop-rate rule: a loop of `period_s` asks a bus for 1 / period_s frames a second, which must
/// not be more than the `max_hz` it sustains. The sentence that says how much more (for a message
/// that adds its fix), or nullopt when the bus keeps up.
std::optional<std::string> rate_excess(double period_s, double max_hz, std::string_view bus_name);

class SafetyIo {
 public:
  /// The buses, e-stop, relay, reset button and status LED of `sculpture` (each may be absent but
  /// the buses), which must outlive this.
  explicit SafetyIo(const Sculpture& sculpture);

  /// Opens every bus and checks it takes a frame every `period_s`, then switches power off whatever
  /// a previous program left on. Not in the tick. False with `error` naming the bus, what failed
  /// and the fix.
  bool open(double period_s, std::string& error);
  /// Power on or off in the safe order (above); nothing when it is so already.
  void set_power(bool on);
  /// Power off in the safe order, whatever power() says.
  void force_off();
  bool power() const { return power_; }

  /// This tick's e-stop and reset inputs into `in`: an e-stop press (a rising edge or
  /// request_estop()), whether it is held (unreadable: held), and a reset (a press of the reset
  /// button or request_reset()). Never blocks, never allocates.
  void sample(SupervisorInputs& in);
  /// The first critical bus (Sculpture::bus_critical) that has been failing for longer than
  /// `timeout_s`, or -1.
  int failing_bus(double timeout_s) const;
  /// The status LED shows `state`'s pattern at loop time `t_s`; it is written only when it changes.
  void show(SafetyState state, StopReason reason, double t_s);

  /// From any thread or a signal handler: latch the e-stop at the next sample().
  void request_estop() { estop_requested_.store(true); }
  /// From any thread or a signal handler: a reset at the next sample() (the supervisor refuses it
  /// while the e-stop is held).
  void request_reset() { reset_requested_.store(true); }

  /// Presses of the reset button so far.
  int reset_presses() const { return reset_presses_; }
  /// The LED's pattern now.
  LedState led() const { return led_state_; }

 private:
  const Sculpture& s_;
  std::atomic<bool> estop_requested_{false}, reset_requested_{false};
  bool power_ = false;
  int reset_presses_ = 0;
  LedState led_state_ = LedState::idle;
  bool led_on_ = false;
  bool led_written_ = false;
};

}  // namespace papilio::control
