// BenchRig against the simulated sculpture, in lockstep: every pulse it writes, tick by tick, is
// read back from the simulated servo board, so the tests see exactly what a servo would get.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../../support/process.hpp"
#include "bench_support.hpp"
#include "papilio/app/bench/rig.hpp"

namespace {

using papilio::app::BenchRig;
using papilio::control::SafetyState;

constexpr std::size_t kFlap = 1;     // left_fore_flap: channel 1, -70..90°, 450°/s, 9000°/s²
constexpr std::size_t kAbdomen = 9;  // abdomen: channel 9, -40..20°

struct Rig {
  explicit Rig(const papilio::app::Settings& s) : rig(s, true) {
    std::string error;
    EXPECT_TRUE(rig.start(error)) << error;
  }
  papilio::sim::SimServoBus& bus() { return *rig.world().sim_bus(0); }
  // The pulse the board last received on joint j's channel.
  double written(std::size_t j) { return bus().target_us(rig.joint(j).channel); }
  BenchRig rig;
};

// Ticks until the rig is done (bounded), recording the pulses written to joint j.
std::vector<double> run(Rig& r, std::size_t j, int max_ticks = 100000) {
  std::vector<double> out;
  for (int k = 0; k < max_ticks && r.rig.busy(); ++k) {
    r.rig.tick();
    out.push_back(r.written(j));
  }
  EXPECT_FALSE(r.rig.busy()) << "still moving after " << max_ticks << " ticks";
  return out;
}

TEST(BenchRig, AMoveIsSlowRateLimitedAndEndsExactlyAtTheTarget) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  const double start = *r.rig.pulse_us(kFlap);
  std::string error;
  ASSERT_TRUE(r.rig.move(kFlap, 2300.0, false, error)) << error;
  const auto pulses = run(r, kFlap);
  ASSERT_GT(pulses.size(), 10u);
  const auto& js = s.joints[kFlap];
  const double T = s.period_s();
  double prev = r.rig.degrees(kFlap, start), prev_v = 0.0, peak = 0.0;
  for (std::size_t k = 0; k < pulses.size(); ++k) {
    const double deg = r.rig.degrees(kFlap, pulses[k]);
    const double v = (deg - prev) / T;
    // The guard's limits always; the ramp's fraction of them ([safety] homing_fraction) in effect.
    ASSERT_LE(std::abs(v), js.max_velocity_dps + 1e-6) << "tick " << k;
    ASSERT_LE(std::abs(v - prev_v) / T, js.max_accel_dps2 + 1e-6) << "tick " << k;
    ASSERT_GE(deg, js.min_deg - 1e-9);
    ASSERT_LE(deg, js.max_deg + 1e-9);
    ASSERT_GE(v, -1e-9) << "a move to a higher pulse never turns back";
    peak = std::max(peak, std::abs(v));
    prev = deg;
    prev_v = v;
  }
  EXPECT_LE(peak, s.safety.homing_fraction * js.max_velocity_dps * 1.02);
  EXPECT_NEAR(pulses.back(), 2300.0, 1e-6);
  EXPECT_NEAR(*r.rig.pulse_us(kFlap), 2300.0, 1e-6);
  // The other joints were held exactly where they were.
  EXPECT_NEAR(r.written(0), *r.rig.pulse_us(0), 1e-9);
}

TEST(BenchRig, PastTheConfiguredLimitsOnlyWithForceAndNeverPastTheServosRange) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  const double before = r.written(kAbdomen);
  const auto [at_min, at_max] = r.rig.limit_pulses(kAbdomen);  // abdomen: max_deg 20° = 1722 µs
  EXPECT_NEAR(at_max, 1722.0, 1e-9);
  std::string error;
  EXPECT_FALSE(r.rig.move(kAbdomen, 1800.0, false, error));
  EXPECT_NE(error.find("max_deg = 20"), std::string::npos) << error;
  EXPECT_NE(error.find("--force"), std::string::npos) << error;
  for (int k = 0; k < 50; ++k) r.rig.tick();
  EXPECT_DOUBLE_EQ(r.written(kAbdomen), before) << "a refused move sends nothing new";
  EXPECT_FALSE(r.rig.powered());
  EXPECT_FALSE(r.rig.move(kAbdomen, 2600.0, true, error)) << "2600 µs is past any hobby servo";
  EXPECT_NE(error.find("500..2500"), std::string::npos) << error;
  // With --force it goes there, smoothly, through the same guard.
  ASSERT_TRUE(r.rig.move(kAbdomen, 1800.0, true, error)) << error;
  const auto pulses = run(r, kAbdomen);
  EXPECT_NEAR(pulses.back(), 1800.0, 1e-6);
  for (std::size_t k = 1; k < pulses.size(); ++k) ASSERT_GE(pulses[k], pulses[k - 1] - 1e-9);
  // From out there, a move back towards the limits needs no --force; one further out does.
  EXPECT_TRUE(r.rig.move(kAbdomen, 1780.0, false, error)) << error;
  run(r, kAbdomen);
  EXPECT_FALSE(r.rig.move(kAbdomen, 1790.0, false, error));
}

