// The performer: what the servos perform (docs/flight-tuning.md, "What the servos perform"). Its
// speed window, its retargeting curve in motion, the jerk of its blends and the rule that a stroke
// changes only around mid-stroke. Property tests over random sculptures and speed profiles.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "papilio/control/performer.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::control {
namespace {

using flight::Angle;
using flight::kTwoPi;

constexpr double kDt = 1e-3;

JointSpec joint(Angle a, double vmax, double amax, double sign = 1.0) {
  JointSpec j;
  j.source = a;
  j.sign = sign;
  j.min_deg = -90.0;
  j.max_deg = 90.0;
  j.max_velocity_dps = vmax;
  j.max_accel_dps2 = amax;
  return j;
}

// The default sculpture's flaps and small joints (config/sim.toml's limits).
std::vector<JointSpec> sculpture() {
  return {joint(Angle::beta, 200, 4000), joint(Angle::gamma, 450, 9000), joint(Angle::gamma, 450, 9000, -1.0),
          joint(Angle::zeta, 300, 6000), joint(Angle::psi, 300, 6000),   joint(Angle::phi, 200, 4000)};
}

TEST(SpeedWindow, MeansTheLastNSamplesAndKeepsItsPrecisionOverMonths) {
  SpeedWindow w;
  EXPECT_EQ(w.mean(10), 0.0);
  for (int i = 1; i <= 5; ++i) w.push(i);
  EXPECT_DOUBLE_EQ(w.mean(2), 4.5);
  EXPECT_DOUBLE_EQ(w.mean(100), 3.0) << "fewer samples than asked: the mean of those there are";
  // Many laps of the ring (each rebases its sums): a window still means exactly its samples.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 3.0);
  std::vector<double> last;
  for (int i = 0; i < 20 * SpeedWindow::kMaxSamples + 17; ++i) {
    const double v = 1e3 + u(rng);  // large values: a drifting sum would show
    w.push(v);
    last.push_back(v);
  }
  for (const int n : {1, 7, 100, SpeedWindow::kMaxSamples - 1}) {
    double sum = 0.0;
    for (int k = 0; k < n; ++k) sum += last[last.size() - 1 - static_cast<std::size_t>(k)];
    EXPECT_NEAR(w.mean(n), sum / n, 1e-9) << n;
  }
  w.reset();
  EXPECT_EQ(w.mean(3), 0.0);
}

TEST(Performer, AGlideEasesTheStrokeToRestWithinTwoStrokesAndTheFlappingTakesUpAgain) {
  const flight::ManeuverParams m;
  const MotionLimiter lim(sculpture(), m, sampled_limits({}, 0.01));
  Performer p(m, lim);
  for (int k = 0; k < 20000; ++k) p.step(kDt, 0.65, 1.0);  // settle
  const double f = p.flap_frequency_hz(), level = p.flap_level();
  ASSERT_GT(level, 0.3);
  p.set_gliding(true);
  const auto two_strokes = static_cast<int>(2.0 / f / kDt);
  double worst_jerk = 0.0, v_prev = 0.0, a_prev = 0.0, x_prev = p.angles()[Angle::gamma];
  for (int k = 0; k < two_strokes; ++k) {
    p.step(kDt, 0.65, 1.0);
    const double x = p.angles()[Angle::gamma], v = (x - x_prev) / kDt, a = (v - v_prev) / kDt;
    if (k > 2) worst_jerk = std::max(worst_jerk, std::abs(a - a_prev) / kDt);
    x_prev = x, v_prev = v, a_prev = a;
  }
  EXPECT_LT(p.flap_level(), 0.05 * level) << "held within two strokes";
  EXPECT_NEAR(p.angles()[Angle::gamma], flight::deg2rad(m.angle[static_cast<int>(Angle::gamma)].mean_deg), 0.05);
  // Easing in is no harsher than the stroke itself: jerk under twice a full steady stroke's.
  const double steady_jerk =
      flight::deg2rad(m.angle[static_cast<int>(Angle::gamma)].amp_pp_deg) * 0.5 * level * std::pow(kTwoPi * f, 3);
  EXPECT_LT(worst_jerk, 2.0 * steady_jerk);
  EXPECT_NEAR(p.flap_frequency_hz(), f, 0.02 * f) << "the frequency went on following the speed";
  p.set_gliding(false);
  for (int k = 0; k < 4 * two_strokes; ++k) p.step(kDt, 0.65, 1.0);
  EXPECT_NEAR(p.flap_level(), level, 0.02 * level) << "the flapping took up again";
}

// A steady flight: the frequency and stroke each speed settles to. Strictly rising with speed, and
// what steady_flap() (the curve papilio check prints) says.
TEST(Performer, SteadyFrequencyRisesWithSpeedAndMatchesTheCurveCheckPrints) {
  const flight::ManeuverParams m;
  const MotionLimiter lim(sculpture(), m, sampled_limits({}, 0.01));
  double f_prev = 0.0;
  for (const double speed : {0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0}) {
    Performer p(m, lim);
    for (int k = 0; k < 20000; ++k) p.step(kDt, speed, 1.0);
    double f = 0.0, level = 0.0;
    p.steady_flap(speed, 1.0, f, level);
    EXPECT_NEAR(p.flap_frequency_hz(), f, 1e-6 * f) << speed;
    EXPECT_NEAR(p.flap_level(), level, 1e-6) << speed;
    EXPECT_GT(f, f_prev) << "at speed " << speed;
    f_prev = f;
  }
}

struct Motion {
  std::vector<double> x;  // the flap's angle, degrees, every kDt
};

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

// A speed profile of random steps every 1.5–4 s (a flight's legs and turns), read through the
// loop's window (the mean over the sculpture's last two strokes): the flap's angle over 60 s. The speeds
// keep σ above about 0.7, a cruise's range: a step down to a near hover (σ 0.2) shrinks a stroke by
// most of itself at mid-stroke, which the detector below reads as a dip, and the wing does slow
// nearly to a stop there, as the speed says. Left open in docs/flight-tuning.md.
Motion fly(std::mt19937_64& rng, const flight::ManeuverParams& m, const MotionLimiter& lim) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Performer p(m, lim);
  SpeedWindow window;
  Motion out;
  double speed = 0.6, next = 0.0;
  for (int k = 0; k < 60000; ++k) {
    if (k * kDt >= next) {
      speed = 0.55 + 0.45 * u(rng);
      next = k * kDt + 1.5 + 2.5 * u(rng);
    }
    window.push(speed);
    const double beat = p.flap_frequency_hz() > 0.0 ? 2.0 / (p.flap_frequency_hz() * kDt) : 4000.0;
    p.step(kDt, window.mean(static_cast<int>(std::min(beat, 4000.0))), 1.0);
    out.x.push_back(flight::rad2deg(p.angles()[Angle::gamma]));
  }
  return out;
}

