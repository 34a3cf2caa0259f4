#pragma once
// Time for the control loop: a monotonic clock on the board, a virtual one in lockstep.
#include <cstdint>

namespace papilio::hal {

class Clock {
 public:
  virtual ~Clock() = default;
  /// Nanoseconds on a monotonic timeline.
  virtual std::int64_t now_ns() const = 0;
  /// Returns at or after `deadline_ns` (at once if it has passed). A virtual clock jumps to it.
  virtual void sleep_until(std::int64_t deadline_ns) = 0;
  /// True when time only moves through sleep_until (lockstep simulation).
  virtual bool is_virtual() const = 0;
};

/// CLOCK_MONOTONIC in nanoseconds: the one timeline of the bus threads' stamps, deadlines and
/// back-offs, and of MonotonicClock.
std::int64_t monotonic_ns();

/// CLOCK_MONOTONIC with absolute-deadline sleeps (clock_nanosleep TIMER_ABSTIME).
class MonotonicClock final : public Clock {
 public:
  std::int64_t now_ns() const override;
  void sleep_until(std::int64_t deadline_ns) override;
  bool is_virtual() const override { return false; }
};

}  // namespace papilio::hal