TEST(BenchRig, PowerIsOnOnlyWhileTheBenchHoldsAJoint) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  for (int k = 0; k < 5; ++k) r.rig.tick();
  EXPECT_FALSE(r.rig.powered());
  EXPECT_FALSE(r.rig.world().relay().asserted());
  EXPECT_FALSE(r.bus().powered());
  std::string error;
  ASSERT_TRUE(r.rig.move(kFlap, 1700.0, false, error)) << error;
  r.rig.tick();
  EXPECT_TRUE(r.rig.powered());
  EXPECT_TRUE(r.bus().powered());
  EXPECT_EQ(r.rig.state(), SafetyState::homing);
  run(r, kFlap);
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::running) << "holding";
  EXPECT_TRUE(r.bus().powered());
  r.rig.release();
  for (int k = 0; k < 10 && r.rig.powered(); ++k) r.rig.tick();
  EXPECT_FALSE(r.rig.powered());
  EXPECT_FALSE(r.bus().powered());
  EXPECT_FALSE(r.rig.world().relay().asserted());
  EXPECT_EQ(r.rig.world().relay().changes(), 2) << "closed once, opened once";
  // The servo stays where it was let go (the sim holds still without power).
  const double at = r.bus().plant(s.joints[kFlap].channel).position_us();
  for (int k = 0; k < 50; ++k) r.rig.tick();
  EXPECT_DOUBLE_EQ(r.bus().plant(s.joints[kFlap].channel).position_us(), at);
  // A second move takes power again.
  ASSERT_TRUE(r.rig.move(kFlap, 1650.0, false, error)) << error;
  r.rig.tick();
  EXPECT_TRUE(r.rig.powered());
}

TEST(BenchRig, EstopCutsPowerOnTheNextTickAndNothingMovesUntilReset) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  std::string error;
  ASSERT_TRUE(r.rig.move(kFlap, 2400.0, false, error)) << error;
  for (int k = 0; k < 30; ++k) r.rig.tick();
  ASSERT_TRUE(r.rig.powered());
  r.rig.request_estop();  // as SIGUSR1 does
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::estop);
  EXPECT_FALSE(r.rig.powered());
  EXPECT_FALSE(r.rig.world().relay().asserted());
  EXPECT_FALSE(r.bus().powered());
  EXPECT_EQ(r.rig.estops(), 1);
  const int ch = s.joints[kFlap].channel;
  const double stopped = r.bus().plant(ch).position_us();
  for (int k = 0; k < 100; ++k) r.rig.tick();
  EXPECT_DOUBLE_EQ(r.bus().plant(ch).position_us(), stopped) << "nothing moves during the e-stop";
  EXPECT_FALSE(r.rig.busy());
  EXPECT_LT(*r.rig.pulse_us(kFlap), 2400.0 - 1.0) << "the move did not carry on";
  // The command follows the servo, so the frame waiting for the power holds it where it stopped.
  EXPECT_NEAR(r.written(kFlap), r.bus().plant(ch).position_us(), 1e-6);
  EXPECT_FALSE(r.rig.move(kFlap, 1500.0, false, error));
  EXPECT_NE(error.find("e-stop"), std::string::npos) << error;
  r.rig.request_reset();
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::idle);
  EXPECT_FALSE(r.rig.powered()) << "a reset alone moves nothing";
  EXPECT_TRUE(r.rig.move(kFlap, 1500.0, false, error)) << error;
  run(r, kFlap);
  EXPECT_NEAR(r.written(kFlap), 1500.0, 1e-6);
}

TEST(BenchRig, AResetIsRefusedWhileTheButtonIsHeld) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  ASSERT_NE(r.rig.world().estop(), nullptr);
  r.rig.world().estop()->press();
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::estop);
  r.rig.request_reset();
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::estop);
  EXPECT_EQ(r.rig.refused_resets(), 1);
  r.rig.world().estop()->release();
  r.rig.request_reset();
  r.rig.tick();
  EXPECT_EQ(r.rig.state(), SafetyState::idle);
}