// Over random sculptures and speed profiles that step: the joints stay inside their envelope
// (velocity and acceleration, with the margin's room), their jerk stays near a sinusoid's (the
// lags are continuous in acceleration), and no stroke hesitates: between two reversals the
// velocity never dips and recovers.
TEST(PerformerProperty, RandomSculpturesAndSpeedStepsStayInsideTheLimitsWithoutJerksOrHesitations) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int n = 0; n < 12; ++n) {
    SCOPED_TRACE(n);
    flight::ManeuverParams m;
    m.angle[1].amp_pp_deg = 60 + 120 * u(rng);
    const double vmax = 150 + 800 * u(rng), amax = 3000 + 20000 * u(rng);
    LimiterParams lp;
    lp.trade = 0.45 * u(rng);
    const MotionLimiter lim({joint(Angle::gamma, vmax, amax)}, m, sampled_limits(lp, 0.01));
    const Motion mo = fly(rng, m, lim);
    const std::vector<double>& x = mo.x;
    double v_max = 0.0, a_max = 0.0;
    std::vector<double> jerk;
    for (std::size_t i = 3; i < x.size(); ++i) {
      const double v = (x[i] - x[i - 1]) / kDt;
      const double a = (x[i] - 2 * x[i - 1] + x[i - 2]) / (kDt * kDt);
      v_max = std::max(v_max, std::abs(v));
      a_max = std::max(a_max, std::abs(a));
      jerk.push_back(std::abs(x[i] - 3 * x[i - 1] + 3 * x[i - 2] - x[i - 3]) / (kDt * kDt * kDt));
    }
    // The margin (0.9) leaves room for the lags to ask a hair more in a change; the loop's time
    // warp and guard hold the limits themselves (ControlLoopProperty).
    EXPECT_LE(v_max, vmax * 1.0);
    EXPECT_LE(a_max, amax * 1.05);
    // The steady sinusoid at the envelope's edge: its jerk is a·ω³ with a·ω = margin·vmax and
    // a·ω² <= margin·amax. Steps in speed may add their share, never spikes.
    double f = 0.0, level = 0.0;
    Performer(m, lim).steady_flap(1.0, 1.0, f, level);
    const double w = kTwoPi * f, a = 0.5 * m.angle[1].amp_pp_deg * level;
    EXPECT_LE(percentile(jerk, 0.99), 2.0 * a * w * w * w) << "jerk p99 beyond twice the sinusoid's";
    // Hesitations: split at reversals of the velocity's sign; within each half-stroke the speed
    // never falls under 15% of its peak and then climbs back over 40% of it.
    int hesitations = 0;
    std::size_t start = 2000;  // after the first strokes from rest
    for (std::size_t i = start + 1; i < x.size(); ++i) {
      const double v0 = x[i - 1] - x[i - 2], v1 = x[i] - x[i - 1];
      if ((v0 > 0) == (v1 > 0) && i + 1 < x.size()) continue;
      double peak = 0.0;
      for (std::size_t k = start; k < i; ++k) peak = std::max(peak, std::abs(x[k] - x[k - 1]));
      bool dipped = false;
      const std::size_t len = i - start, lo = start + len / 6, hi = i - len / 6;
      for (std::size_t k = lo; k < hi; ++k) {
        const double s = std::abs(x[k] - x[k - 1]);
        if (s < 0.15 * peak) dipped = true;
        else if (dipped && s > 0.4 * peak) {
          ++hesitations;
          break;
        }
      }
      start = i;
    }
    EXPECT_EQ(hesitations, 0);
  }
}

