#pragma once
// A direct node's ticks phase-locked to its conductor's frames (docs/show-control.md, "Phase
// lock"). A node applies a frame at its first tick after the frame's arrival, so two loops at the
// same rate keep whatever phase their starts gave them: up to a tick of skew, drifting as the
// boards' clocks do. PhaseLock watches each frame's wait, from its arrival to the node's bus write,
// and nudges the node's next deadline so that the wait settles at a small margin: the node then
// writes its servos just after each frame comes. The nudge is bounded (a slew of at most 2% of a
// period a tick), so the node never skips or bursts a tick, and it acts only while frames come at
// the node's own rate, one a tick; otherwise (the stream stopped, a console at another rate) the
// node runs free on its own clock. Pure: times in, a shift out.
#include <cstdint>

#include "papilio/hal/clock.hpp"

namespace papilio::show {

class PhaseLock {
 public:
  /// The wait a frame settles at, as a fraction of the period: room for the network's jitter and
  /// the node's own work before its write, so a frame a little late still makes its tick.
  static constexpr double kMarginFraction = 0.1;
  /// The most a deadline moves in one tick, as a fraction of the period.
  static constexpr double kMaxSlewFraction = 0.02;
  /// The share of a tick's phase error corrected in the next: small, so one frame's jitter moves
  /// the node's tick by a fifth of it.
  static constexpr double kGain = 0.2;

  explicit PhaseLock(std::int64_t period_ns);

  /// After a tick that applied a frame which arrived at `arrival_ns` and whose bus write was at
  /// `write_ns` (CLOCK_MONOTONIC): the shift for the node's next deadline, in ns (negative: sooner).
  std::int64_t on_frame(std::int64_t arrival_ns, std::int64_t write_ns);
  /// After a tick that applied none: no shift, and the next frame is not one a tick after a frame.
  void on_no_frame() { have_last_ = false; }

  /// The last correction acted on a frame that came a period after the one before.
  bool locked() const { return locked_; }
  /// Ticks a shift was applied on, and the sum of their shifts (ns).
  std::uint64_t corrections() const { return corrections_; }
  std::int64_t shifted_ns() const { return shifted_ns_; }

 private:
  std::int64_t period_ns_, margin_ns_, max_slew_ns_;
  bool have_last_ = false;
  std::int64_t last_arrival_ns_ = 0;
  bool locked_ = false;
  std::uint64_t corrections_ = 0;
  std::int64_t shifted_ns_ = 0;
};

/// The loop's clock for a node: the machine's, with its deadlines shifted by what PhaseLock asks.
/// now_ns() and sleep_until() stay on one timeline (the base's less the sum of the shifts), so the
/// loop's lateness and its windows are measured as ever; the shifts change that timeline's rate by
/// at most PhaseLock::kMaxSlewFraction. On the loop's thread only.
class PhaseLockedClock final : public hal::Clock {
 public:
  explicit PhaseLockedClock(hal::Clock& base) : base_(base) {}
  std::int64_t now_ns() const override { return base_.now_ns() - offset_ns_; }
  void sleep_until(std::int64_t deadline_ns) override { base_.sleep_until(deadline_ns + offset_ns_); }
  bool is_virtual() const override { return base_.is_virtual(); }
  /// Moves every deadline from now on by `ns` (negative: sooner).
  void shift(std::int64_t ns) { offset_ns_ += ns; }

 private:
  hal::Clock& base_;
  std::int64_t offset_ns_ = 0;
};

}  // namespace papilio::show
