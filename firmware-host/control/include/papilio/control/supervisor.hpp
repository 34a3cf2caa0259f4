#pragma once
// The safety supervisor (docs/contracts.md, "Safety states"): idle → homing → running → stopping → parked,
// with a latched e-stop that wins over everything and needs an explicit reset.
#include <string_view>

namespace papilio::control {

enum class SafetyState { idle, homing, running, stopping, parked, estop };

/// Why a controlled stop began.
enum class StopReason { none, requested, bus_lost, loop_stalled, overruns, tracking_lost };

constexpr std::string_view to_string(SafetyState s) {
  switch (s) {
    case SafetyState::idle: return "idle";
    case SafetyState::homing: return "homing";
    case SafetyState::running: return "running";
    case SafetyState::stopping: return "stopping";
    case SafetyState::parked: return "parked";
    case SafetyState::estop: return "e-stop";
  }
  return "?";
}

constexpr std::string_view to_string(StopReason r) {
  switch (r) {
    case StopReason::none: return "none";
    case StopReason::requested: return "stop requested";
    case StopReason::bus_lost: return "bus lost";
    case StopReason::loop_stalled: return "loop stalled";
    case StopReason::overruns: return "repeated overruns";
    case StopReason::tracking_lost: return "a servo is not following";
  }
  return "?";
}

/// What the loop observed this tick.
struct SupervisorInputs {
  bool estop_edge = false;      ///< an e-stop press arrived since the last tick
  bool estop_asserted = false;  ///< the e-stop input is held now
  bool reset = false;           ///< an explicit reset was given
  bool stop_requested = false;  ///< SIGINT, SIGTERM, or the end of the run
  bool bus_lost = false;        ///< a bus has failed for longer than its tolerance
  bool loop_stalled = false;
  bool overruns = false;       ///< too many overruns in a row
  bool tracking_lost = false;  ///< a servo's feedback has been far from its command for too long
  bool motion_done = false;    ///< the homing or stopping ramp has arrived
};

class SafetySupervisor {
 public:
  /// Starts homing from idle (no-op in any other state).
  void start();
  /// Applies this tick's inputs; returns the new state. E-stop first, then faults, then the rest.
  SafetyState update(const SupervisorInputs& in);

  SafetyState state() const { return state_; }
  /// The first reason a controlled stop began (none if it never did).
  StopReason reason() const { return reason_; }
  /// Servo power (relay closed, outputs enabled) is allowed only while something is moving on purpose.
  bool power_allowed() const {
    return state_ == SafetyState::homing || state_ == SafetyState::running || state_ == SafetyState::stopping;
  }
  /// True on the tick the state changed.
  bool changed() const { return changed_; }
  /// Resets refused because the e-stop was still held.
  int refused_resets() const { return refused_resets_; }
  /// E-stop latches so far.
  int estops() const { return estops_; }

 private:
  void go(SafetyState s);

  SafetyState state_ = SafetyState::idle;
  StopReason reason_ = StopReason::none;
  bool changed_ = false;
  int refused_resets_ = 0;
  int estops_ = 0;
};

}  // namespace papilio::control
