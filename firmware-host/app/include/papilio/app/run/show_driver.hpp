#pragma once
// The show's cues in `papilio run` (docs/show-control.md): once a tick, on the loop's thread, the
// newest snapshot from the show receiver's mailbox becomes the same behaviours the visitor
// triggers and the signals give: wake, rest, flee, a keypoint, a stop in order, the speed and
// tempo faders, and the software e-stop, which latches as the hardware one does and is reset only
// locally (the reset button, SIGUSR2, the bench). Wait-free: one take() a tick, no allocation.
#include <cstdint>
#include <functional>
#include <optional>

#include "papilio/app/config/settings.hpp"
#include "papilio/control/histogram.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/control/triggers.hpp"
#include "papilio/show/show_receiver.hpp"

namespace papilio::app {

class ShowDriver final : public control::TickObserver {
 public:
  /// `base_speed`: the run's manual speed (--speed or [maneuver] speed), which a speed fader at 0
  /// gives back; `behaviour`: the visitor behaviour the cues steer (TriggerDriver's).
  ShowDriver(show::ShowReceiver& receiver, control::ControlLoop& loop, control::Visitors& visitors,
             const Settings& settings, std::optional<double> base_speed, double base_tempo);
  /// The newest snapshot comes from `take` instead (true when one came since the last call; on the
  /// loop's thread, wait-free): the live panel's speed, tempo, cues and e-stop (docs/panel.md) are
  /// applied by this same code. Set before the loop runs.
  using TakeSnapshot = std::function<bool(show::ShowSnapshot&)>;
  ShowDriver(TakeSnapshot take, control::ControlLoop& loop, control::Visitors& visitors, const Settings& settings,
             std::optional<double> base_speed, double base_tempo);

  void on_tick(const control::TickSample& sample) override;

  /// The newest snapshot the loop took (its counters for the status file and the summary).
  const show::ShowSnapshot& last() const { return last_; }
  /// Cues acted on, and cues that came while the butterfly was not flying (dropped, as a trigger's
  /// press is then).
  long cues_applied() const { return applied_; }
  long cues_dropped() const { return dropped_; }
  /// Software e-stops the show latched.
  long estops() const { return estops_; }
  /// From a packet's arrival to the tick that took it (ns), for the packets that changed the state.
  const control::LatencyHistogram& latency() const { return latency_; }

 private:
  void apply_cue(const show::ShowState& s, double t_s);
  void apply_faders(const show::ShowState& s);

  TakeSnapshot take_;
  control::ControlLoop& loop_;
  control::Visitors& behaviour_;  ///< the butterflies the cues and faders reach
  const Settings& settings_;
  std::optional<double> base_speed_;
  double base_tempo_;
  show::ShowSnapshot last_{}, next_{};
  std::uint32_t cue_seen_ = 0, loss_seen_ = 0, estop_seen_ = 0;
  bool estop_asked_ = false;
  bool faders_dirty_ = false;
  std::optional<double> speed_applied_;
  double tempo_applied_;
  long applied_ = 0, dropped_ = 0, estops_ = 0;
  std::int64_t accepted_seen_ns_ = 0;
  control::LatencyHistogram latency_;
};

}  // namespace papilio::app
