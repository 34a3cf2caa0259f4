#include "papilio/show/phase_lock.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::show {

PhaseLock::PhaseLock(std::int64_t period_ns)
    : period_ns_(period_ns),
      margin_ns_(std::llround(static_cast<double>(period_ns) * kMarginFraction)),
      max_slew_ns_(std::llround(static_cast<double>(period_ns) * kMaxSlewFraction)) {}

std::int64_t PhaseLock::on_frame(std::int64_t arrival_ns, std::int64_t write_ns) {
  // Only a stream at the node's rate says where the node's ticks should be: a frame a period
  // (give or take a quarter) after the one before. Frames at another rate, or after a gap, would
  // only chase their own beat against the node's.
  const bool one_a_tick = have_last_ && std::abs(arrival_ns - last_arrival_ns_ - period_ns_) <= period_ns_ / 4;
  have_last_ = true;
  last_arrival_ns_ = arrival_ns;
  const std::int64_t wait = write_ns - arrival_ns;
  // A wait of more than two periods is a stall of one loop or the other, not a phase.
  locked_ = one_a_tick && wait >= 0 && wait <= 2 * period_ns_;
  if (!locked_) return 0;
  // The phase error, wrapped into half a period either way: a frame that waited almost a whole
  // period came just after the tick before; the node's ticks are then a little early, not late.
  std::int64_t error = (wait - margin_ns_) % period_ns_;
  if (error >= period_ns_ / 2) error -= period_ns_;
  if (error < -period_ns_ / 2) error += period_ns_;
  // Too long a wait: the node's next tick sooner; too short: later.
  const std::int64_t shift =
      std::clamp<std::int64_t>(-std::llround(kGain * static_cast<double>(error)), -max_slew_ns_, max_slew_ns_);
  ++corrections_;
  shifted_ns_ += shift;
  return shift;
}

}  // namespace papilio::show
