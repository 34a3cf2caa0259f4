// Unit tests of the simulated hardware: the servo plant, the sim servo bus with its fault injection,
// simulated GPIO and the virtual clock.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "papilio/sim/servo_plant.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"
#include "papilio/sim/virtual_clock.hpp"

namespace papilio::sim {
namespace {

constexpr double kDt = 1e-3;

// A plant with no velocity or acceleration limit worth the name: only the lag shapes it.
ServoPlantParams lag_only() {
  ServoPlantParams p;
  p.slew_us_per_s = 1e9;
  p.accel_us_per_s2 = 1e12;
  p.lag_s = 0.01;
  p.deadband_us = 0.0;
  return p;
}

// ---------------------------------------------------------------------------------------------
// ServoPlant

TEST(ServoPlant, FollowsAFirstOrderLag) {
  ServoPlant s(lag_only(), 1500.0);
  for (int n = 1; n <= 50; ++n) {
    s.step(kDt, 1600.0, true);
    // Each 1 ms step closes dt/lag of the error.
    EXPECT_NEAR(1600.0 - s.position_us(), 100.0 * std::pow(1.0 - kDt / 0.01, n), 1e-9) << n;
  }
  // After one time constant about e^-1 of the error is left.
  ServoPlant t(lag_only(), 1500.0);
  for (int n = 0; n < 10; ++n) t.step(kDt, 1600.0, true);
  EXPECT_NEAR((1600.0 - t.position_us()) / 100.0, std::exp(-1.0), 0.02);
  // Never overshoots.
  for (int n = 0; n < 500; ++n) {
    t.step(kDt, 1600.0, true);
    EXPECT_LE(t.position_us(), 1600.0 + 1e-9);
  }
}

TEST(ServoPlant, TopSpeedIsItsSlewRate) {
  ServoPlantParams p = lag_only();
  p.slew_us_per_s = 6000.0;
  ServoPlant s(p, 1000.0);
  double top = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const double before = s.position_us();
    s.step(kDt, 2400.0, true);
    const double v = (s.position_us() - before) / kDt;
    EXPECT_LE(v, 6000.0 + 1e-6);
    EXPECT_LE(s.velocity_us_per_s(), 6000.0 + 1e-6);
    top = std::max(top, v);
  }
  EXPECT_NEAR(top, 6000.0, 1e-6);
  EXPECT_NEAR(s.position_us(), 2400.0, 1e-6);
  // 1400 µs at 6000 µs/s takes at least 233 ms.
  ServoPlant t(p, 1000.0);
  for (int n = 0; n < 230; ++n) t.step(kDt, 2400.0, true);
  EXPECT_LT(t.position_us(), 2400.0 - 1.0);
}

TEST(ServoPlant, AccelerationIsLimited) {
  ServoPlantParams p = lag_only();
  p.slew_us_per_s = 6000.0;
  p.accel_us_per_s2 = 400000.0;
  ServoPlant s(p, 1000.0);
  double v_prev = 0.0;
  for (int n = 0; n < 1000; ++n) {
    s.step(kDt, n < 500 ? 2400.0 : 1000.0, true);
    const double v = s.velocity_us_per_s();
    EXPECT_LE(std::abs(v - v_prev), 400000.0 * kDt + 1e-6) << n;
    v_prev = v;
  }
  // From rest the first step gains exactly accel · dt.
  ServoPlant t(p, 1000.0);
  t.step(kDt, 2400.0, true);
  EXPECT_NEAR(t.velocity_us_per_s(), 400.0, 1e-9);
}

TEST(ServoPlant, IgnoresErrorsInsideItsDeadband) {
  ServoPlantParams p = lag_only();
  p.deadband_us = 2.0;
  ServoPlant s(p, 1500.0);
  for (int n = 0; n < 100; ++n) s.step(kDt, 1501.9, true);
  EXPECT_EQ(s.position_us(), 1500.0);
  EXPECT_EQ(s.velocity_us_per_s(), 0.0);
  // A bigger error moves it, and it stops within the deadband of the target.
  for (int n = 0; n < 500; ++n) s.step(kDt, 1600.0, true);
  EXPECT_LE(std::abs(s.position_us() - 1600.0), 2.0 + 1e-9);
  EXPECT_GE(std::abs(s.position_us() - 1600.0), 0.0);
  const double settled = s.position_us();
  for (int n = 0; n < 100; ++n) s.step(kDt, 1600.0, true);
  EXPECT_EQ(s.position_us(), settled);
}

TEST(ServoPlant, StopsAtItsEndStops) {
  ServoPlantParams p;  // the default servo
  p.min_us = 800.0;
  p.max_us = 2200.0;
  ServoPlant s(p, 1500.0);
  for (int n = 0; n < 2000; ++n) {
    s.step(kDt, 3000.0, true);
    EXPECT_LE(s.position_us(), 2200.0);
  }
  EXPECT_NEAR(s.position_us(), 2200.0, p.deadband_us + 1e-9);
  for (int n = 0; n < 2000; ++n) {
    s.step(kDt, 100.0, true);
    EXPECT_GE(s.position_us(), 800.0);
  }
  EXPECT_NEAR(s.position_us(), 800.0, p.deadband_us + 1e-9);
}

TEST(ServoPlant, DoesNotMoveWithoutPower) {
  ServoPlant s(ServoPlantParams{}, 1500.0);
  for (int n = 0; n < 20; ++n) s.step(kDt, 2000.0, true);
  ASSERT_GT(s.velocity_us_per_s(), 100.0);
  const double at = s.position_us();
  for (int n = 0; n < 500; ++n) {
    s.step(kDt, 2000.0, false);
    EXPECT_EQ(s.position_us(), at);
    EXPECT_EQ(s.velocity_us_per_s(), 0.0);
  }
  // With power back it starts again from rest.
  s.step(kDt, 2000.0, true);
  EXPECT_GT(s.position_us(), at);
  EXPECT_LE(s.velocity_us_per_s(), ServoPlantParams{}.accel_us_per_s2 * kDt + 1e-9);
}

// ---------------------------------------------------------------------------------------------
// SimServoBus

struct BusRig {
  VirtualClock clock;
  SimDigitalOut relay;
  SimBusParams params;
  SimServoBus bus;
  explicit BusRig(int channels = 4, bool with_relay = true)
      : params(make(channels)), bus(clock, params, with_relay ? &relay : nullptr) {}
  static SimBusParams make(int channels) {
    SimBusParams p;
    p.channels = channels;
    return p;
  }
  hal::Status send(std::initializer_list<double> pulses) {
    hal::ServoFrame f;
    f.count = 0;
    for (double p : pulses) f.pulse_us[static_cast<std::size_t>(f.count++)] = p;
    return bus.write(f);
  }
  void wait_s(double s) { clock.advance(static_cast<std::int64_t>(std::llround(s * 1e9))); }
  hal::ServoFeedback feedback() {
    hal::ServoFeedback fb;
    EXPECT_EQ(bus.read(fb), hal::Status::ok);
    return fb;
  }
};

TEST(SimServoBus, RefusesEverythingUntilOpen) {
  BusRig r;
  hal::ServoFeedback fb;
  EXPECT_EQ(r.send({1600.0}), hal::Status::not_open);
  EXPECT_EQ(r.bus.read(fb), hal::Status::not_open);
  EXPECT_EQ(r.bus.set_enabled(true), hal::Status::not_open);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  EXPECT_EQ(r.send({1600.0}), hal::Status::ok);
  r.bus.close();
  EXPECT_EQ(r.send({1600.0}), hal::Status::not_open);
  r.bus.close();  // twice is fine
}

TEST(SimServoBus, DescribesItself) {
  BusRig r(7);
  const hal::ServoCapabilities c = r.bus.capabilities();
  EXPECT_EQ(c.channels, 7);
  EXPECT_TRUE(c.has_feedback);
  EXPECT_EQ(c.max_update_hz, 333.0);
  EXPECT_EQ(r.bus.name(), "sim");
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  const hal::ServoFeedback fb = r.feedback();
  EXPECT_EQ(fb.count, 7);
  for (int c2 = 0; c2 < 7; ++c2) {
    EXPECT_TRUE(fb.valid[static_cast<std::size_t>(c2)]);
    EXPECT_EQ(fb.pulse_us[static_cast<std::size_t>(c2)], 1500.0);  // the horns start centred
  }
}

TEST(SimServoBus, PowersServosOnlyWhenEnabledAndTheRelayIsClosed) {
  BusRig r;
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  // Neither.
  r.send({1800.0});
  r.wait_s(0.5);
  r.send({1800.0});
  EXPECT_FALSE(r.bus.powered());
  EXPECT_EQ(r.bus.plant(0).position_us(), 1500.0);
  // Enabled, relay open.
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  r.wait_s(0.5);
  r.send({1800.0});
  EXPECT_FALSE(r.bus.powered());
  EXPECT_EQ(r.bus.plant(0).position_us(), 1500.0);
  EXPECT_EQ(r.feedback().pulse_us[0], 1500.0);
  // Relay closed, not enabled.
  ASSERT_EQ(r.bus.set_enabled(false), hal::Status::ok);
  r.relay.write(true);
  r.wait_s(0.5);
  r.send({1800.0});
  EXPECT_FALSE(r.bus.powered());
  EXPECT_EQ(r.bus.plant(0).position_us(), 1500.0);
  // Both: it moves, and feedback shows it.
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  EXPECT_TRUE(r.bus.powered());
  r.wait_s(0.5);
  r.send({1800.0});
  EXPECT_NEAR(r.bus.plant(0).position_us(), 1800.0, 2.0 + 1e-9);
  EXPECT_NEAR(r.feedback().pulse_us[0], r.bus.plant(0).position_us(), 1e-12);
  EXPECT_EQ(r.bus.target_us(0), 1800.0);
  // Opening the relay again freezes it mid-move.
  r.send({1200.0});
  r.wait_s(0.02);
  r.send({1200.0});
  const double mid = r.bus.plant(0).position_us();
  ASSERT_LT(mid, 1790.0);
  ASSERT_GT(mid, 1210.0);
  r.relay.write(false);
  r.wait_s(0.5);
  r.send({1200.0});
  EXPECT_EQ(r.bus.plant(0).position_us(), mid);
}

TEST(SimServoBus, WithoutARelayEnableAloneGivesPower) {
  BusRig r(4, false);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  EXPECT_FALSE(r.bus.powered());
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  EXPECT_TRUE(r.bus.powered());
  r.send({1700.0});
  r.wait_s(0.5);
  r.send({1700.0});
  EXPECT_NEAR(r.bus.plant(0).position_us(), 1700.0, 2.0 + 1e-9);
}

TEST(SimServoBus, StepsItsPlantsInLockstepWithTheClock) {
  BusRig r;
  r.relay.write(true);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  ServoPlant ref(r.params.plant, r.params.start_us);
  r.send({2000.0});
  for (int tick = 0; tick < 30; ++tick) {
    r.wait_s(0.0105);  // 10.5 ms: ten 1 ms plant steps, the half carries over
    r.send({2000.0});
  }
  // 30 × 10.5 ms = 315 ms = 315 plant steps.
  for (int n = 0; n < 315; ++n) ref.step(1e-3, 2000.0, true);
  EXPECT_DOUBLE_EQ(r.bus.plant(0).position_us(), ref.position_us());
  // Channels beyond the frame keep their start position.
  EXPECT_EQ(r.bus.plant(1).position_us(), 1500.0);
}

TEST(SimServoBus, AZeroPulseKeepsTheLastTarget) {
  BusRig r;
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  r.send({1600.0, 1700.0});
  EXPECT_EQ(r.bus.target_us(1), 1700.0);
  r.send({1650.0, 0.0});
  EXPECT_EQ(r.bus.target_us(0), 1650.0);
  EXPECT_EQ(r.bus.target_us(1), 1700.0);
}

TEST(SimServoBus, FrozenFeedbackStopsChangingWhileTheServoMoves) {
  BusRig r;
  r.relay.write(true);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  r.bus.freeze_feedback(1, true);
  r.send({1800.0, 1800.0});
  r.wait_s(0.5);
  r.send({1800.0, 1800.0});
  EXPECT_NEAR(r.bus.plant(1).position_us(), 1800.0, 2.0 + 1e-9);  // the servo did move
  hal::ServoFeedback fb = r.feedback();
  EXPECT_EQ(fb.pulse_us[1], 1500.0);  // its feedback did not
  EXPECT_TRUE(fb.valid[1]);
  EXPECT_NEAR(fb.pulse_us[0], 1800.0, 2.0 + 1e-9);  // the others are live
  r.bus.freeze_feedback(1, false);
  EXPECT_NEAR(r.feedback().pulse_us[1], 1800.0, 2.0 + 1e-9);
}

TEST(SimServoBus, ADeadChannelIgnoresItsTargets) {
  BusRig r;
  r.relay.write(true);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  r.bus.set_channel_dead(2, true);
  r.send({1800.0, 1800.0, 1800.0, 1800.0});
  r.wait_s(0.5);
  EXPECT_EQ(r.send({1800.0, 1800.0, 1800.0, 1800.0}), hal::Status::ok);
  EXPECT_EQ(r.bus.plant(2).position_us(), 1500.0);
  EXPECT_EQ(r.feedback().pulse_us[2], 1500.0);
  EXPECT_NEAR(r.bus.plant(3).position_us(), 1800.0, 2.0 + 1e-9);
  EXPECT_THROW(r.bus.set_channel_dead(hal::kMaxChannels, true), std::out_of_range);
}

TEST(SimServoBus, ADeadBusTimesOutAndCountsHowLongItHasFailed) {
  BusRig r;
  r.relay.write(true);
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  ASSERT_EQ(r.bus.set_enabled(true), hal::Status::ok);
  for (int n = 0; n < 5; ++n) {
    r.wait_s(0.01);
    ASSERT_EQ(r.send({1700.0}), hal::Status::ok);
  }
  EXPECT_EQ(r.bus.health().frames_ok, 5u);
  EXPECT_EQ(r.bus.health().failing_for_ns, 0);

  r.bus.set_dead(true);
  hal::ServoFeedback fb;
  std::int64_t last_failing = -1;
  for (int n = 0; n < 10; ++n) {
    r.wait_s(0.01);
    EXPECT_EQ(r.send({1700.0}), hal::Status::timeout);
    const hal::BusHealth h = r.bus.health();
    EXPECT_EQ(h.timeouts, static_cast<std::uint64_t>(2 * n + 1));
    EXPECT_EQ(h.consecutive_failures, static_cast<std::uint32_t>(2 * n + 1));
    EXPECT_EQ(h.failing_for_ns, n * 10000000LL) << "since the first failed call";
    EXPECT_GE(h.failing_for_ns, last_failing);
    last_failing = h.failing_for_ns;
    EXPECT_EQ(r.bus.read(fb), hal::Status::timeout);
  }
  EXPECT_EQ(r.bus.set_enabled(false), hal::Status::timeout);
  EXPECT_EQ(r.bus.health().frames_ok, 5u);
  EXPECT_EQ(r.bus.health().failing_for_ns, 90000000LL);

  // Plugged back in: the next frame goes through and the failure counters clear.
  r.bus.set_dead(false);
  r.wait_s(0.01);
  EXPECT_EQ(r.send({1700.0}), hal::Status::ok);
  const hal::BusHealth h = r.bus.health();
  EXPECT_EQ(h.consecutive_failures, 0u);
  EXPECT_EQ(h.failing_for_ns, 0);
  EXPECT_EQ(h.frames_ok, 6u);
  EXPECT_EQ(h.timeouts, 21u);  // the totals are kept
  EXPECT_EQ(r.bus.read(fb), hal::Status::ok);
  // A second outage counts from its own start.
  r.bus.set_dead(true);
  r.wait_s(0.05);
  r.send({1700.0});
  r.wait_s(0.03);
  r.send({1700.0});
  EXPECT_EQ(r.bus.health().failing_for_ns, 30000000LL);
}

TEST(SimServoBus, AFrameReachesTheWireInWriteUnlessTheBusIsDead) {
  BusRig r;
  ASSERT_EQ(r.bus.open(), hal::Status::ok);
  hal::ServoFrame f;
  f.count = 1;
  f.pulse_us[0] = 1500.0;
  f.tick = 0;
  const std::int64_t before = hal::monotonic_ns();
  ASSERT_EQ(r.bus.write(f), hal::Status::ok);
  const hal::WireTime w = r.bus.wire_time(0);
  EXPECT_EQ(w.state, hal::WireTime::State::sent);
  EXPECT_GE(w.ns, before) << "on hal::monotonic_ns()'s timeline, not the virtual clock's";
  EXPECT_LE(w.ns, hal::monotonic_ns());
  r.bus.set_dead(true);
  f.tick = 1;
  EXPECT_EQ(r.bus.write(f), hal::Status::timeout);
  EXPECT_EQ(r.bus.wire_time(1).state, hal::WireTime::State::pending);
  r.bus.set_dead(false);
  f.tick = 2;
  ASSERT_EQ(r.bus.write(f), hal::Status::ok);
  EXPECT_EQ(r.bus.wire_time(1).state, hal::WireTime::State::missed) << "the dead bus never sent it";
  EXPECT_EQ(r.bus.wire_time(2).state, hal::WireTime::State::sent);
}

TEST(SimServoBus, ADeadBusStillOpensAsTimeout) {
  BusRig r;
  r.bus.set_dead(true);
  EXPECT_EQ(r.bus.open(), hal::Status::timeout);
}

// ---------------------------------------------------------------------------------------------
// GPIO and clock

TEST(SimDigitalIn, QueuesEdgesWithTheirTimestamps) {
  VirtualClock clock;
  SimDigitalIn in(clock);
  hal::EdgeEvent ev;
  bool level = true;
  EXPECT_EQ(in.read(level), hal::Status::ok);
  EXPECT_FALSE(level);
  EXPECT_FALSE(in.poll_edge(ev));

  clock.advance(5000000);
  in.press();
  in.press();  // already pressed: no second edge
  clock.advance(2000000);
  EXPECT_EQ(in.read(level), hal::Status::ok);
  EXPECT_TRUE(level);
  in.release();
  in.release();
  EXPECT_EQ(in.read(level), hal::Status::ok);
  EXPECT_FALSE(level);

  ASSERT_TRUE(in.poll_edge(ev));
  EXPECT_EQ(ev.edge, hal::Edge::rising);
  EXPECT_EQ(ev.timestamp_ns, 5000000);
  ASSERT_TRUE(in.poll_edge(ev));
  EXPECT_EQ(ev.edge, hal::Edge::falling);
  EXPECT_EQ(ev.timestamp_ns, 7000000);
  EXPECT_FALSE(in.poll_edge(ev));
}

TEST(SimDigitalIn, AFullQueueKeepsTheNewestEdges) {
  VirtualClock clock;
  SimDigitalIn in(clock);
  for (int n = 0; n < 20; ++n) {  // 40 edges
    clock.advance(1000);
    in.press();
    clock.advance(1000);
    in.release();
  }
  std::vector<hal::EdgeEvent> got;
  hal::EdgeEvent ev;
  while (in.poll_edge(ev)) got.push_back(ev);
  ASSERT_EQ(got.size(), 16u);
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].timestamp_ns, static_cast<std::int64_t>((40 - 16 + 1 + k) * 1000)) << k;
    EXPECT_EQ(got[k].edge, k % 2 == 0 ? hal::Edge::rising : hal::Edge::falling);
  }
}

