#pragma once
// The skew between buses: for each tick whose frame every bus put on the wire, how far apart
// their wire times were (the latest minus the earliest). Every bus keeps its own thread and rate,
// and the loop hands each its frame of the tick at once; what comes between, each bus's wake-up
// and whatever it still had on the wire, is what this measures (docs/contracts.md, "One tick").
//
// Called once a tick on the loop's thread, after the tick's frames were written: it follows that
// tick from then on and asks each bus, for every tick it still follows, whether and when that
// tick reached its wire (hal::ServoBus::wire_time()). A tick settles as:
// - measured: every bus that reports wire times sent it; the skew goes into skew(), whose
//   percentiles and maximum come with LatencyHistogram. A bus's time is kept once seen, so a bus
//   that lags the others by many ticks is measured, not forgotten.
// - missed: a bus sent a later tick's frame instead (it replaced this one, being slow, or lost it
//   to a failure): not comparable, counted apart.
// - expired: still not sent by some bus `ticks_kept` ticks later (a bus stalled or failing):
//   not comparable either, counted apart.
// - alone: fewer than two buses report wire times (one bus, or the others keep none): no skew.
// Sizes are fixed at construction: observe() never allocates and never blocks.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "papilio/control/histogram.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::control {

class BusSkew {
 public:
  /// How the ticks settled so far.
  struct Counts {
    std::uint64_t measured = 0;  ///< with a skew in skew()
    std::uint64_t missed = 0;    ///< a bus sent a later tick instead
    std::uint64_t expired = 0;   ///< a bus had not sent it `ticks_kept` ticks later
    std::uint64_t alone = 0;     ///< fewer than two buses report wire times
  };

  /// `buses` buses; each tick is followed for `ticks_kept` ticks (at least 1) before it expires.
  BusSkew(std::size_t buses, std::size_t ticks_kept);

  /// Once a tick, after its frames (ServoFrame::tick == `tick`, counting up) were handed over:
  /// follows `tick`, then settles what it can of every tick followed. `wire_time_of(b, t)` is bus
  /// b's hal::WireTime for tick t (in the loop, buses[b]->wire_time(t)). Never allocates.
  template <class WireTimeOf>
  void observe(std::int64_t tick, WireTimeOf&& wire_time_of) {
    follow(tick);
    for (std::size_t i = 0; i < ticks_.size(); ++i) {
      if (ticks_[i] < 0) continue;
      for (std::size_t b = 0; b < buses_; ++b) {
        hal::WireTime& w = times_[i * buses_ + b];
        if (w.state != hal::WireTime::State::sent) w = wire_time_of(b, ticks_[i]);  // a time seen is kept
      }
      settle(i);
    }
  }

  /// The skews of the ticks measured, in ns.
  const LatencyHistogram& skew() const { return skew_; }
  /// How the ticks settled so far.
  const Counts& counts() const { return counts_; }
  /// Ticks followed and not settled yet.
  std::size_t pending() const;
  /// For the end of a run (not in the tick: it formats text), e.g. "p50 120 µs, p99 450 µs, max
  /// 900 µs over 1000 ticks; 3 not comparable (a bus sent a later tick instead), 0 not sent within
  /// 64 ticks". With fewer than two buses: "one bus, no skew".
  std::string summary() const;

 private:
  void follow(std::int64_t tick);  // takes the slot of `tick`; a tick still in it expires
  void settle(std::size_t slot);   // settles the slot's tick if its buses' times allow

  std::size_t buses_;
  std::vector<std::int64_t> ticks_;   // per slot: the tick followed there, -1 for none
  std::vector<hal::WireTime> times_;  // per slot, per bus: what the bus said of the slot's tick
  LatencyHistogram skew_;
  Counts counts_;
};

}  // namespace papilio::control
