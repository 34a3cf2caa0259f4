// show::PhaseLock (docs/show-control.md, "Phase lock"): a node's ticks against a conductor's frames,
// simulated in integer nanoseconds. The conductor writes every period from its own start; each
// frame reaches the node after the network's delay; the node applies it at its first tick after
// the arrival, writes its servos a little later, and shifts its next deadline by what the lock
// says. What must hold: the wait from arrival to the node's write settles at the margin from any
// starting phase, and stays there as the two clocks' rates differ; no tick interval leaves the
// period by more than the slew; and with no stream, or one at another rate, the node runs free.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "papilio/show/phase_lock.hpp"

namespace {

using papilio::show::PhaseLock;
using papilio::show::PhaseLockedClock;

constexpr std::int64_t kPeriod = 10'000'000;  // 100 Hz
constexpr std::int64_t kWork = 80'000;        // the node's tick start to its bus write

struct Simulated {
  std::vector<std::int64_t> waits;      // each applied frame's arrival to the node's write
  std::vector<std::int64_t> intervals;  // between successive node ticks
  std::vector<std::int64_t> skews;      // conductor's write to the node's write of that frame
};

// `ticks` node ticks. The conductor's frame k is written at conductor_phase + k × its period and
// arrives `net` (plus a jitter of up to `jitter`) later; its period is the node's times (1 + ppm).
Simulated simulate(std::int64_t conductor_phase, int ticks, double ppm = 0.0, std::int64_t jitter = 0,
                   std::int64_t conductor_period = kPeriod, int stream_ends_at = 1 << 30) {
  PhaseLock lock(kPeriod);
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::int64_t> jit(0, std::max<std::int64_t>(jitter, 0));
  const auto cperiod = static_cast<double>(conductor_period) * (1.0 + ppm * 1e-6);
  constexpr std::int64_t kNet = 100'000;
  Simulated r;
  std::int64_t deadline = 0, offset = 0, prev_tick = -1;
  long next_frame = 0;  // the conductor's frames not yet taken
  for (int t = 0; t < ticks; ++t) {
    const std::int64_t tick_at = deadline + offset;
    if (prev_tick >= 0) r.intervals.push_back(tick_at - prev_tick);
    prev_tick = tick_at;
    // The newest frame that arrived before this tick's poll (at its start).
    long newest = -1;
    std::int64_t newest_arrival = 0;
    for (;; ++next_frame) {
      if (next_frame >= stream_ends_at) break;
      const auto written = conductor_phase + std::llround(static_cast<double>(next_frame) * cperiod);
      const std::int64_t arrival = written + kNet + jit(rng);
      if (arrival > tick_at) break;
      newest = next_frame;
      newest_arrival = arrival;
    }
    const std::int64_t write = tick_at + kWork;
    if (newest >= 0) {
      r.waits.push_back(write - newest_arrival);
      r.skews.push_back(write - (conductor_phase + std::llround(static_cast<double>(newest) * cperiod)));
      offset += lock.on_frame(newest_arrival, write);
    } else {
      lock.on_no_frame();
    }
    deadline += kPeriod;
  }
  return r;
}

std::int64_t max_abs_deviation(const std::vector<std::int64_t>& intervals) {
  std::int64_t m = 0;
  for (const std::int64_t i : intervals) m = std::max(m, std::abs(i - kPeriod));
  return m;
}

TEST(PhaseLock, FromAnyPhaseTheWaitSettlesAtTheMarginWithinASecond) {
  const auto margin = static_cast<std::int64_t>(kPeriod * PhaseLock::kMarginFraction);
  for (std::int64_t phase = 0; phase < kPeriod; phase += kPeriod / 20) {
    SCOPED_TRACE(phase);
    const Simulated r = simulate(phase, 400);
    ASSERT_GT(r.waits.size(), 300u);
    // After 100 ticks (1 s) every frame waits the margin, to a few µs.
    for (std::size_t i = 100; i < r.waits.size(); ++i) ASSERT_NEAR(r.waits[i], margin, 5'000) << i;
    // And the skew is the network and the margin: far under the tick it could be unlocked.
    EXPECT_NEAR(r.skews.back(), 100'000 + margin, 5'000);
    // No tick interval left the period by more than the slew: none skipped, none burst.
    EXPECT_LE(max_abs_deviation(r.intervals), std::llround(kPeriod * PhaseLock::kMaxSlewFraction));
  }
}

TEST(PhaseLock, ItTracksAConductorWhoseClockRunsAtAnotherRate) {
  // 200 ppm apart (far more than chrony leaves): unlocked, the phase would walk 2 µs a tick.
  const auto margin = static_cast<std::int64_t>(kPeriod * PhaseLock::kMarginFraction);
  for (const double ppm : {200.0, -200.0}) {
    SCOPED_TRACE(ppm);
    const Simulated r = simulate(kPeriod / 2, 3000, ppm);
    for (std::size_t i = 200; i < r.waits.size(); ++i) ASSERT_NEAR(r.waits[i], margin, 20'000) << i;
  }
}

TEST(PhaseLock, NetworkJitterMovesTheTickByAFractionOfIt) {
  // Arrivals up to 0.5 ms late at random: the node's tick moves by at most a fifth of a frame's
  // jitter a tick, and the wait stays within the margin's reach of it.
  const Simulated r = simulate(kPeriod / 3, 2000, 0.0, 500'000);
  for (std::size_t i = 0; i + 1 < r.intervals.size(); ++i) {
    if (i < 200) continue;
    ASSERT_LE(std::abs(r.intervals[i] - kPeriod), 100'000 + 1) << i;
  }
  std::vector<std::int64_t> settled(r.skews.begin() + 200, r.skews.end());
  std::sort(settled.begin(), settled.end());
  // Conductor's write to node's: the network (0.1 .. 0.6 ms) and the margin, never a tick more.
  EXPECT_LT(settled[settled.size() / 2], 2'000'000);
  EXPECT_LT(settled.back(), kPeriod);
}

TEST(PhaseLock, WithNoStreamOrOneAtAnotherRateTheNodeRunsFree) {
  // The stream stops after 300 frames: from then on every tick is exactly a period apart.
  const Simulated stopped = simulate(kPeriod / 2, 600, 0.0, 0, kPeriod, 300);
  for (std::size_t i = 320; i < stopped.intervals.size(); ++i) ASSERT_EQ(stopped.intervals[i], kPeriod) << i;
  // A console at 40 Hz: its frames say nothing of a 100 Hz node's phase, which it leaves alone.
  const Simulated console = simulate(kPeriod / 2, 600, 0.0, 0, 25'000'000);
  for (const std::int64_t i : console.intervals) ASSERT_EQ(i, kPeriod);
}

TEST(PhaseLock, ALoopStallIsNoPhaseToCorrect) {
  PhaseLock lock(kPeriod);
  EXPECT_EQ(lock.on_frame(0, 5'000'000), 0);  // the first: nothing to say it comes one a tick
  EXPECT_FALSE(lock.locked());
  // A period later, waiting 30 ms (a stalled node): not a phase.
  EXPECT_EQ(lock.on_frame(kPeriod, kPeriod + 30'000'000), 0);
  EXPECT_FALSE(lock.locked());
  // A period later again, waiting 5 ms: sooner, by the most a tick may move.
  EXPECT_EQ(lock.on_frame(2 * kPeriod, 2 * kPeriod + 5'000'000), -200'000);
  EXPECT_TRUE(lock.locked());
  // Waiting 9.9 ms: the tick came just before the frame, so a little later.
  EXPECT_EQ(lock.on_frame(3 * kPeriod, 3 * kPeriod + 9'900'000), 200'000);
  // At the margin: nothing to do.
  EXPECT_EQ(lock.on_frame(4 * kPeriod, 4 * kPeriod + 1'000'000), 0);
  EXPECT_EQ(lock.corrections(), 3u);
  EXPECT_EQ(lock.shifted_ns(), 0);
}

TEST(PhaseLockedClock, ItsDeadlinesMoveByTheShiftsAndItsTimelineStaysOne) {
  struct Fake final : papilio::hal::Clock {
    std::int64_t now = 1000, slept_until = 0;
    std::int64_t now_ns() const override { return now; }
    void sleep_until(std::int64_t d) override { slept_until = d; }
    bool is_virtual() const override { return false; }
  } base;
  PhaseLockedClock c(base);
  c.sleep_until(5000);
  EXPECT_EQ(base.slept_until, 5000);
  c.shift(-300);  // sooner
  c.sleep_until(5000);
  EXPECT_EQ(base.slept_until, 4700);
  // Its now is the base's on the shifted timeline: a deadline slept to reads as reached.
  base.now = 4700;
  EXPECT_EQ(c.now_ns(), 5000);
  EXPECT_FALSE(c.is_virtual());
}

}  // namespace