TEST(SimDigitalIn, ABrokenLineFailsToRead) {
  VirtualClock clock;
  SimDigitalIn in(clock);
  in.set_broken(true);
  bool level = false;
  EXPECT_EQ(in.read(level), hal::Status::io_error);
  in.set_broken(false);
  EXPECT_EQ(in.read(level), hal::Status::ok);
}

TEST(SimDigitalOut, RemembersItsLevelAndCountsChanges) {
  SimDigitalOut out;
  EXPECT_FALSE(out.asserted());
  EXPECT_EQ(out.write(true), hal::Status::ok);
  out.write(true);
  EXPECT_TRUE(out.asserted());
  out.write(false);
  EXPECT_FALSE(out.asserted());
  EXPECT_EQ(out.changes(), 2);
}

TEST(VirtualClock, MovesOnlyForwardAndOnlyWhenAsked) {
  VirtualClock c;
  EXPECT_TRUE(c.is_virtual());
  EXPECT_EQ(c.now_ns(), 0);
  c.sleep_until(1000);
  EXPECT_EQ(c.now_ns(), 1000);
  c.sleep_until(500);  // in the past: returns at once
  EXPECT_EQ(c.now_ns(), 1000);
  c.advance(250);
  EXPECT_EQ(c.now_ns(), 1250);
  EXPECT_EQ(c.now_ns(), 1250);
}

}  // namespace
}  // namespace papilio::sim