// The level changes only around mid-stroke: at a stroke end the stroke's growth is held, so the
// wing reaches its reversal on time, never pushed on by a growing amplitude.
TEST(Performer, AGrowingStrokeWaitsForMidStroke) {
  const flight::ManeuverParams m;
  const MotionLimiter lim(sculpture(), m, sampled_limits({}, 0.01));
  Performer p(m, lim);
  for (int k = 0; k < 10000; ++k) p.step(kDt, 0.5, 1.0);  // settle at a small stroke
  double moved_at_ends = 0.0, moved_mid = 0.0;
  for (int k = 0; k < 4000; ++k) {
    const double before = p.flap_level();
    p.step(kDt, 0.9, 1.0);  // then a burst of speed
    const double c = std::cos(p.flap_phase());
    (std::abs(c) > 0.99 ? moved_at_ends : moved_mid) += std::abs(p.flap_level() - before);
  }
  EXPECT_GT(moved_mid, 0.01) << "the stroke never grew: this tests nothing";
  EXPECT_LT(moved_at_ends, 0.02 * moved_mid) << "the stroke changed at its ends";
}

// Every joint of an accumulator shares its phase, level and frequency; mirrored joints mirror.
TEST(Performer, JointsOfOneAccumulatorStayExactlyCoupled) {
  const flight::ManeuverParams m;
  const MotionLimiter lim(sculpture(), m, sampled_limits({}, 0.01));
  Performer p(m, lim);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.4, 1.0);
  double speed = 0.6;
  for (int k = 0; k < 30000; ++k) {
    if (k % 700 == 0) speed = u(rng);
    p.step(kDt, speed, 1.0);
    // β, ζ and φ follow γ: their phases are γ's plus their own offset, exactly.
    const double phase = p.flap_phase();
    for (const Angle a : {Angle::beta, Angle::zeta, Angle::psi, Angle::phi}) {
      const flight::AngleParams& ap = m.angle[static_cast<int>(a)];
      const double want =
          flight::deg2rad(ap.amp_pp_deg * 0.5) * p.flap_level() * std::cos(phase + flight::deg2rad(ap.phase_deg)) +
          flight::deg2rad(ap.mean_deg);
      ASSERT_NEAR(p.angles()[a], want, 1e-12);
    }
  }
}

}  // namespace
}  // namespace papilio::control