TEST(BenchRig, ASweepStaysBetweenItsEndsReachesBothAndIsSlowedToTheLimits) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  std::string error;
  double period = 0.2;  // far too fast for 160° at a quarter of 450°/s
  ASSERT_TRUE(r.rig.sweep(kFlap, 900.0, 2200.0, period, 2, false, error)) << error;
  const auto& js = s.joints[kFlap];
  const double amp = std::abs(r.rig.degrees(kFlap, 2200.0) - r.rig.degrees(kFlap, 900.0)) / 2.0;
  EXPECT_NEAR(period, 2.0 * M_PI * amp / (s.safety.homing_fraction * js.max_velocity_dps), 1e-9);
  const auto pulses = run(r, kFlap);
  // After the lead-in (to 900 µs, downward from 1500) the sweep stays between its ends.
  std::size_t first = 0;
  while (first < pulses.size() && pulses[first] > 900.0 + 1e-6) ++first;
  ASSERT_LT(first, pulses.size());
  double lo = 1e9, hi = -1e9;
  int tops = 0;
  for (std::size_t k = first; k < pulses.size(); ++k) {
    lo = std::min(lo, pulses[k]);
    hi = std::max(hi, pulses[k]);
    if (k > first && k + 1 < pulses.size() && pulses[k] >= pulses[k - 1] && pulses[k] > pulses[k + 1]) ++tops;
  }
  EXPECT_NEAR(lo, 900.0, 1e-6);
  EXPECT_NEAR(hi, 2200.0, 0.5);
  EXPECT_EQ(tops, 2) << "two cycles";
  EXPECT_NEAR(pulses.back(), 900.0, 1e-6) << "a sweep ends where it began";
  const double ticks = static_cast<double>(pulses.size() - first);
  EXPECT_NEAR(ticks * s.period_s(), 2 * period, 0.05);
}

TEST(BenchRig, HoldBrakesWithinTheLimitsAndStopsShortOfTheTarget) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  std::string error;
  ASSERT_TRUE(r.rig.move(kFlap, 2400.0, false, error)) << error;
  for (int k = 0; k < 40; ++k) r.rig.tick();
  r.rig.hold();  // Ctrl-C
  const double T = s.period_s();
  double prev = r.rig.degrees(kFlap, r.written(kFlap)), prev_v = 0;
  const auto pulses = run(r, kFlap, 1000);
  ASSERT_FALSE(pulses.empty());
  for (double p : pulses) {
    const double deg = r.rig.degrees(kFlap, p);
    const double v = (deg - prev) / T;
    if (&p != &pulses.front()) {
      ASSERT_LE(std::abs(v - prev_v) / T, s.joints[kFlap].max_accel_dps2 + 1e-6);
    }
    prev = deg;
    prev_v = v;
  }
  EXPECT_LT(pulses.back(), 2300.0);
  EXPECT_TRUE(r.rig.powered()) << "holding, until released";
}

TEST(BenchRig, TheNextSessionStartsWhereTheLastOneLeftTheJoints) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  {
    Rig r(s);
    std::string error;
    ASSERT_TRUE(r.rig.move(kAbdomen, 1234.5, false, error)) << error;
    run(r, kAbdomen);
    r.rig.release();
    for (int k = 0; k < 10; ++k) r.rig.tick();
    r.rig.save_state();
  }
  Rig next(s);  // as a new process would: the simulated servos start at 1500 µs again
  ASSERT_TRUE(next.rig.pulse_us(kAbdomen));
  EXPECT_NEAR(*next.rig.pulse_us(kAbdomen), 1234.5, 1e-6);
  ASSERT_TRUE(next.rig.feedback_us(kAbdomen));
  EXPECT_NEAR(*next.rig.feedback_us(kAbdomen), 1234.5, 3.0) << "the sim servo is back where it was left";
  EXPECT_NEAR(*next.rig.pulse_us(0), 1500.0, 1e-6);
  // A move from there starts from there: no jump on the first tick.
  std::string error;
  ASSERT_TRUE(next.rig.move(kAbdomen, 1300.0, false, error)) << error;
  next.rig.tick();
  EXPECT_NEAR(next.written(kAbdomen), 1234.5, 1.0);
}

TEST(BenchRig, ALostBusEndsInAControlledStopWithThePowerOff) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  Rig r(s);
  std::string error;
  ASSERT_TRUE(r.rig.move(kFlap, 2400.0, false, error)) << error;
  for (int k = 0; k < 10; ++k) r.rig.tick();
  r.bus().set_dead(true);
  for (int k = 0; k < 200 && r.rig.fault() == papilio::control::StopReason::none; ++k) r.rig.tick();
  EXPECT_EQ(r.rig.fault(), papilio::control::StopReason::bus_lost);
  EXPECT_EQ(r.rig.lost_bus(), 0);
  for (int k = 0; k < 200 && r.rig.powered(); ++k) r.rig.tick();
  EXPECT_FALSE(r.rig.powered());
  EXPECT_FALSE(r.rig.move(kFlap, 1500.0, false, error));
  EXPECT_NE(error.find("bus lost"), std::string::npos) << error;
}

}  // namespace
