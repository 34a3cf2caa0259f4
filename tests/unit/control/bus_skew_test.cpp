// control::BusSkew with fake wire times: which ticks are measured and with what skew, which are not
// comparable and why, and the counts, for buses that keep up, lag, skip ticks, fail, or are alone.
#include <gtest/gtest.h>

#include <cstdint>
#include <map>
#include <vector>

#include "papilio/control/bus_skew.hpp"

namespace papilio::control {
namespace {

using State = hal::WireTime::State;
constexpr std::int64_t kUs = 1000;

// Fake buses: each remembers the ticks it sent and when, and the newest tick it sent, and answers
// as a hal::WireLog would (pending past the newest, missed for a tick it went past).
struct FakeBuses {
  explicit FakeBuses(std::size_t n) : sent(n), newest(n, -1), reports(n, true) {}
  void send(std::size_t bus, std::int64_t tick, std::int64_t ns) {
    sent[bus][tick] = ns;
    newest[bus] = tick;
  }
  hal::WireTime operator()(std::size_t bus, std::int64_t tick) {
    ++lookups;
    if (!reports[bus]) return {};
    if (tick > newest[bus]) return {State::pending, 0};
    const auto it = sent[bus].find(tick);
    if (it == sent[bus].end()) return {State::missed, 0};
    return {State::sent, it->second};
  }
  std::vector<std::map<std::int64_t, std::int64_t>> sent;
  std::vector<std::int64_t> newest;
  std::vector<bool> reports;
  int lookups = 0;
};

std::uint64_t settled(const BusSkew& s) {
  const auto& c = s.counts();
  return c.measured + c.missed + c.expired + c.alone;
}

TEST(BusSkew, ATickEveryBusSentIsMeasuredAsTheLatestMinusTheEarliest) {
  BusSkew skew(3, 8);
  FakeBuses buses(3);
  buses.send(0, 0, 1000 * kUs);
  buses.send(1, 0, 1300 * kUs);
  buses.send(2, 0, 1100 * kUs);
  skew.observe(0, buses);
  EXPECT_EQ(skew.counts().measured, 1U);
  EXPECT_EQ(skew.skew().max(), 300 * kUs) << "the latest (bus 1) minus the earliest (bus 0), whatever their order";
  EXPECT_EQ(skew.pending(), 0U);
}

TEST(BusSkew, ATickWaitsForTheSlowestBusAndKeepsTheTimesAlreadySeen) {
  BusSkew skew(2, 8);
  FakeBuses buses(2);
  buses.send(0, 0, 5000 * kUs);
  skew.observe(0, buses);  // bus 1 has not sent tick 0 yet
  EXPECT_EQ(settled(skew), 0U);
  EXPECT_EQ(skew.pending(), 1U);
  // Bus 0 goes on to ticks 1 and 2; a real WireLog might have forgotten its tick 0 by the time bus 1
  // sends it, so the time seen first must be the one used.
  buses.send(0, 1, 15000 * kUs);
  skew.observe(1, buses);
  buses.sent[0].erase(0);  // forgotten by the bus
  buses.send(0, 2, 25000 * kUs);
  buses.send(1, 0, 21000 * kUs);  // bus 1 sends tick 0, 16 ms after bus 0
  buses.send(1, 1, 21500 * kUs);
  skew.observe(2, buses);
  EXPECT_EQ(skew.counts().measured, 2U) << "ticks 0 and 1";
  EXPECT_EQ(skew.counts().missed, 0U) << "bus 0's time of tick 0 was kept from the first look";
  EXPECT_EQ(skew.skew().max(), 16000 * kUs);
  EXPECT_EQ(skew.skew().percentile(0.0), 6500 * kUs + 1000) << "tick 1: 21.5 - 15 ms, to its bin's upper edge";
  EXPECT_EQ(skew.pending(), 1U) << "tick 2: bus 1 has not sent it";
}

TEST(BusSkew, ATickABusSkippedIsNotComparableAndCountedApart) {
  BusSkew skew(2, 8);
  FakeBuses buses(2);
  for (std::int64_t t = 0; t < 4; ++t) buses.send(0, t, t * 10000 * kUs);
  // Bus 1 is slow: it sends ticks 0 and 3, and the frames of ticks 1 and 2 were replaced.
  buses.send(1, 0, 100 * kUs);
  buses.send(1, 3, 30200 * kUs);
  for (std::int64_t t = 0; t < 4; ++t) skew.observe(t, buses);
  EXPECT_EQ(skew.counts().measured, 2U);
  EXPECT_EQ(skew.counts().missed, 2U);
  EXPECT_EQ(skew.skew().max(), 200 * kUs) << "the skipped ticks add nothing to the skew";
  EXPECT_EQ(skew.pending(), 0U);
}

TEST(BusSkew, AMissedTickSettlesAtOnceWhileAnotherBusIsStillPending) {
  BusSkew skew(3, 8);
  FakeBuses buses(3);
  buses.send(0, 0, 0);
  buses.send(1, 1, 0);  // bus 1 went past tick 0 without it; bus 2 has sent nothing yet
  skew.observe(0, buses);
  EXPECT_EQ(skew.counts().missed, 1U);
  EXPECT_EQ(skew.pending(), 0U);
}

TEST(BusSkew, ATickAFailedBusNeverSendsExpiresAfterTicksKept) {
  constexpr std::size_t kKept = 4;
  BusSkew skew(2, kKept);
  FakeBuses buses(2);
  for (std::int64_t t = 0; t < 10; ++t) {
    buses.send(0, t, t * 10000 * kUs);  // bus 1 is dead: it never sends again
    skew.observe(t, buses);
  }
  EXPECT_EQ(skew.counts().expired, 10U - kKept) << "each tick expires when the tick kKept later takes its slot";
  EXPECT_EQ(skew.pending(), kKept);
  EXPECT_EQ(skew.counts().measured, 0U);
  // It comes back at tick 10: the ticks it never sent become missed, and from there on they compare.
  buses.send(1, 10, 100000 * kUs + 50 * kUs);
  buses.send(0, 10, 100000 * kUs);
  skew.observe(10, buses);
  EXPECT_EQ(skew.counts().expired, 10U - kKept + 1) << "tick 6, still pending, gave its slot to tick 10";
  EXPECT_EQ(skew.counts().missed, kKept - 1) << "ticks 7 to 9";
  EXPECT_EQ(skew.counts().measured, 1U);
  EXPECT_EQ(skew.skew().max(), 50 * kUs);
  EXPECT_EQ(settled(skew), 11U) << "every tick observed settled exactly once";
}

TEST(BusSkew, OneBusOrBusesThatKeepNoWireTimesGiveNoSkew) {
  BusSkew one(1, 8);
  FakeBuses bus(1);
  for (std::int64_t t = 0; t < 5; ++t) {
    bus.send(0, t, t);
    one.observe(t, bus);
  }
  EXPECT_EQ(one.counts().alone, 5U);
  EXPECT_EQ(one.skew().count(), 0U);
  EXPECT_EQ(one.summary(), "one bus, no skew");

  // Three buses, one of which keeps no wire times (a test fake, a bus without): the other two compare.
  BusSkew three(3, 8);
  FakeBuses buses(3);
  buses.reports[2] = false;
  buses.send(0, 0, 0);
  buses.send(1, 0, 700 * kUs);
  three.observe(0, buses);
  EXPECT_EQ(three.counts().measured, 1U);
  EXPECT_EQ(three.skew().max(), 700 * kUs);
}

TEST(BusSkew, ABusThatSendsATickTwiceKeepsItsFirstTimeAndIsAskedNoMoreOnceSeen) {
  BusSkew skew(2, 8);
  FakeBuses buses(2);
  buses.send(0, 0, 100 * kUs);
  skew.observe(0, buses);
  const int first = buses.lookups;
  EXPECT_EQ(first, 2);
  buses.send(0, 0, 900 * kUs);  // (a WireLog ignores it; here the skew must not even ask again)
  buses.send(1, 0, 300 * kUs);
  skew.observe(0, buses);  // observe twice in one tick: the tick is followed once
  EXPECT_EQ(buses.lookups - first, 1) << "only bus 1, still pending, is asked again";
  EXPECT_EQ(skew.counts().measured, 1U);
  EXPECT_EQ(skew.skew().max(), 200 * kUs);
}

TEST(BusSkew, TheSummaryGivesPercentilesAndTheTicksNotComparable) {
  BusSkew skew(2, 8);
  FakeBuses buses(2);
  for (std::int64_t t = 0; t < 200; ++t) {
    buses.send(0, t, t * 10000 * kUs);
    if (t != 50) buses.send(1, t, t * 10000 * kUs + (t == 199 ? 2000 : 100) * kUs);
    skew.observe(t, buses);
  }
  EXPECT_EQ(skew.counts().measured, 199U);
  EXPECT_EQ(skew.counts().missed, 1U);
  // 198 ticks at 100 µs (the bin's upper edge: 101) and one at 2 ms, exact as the maximum.
  EXPECT_EQ(skew.summary(),
            "p50 101 µs, p99 101 µs, max 2000 µs over 199 ticks; 1 not comparable (a bus sent a later tick instead), "
            "0 not sent by every bus within 8 ticks");
}

TEST(BusSkew, FramesWithoutATickAreNotFollowed) {
  BusSkew skew(2, 8);
  FakeBuses buses(2);
  skew.observe(-1, buses);
  EXPECT_EQ(skew.pending(), 0U);
  EXPECT_EQ(buses.lookups, 0);
  EXPECT_EQ(skew.summary(), "no tick reached every bus's wire");
}

}  // namespace
}  // namespace papilio::control
