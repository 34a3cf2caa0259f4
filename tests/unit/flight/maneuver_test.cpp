// Unit tests of the five maneuvering angles (docs/model.md §2; §5 items 1-3 and σ of item 4).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <memory>
#include <numeric>
#include <random>
#include <vector>

#include "papilio/flight/maneuver.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::flight {
namespace {

constexpr double kDt = 0.001;

// The logistic curve written out independently of the library.
double sigma_ref(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return 1.0 / (1.0 + std::exp(-16.0 * (s - 0.5)));
}

// Half amplitude A = R_A / 2, phase p and mean m of angle i, radians.
double half_amp(const ManeuverParams& p, int i) { return deg2rad(0.5 * p.angle[i].amp_pp_deg); }
double phase_off(const ManeuverParams& p, int i) { return deg2rad(p.angle[i].phase_deg); }
double mean_of(const ManeuverParams& p, int i) { return deg2rad(p.angle[i].mean_deg); }

// Wraps an angle to (-π, π].
double wrap_pi(double a) { return std::remainder(a, kTwoPi); }

// Runs `m` until `cycles` more flapping cycles have completed at constant speed and tempo.
void settle(Maneuver& m, double speed, double tempo, std::uint64_t cycles) {
  const std::uint64_t target = m.flap_cycles() + cycles;
  for (long k = 0; k < 2'000'000 && m.flap_cycles() < target; ++k) m.step(kDt, speed, tempo);
  ASSERT_GE(m.flap_cycles(), target) << "did not complete the requested cycles";
}

// ---------------------------------------------------------------------------------------------
// σ and the blend

// docs/model.md §2: σ(s) = 1 / (1 + exp(-16 (s - 0.5))).
TEST(Logistic, MatchesTabulatedValues) {
  EXPECT_DOUBLE_EQ(logistic(0.5), 0.5);
  EXPECT_NEAR(logistic(0.0), 1.0 / (1.0 + std::exp(8.0)), 1e-17);
  EXPECT_NEAR(logistic(0.0), 3.353501304664781e-4, 1e-15);
  EXPECT_NEAR(logistic(1.0), 1.0 / (1.0 + std::exp(-8.0)), 1e-15);
  EXPECT_NEAR(logistic(0.25), 1.0 / (1.0 + std::exp(4.0)), 1e-15);
  EXPECT_NEAR(logistic(0.75), 1.0 / (1.0 + std::exp(-4.0)), 1e-15);
  // Symmetric about the midpoint: σ(0.5 + x) + σ(0.5 - x) = 1.
  for (double x = 0.0; x <= 0.5; x += 0.05) EXPECT_NEAR(logistic(0.5 + x) + logistic(0.5 - x), 1.0, 1e-15);
}

TEST(Logistic, ClampsTheNormalisedSpeed) {
  EXPECT_EQ(logistic(-3.0), logistic(0.0));
  EXPECT_EQ(logistic(7.0), logistic(1.0));
}

TEST(Logistic, HonoursSteepnessAndMidpoint) {
  EXPECT_DOUBLE_EQ(logistic(0.3, 10.0, 0.3), 0.5);
  EXPECT_NEAR(logistic(0.4, 10.0, 0.3), 1.0 / (1.0 + std::exp(-1.0)), 1e-15);
}

TEST(Logistic, IsStrictlyIncreasing) {
  double prev = logistic(0.0);
  for (int k = 1; k <= 100; ++k) {
    const double v = logistic(k / 100.0);
    EXPECT_GT(v, prev);
    prev = v;
  }
}

// smoothstep x²(3 - 2x) and its slope 6x(1 - x), written out here.
double smooth_ref(double x) { return x * x * (3.0 - 2.0 * x); }
double smooth_slope_ref(double x) { return 6.0 * x * (1.0 - x); }

TEST(Blended, FromOrToZeroIsALinearSmoothstep) {
  for (double x : {0.0, 0.25, 0.5, 0.8, 1.0}) {
    const Blended up{0.0, 4.0, x}, down{2.0, 0.0, x};
    EXPECT_NEAR(up.value(), 4.0 * smooth_ref(x), 1e-15) << x;
    EXPECT_NEAR(up.slope(), 4.0 * smooth_slope_ref(x), 1e-15) << x;
    EXPECT_NEAR(down.value(), 2.0 - 2.0 * smooth_ref(x), 1e-15) << x;
    EXPECT_NEAR(down.slope(), -2.0 * smooth_slope_ref(x), 1e-15) << x;
  }
  EXPECT_DOUBLE_EQ((Blended{0.0, 4.0, 0.5}.value()), 2.0);
  EXPECT_DOUBLE_EQ((Blended{0.0, 4.0, 0.25}.value()), 4.0 * 0.15625);
}

TEST(Blended, BetweenPositiveValuesIsGeometric) {
  // maneuver.hpp: geometric between two positive values, so a product of two blended parameters
  // never overshoots both ends. Half way from 1 to 4 is √(1·4) = 2.
  EXPECT_NEAR((Blended{1.0, 4.0, 0.5}.value()), 2.0, 1e-15);
  EXPECT_NEAR((Blended{9.0, 1.0, 0.5}.value()), 3.0, 1e-15);
  for (double x : {0.0, 0.1, 0.3, 0.5, 0.9, 1.0}) {
    const Blended b{1.5, 6.0, x};
    EXPECT_NEAR(b.value(), 1.5 * std::pow(4.0, smooth_ref(x)), 1e-14) << x;
    EXPECT_NEAR(b.slope(), b.value() * std::log(4.0) * smooth_slope_ref(x), 1e-13) << x;
    // A product of one rising and one falling blend stays between its end values.
    const Blended falling{6.0, 1.5, x};
    EXPECT_NEAR(b.value() * falling.value(), 9.0, 1e-12);
  }
}

TEST(Blended, HitsItsEndsWithZeroSlopeAndSlopeIsTheDerivative) {
  for (auto [from, to] : {std::pair{1.0, 3.0}, std::pair{0.0, 2.5}, std::pair{5.0, 0.0}, std::pair{8.0, 0.5}}) {
    EXPECT_DOUBLE_EQ((Blended{from, to, 0.0}.value()), from);
    EXPECT_NEAR((Blended{from, to, 1.0}.value()), to, 1e-14);
    EXPECT_EQ((Blended{from, to, 0.0}.slope()), 0.0);
    EXPECT_EQ((Blended{from, to, 1.0}.slope()), 0.0);
    double prev = from;
    for (double x = 0.05; x < 1.0; x += 0.05) {
      const Blended lo{from, to, x - 1e-6}, hi{from, to, x + 1e-6}, mid{from, to, x};
      EXPECT_NEAR((hi.value() - lo.value()) / 2e-6, mid.slope(), 1e-6 * (1.0 + std::abs(to - from)));
      // Monotone from `from` to `to`.
      EXPECT_GE((mid.value() - prev) * (to - from), 0.0);
      prev = mid.value();
    }
  }
}

TEST(Blended, FromNearZeroWithASteepStartSlopeStaysBetweenItsEnds) {
  // A glide's end: the level leaves a near-zero value while it still falls. Geometric, the carried
  // slope would be divided by that value (exp(-1 / 0.002 · ...) and then its rise without bound);
  // linear it stays a bounded cubic.
  for (const double slope : {-1.0, 1.0, -50.0, 50.0}) {
    Blended b{0.002, 0.9, 0.0, slope};
    double lo = 1e9, hi = -1e9;
    for (double x = 0.0; x <= 1.0; x += 0.01) {
      b.progress = x;
      ASSERT_TRUE(std::isfinite(b.value())) << slope << " at " << x;
      lo = std::min(lo, b.value());
      hi = std::max(hi, b.value());
    }
    // The carry term h(1-h)² peaks at 4/27 of the slope.
    EXPECT_GE(lo, std::min(0.002, 0.9) - std::abs(slope) * 4.0 / 27.0 - 1e-12) << slope;
    EXPECT_LE(hi, 0.9 + std::abs(slope) * 4.0 / 27.0 + 1e-12) << slope;
  }
  // A gentle slope between two positive values stays geometric.
  EXPECT_NEAR((Blended{1.0, 4.0, 0.5, 0.0}.value()), 2.0, 1e-15);
}

TEST(Blended, RetargetStartsFromTheCurrentValue) {
  Blended b{0.0, 4.0, 0.5};
  const double before = b.value();
  b.retarget(-1.0);
  EXPECT_DOUBLE_EQ(b.value(), before);
  EXPECT_DOUBLE_EQ(b.from, before);
  EXPECT_DOUBLE_EQ(b.to, -1.0);
  EXPECT_DOUBLE_EQ(b.progress, 0.0);
}

TEST(AngleNames, ParseEveryAngleAndRejectUnknown) {
  for (int i = 0; i < kAngleCount; ++i) {
    const auto a = angle_from_name(kAngleNames[i]);
    ASSERT_TRUE(a.has_value());
    EXPECT_EQ(static_cast<int>(*a), i);
  }
  EXPECT_EQ(angle_from_name("zeta"), Angle::zeta);
  EXPECT_FALSE(angle_from_name("theta").has_value());
  EXPECT_FALSE(angle_from_name("").has_value());
}

// ---------------------------------------------------------------------------------------------
// Table 3 defaults (docs/model.md §2)

TEST(ManeuverParams, DefaultsAreModelMdTable3AsTuned) {
  const ManeuverParams p;
  // γ: 0-11 Hz, 150° peak to peak, phase 0°, mean 10°.
  EXPECT_EQ(p.angle[1].freq_max_hz, 11.0);
  EXPECT_EQ(p.angle[1].amp_pp_deg, 150.0);
  EXPECT_EQ(p.angle[1].phase_deg, 0.0);
  EXPECT_EQ(p.angle[1].mean_deg, 10.0);
  EXPECT_EQ(p.angle[1].follows, Angle::gamma);
  // ζ follows γ: 10°, -90°, 0°.
  EXPECT_EQ(p.angle[2].amp_pp_deg, 10.0);
  EXPECT_EQ(p.angle[2].phase_deg, -90.0);
  EXPECT_EQ(p.angle[2].follows, Angle::gamma);
  // ψ follows γ: 20°, 0°, 0°.
  EXPECT_EQ(p.angle[3].amp_pp_deg, 20.0);
  EXPECT_EQ(p.angle[3].phase_deg, 0.0);
  EXPECT_EQ(p.angle[3].mean_deg, 0.0);
  // φ follows γ: 35°, -180°, -10°.
  EXPECT_EQ(p.angle[4].amp_pp_deg, 35.0);
  EXPECT_EQ(p.angle[4].phase_deg, -180.0);
  EXPECT_EQ(p.angle[4].mean_deg, -10.0);
  // β: 30° peak to peak, -90°; the tuned default follows γ with mean -A (docs/flight-tuning.md).
  EXPECT_EQ(p.angle[0].amp_pp_deg, 30.0);
  EXPECT_EQ(p.angle[0].phase_deg, -90.0);
  EXPECT_EQ(p.window_cycles, 10);
  EXPECT_EQ(p.u_max_mps, 3.0);
}

TEST(Maneuver, StartsAtTheMeanPose) {
  const Maneuver m;
  const AngleSet pose = m.mean_pose();
  for (int i = 0; i < kAngleCount; ++i) {
    EXPECT_DOUBLE_EQ(pose.v[i], mean_of(m.params(), i));
    EXPECT_DOUBLE_EQ(m.angles().v[i], pose.v[i]);
    EXPECT_EQ(m.rates().v[i], 0.0);
  }
  EXPECT_EQ(m.flap_cycles(), 0u);
  EXPECT_EQ(m.flap_frequency_hz(), 0.0);
}

// ---------------------------------------------------------------------------------------------
// §5.1: closed form at constant speed

struct ConstantSpeedCase {
  double speed;
  double tempo;
};

class ManeuverConstantSpeed : public ::testing::TestWithParam<ConstantSpeedCase> {};

TEST_P(ManeuverConstantSpeed, EveryAngleMatchesItsClosedForm) {
  const auto [s, tempo] = GetParam();
  Maneuver m;
  settle(m, s, tempo, 40);
  const ManeuverParams& p = m.params();
  const double sig = sigma_ref(s);
  const double f = p.angle[1].freq_max_hz * sig * tempo;

  EXPECT_NEAR(m.flap_frequency_hz(), f, 1e-12 * f);
  EXPECT_NEAR(m.flap_amplitude_pp_deg(), p.angle[1].amp_pp_deg * sig, 1e-12);

  double prev_phase = m.flap_phase();
  for (int k = 0; k < 3000; ++k) {
    m.step(kDt, s, tempo);
    const double phi = m.flap_phase();
    ASSERT_GE(phi, 0.0);
    ASSERT_LT(phi, kTwoPi);
    // Φ advances by exactly 2π f Δt.
    ASSERT_NEAR(wrap_pi(phi - prev_phase), kTwoPi * f * kDt, 1e-12) << "step " << k;
    prev_phase = phi;
    for (int i = 0; i < kAngleCount; ++i) {
      const double arg = phi + phase_off(p, i);
      const double want = half_amp(p, i) * sig * std::cos(arg) + mean_of(p, i);
      const double want_rate = -half_amp(p, i) * sig * std::sin(arg) * kTwoPi * f;
      ASSERT_NEAR(m.angles().v[i], want, 1e-9) << kAngleNames[i] << " step " << k;
      ASSERT_NEAR(m.rates().v[i], want_rate, 1e-9 * (1.0 + std::abs(want_rate))) << kAngleNames[i] << " step " << k;
    }
  }
}

TEST_P(ManeuverConstantSpeed, CyclesStartAtTheTopOfTheStroke) {
  const auto [s, tempo] = GetParam();
  Maneuver m;
  settle(m, s, tempo, 12);
  const ManeuverParams& p = m.params();
  const double f = p.angle[1].freq_max_hz * sigma_ref(s) * tempo;
  const double top = half_amp(p, 1) * sigma_ref(s) + mean_of(p, 1);
  const std::uint64_t c0 = m.flap_cycles();
  const long steps = std::lround(5.0 / f / kDt);  // five cycles
  int starts = 0;
  for (long k = 0; k < steps; ++k) {
    const std::uint64_t before = m.flap_cycles();
    m.step(kDt, s, tempo);
    if (m.flap_cycles() == before) continue;
    ++starts;
    // The step that starts a cycle lands just past Φ = 0, where γ is at its highest.
    EXPECT_LT(m.flap_phase(), kTwoPi * f * kDt + 1e-12);
    EXPECT_NEAR(m.angles()[Angle::gamma], top, half_amp(p, 1) * 0.5 * std::pow(kTwoPi * f * kDt, 2) + 1e-12);
  }
  EXPECT_GE(starts, 4);
  EXPECT_LE(starts, 6);
  EXPECT_EQ(m.flap_cycles() - c0, static_cast<std::uint64_t>(starts));
}

// s = 0.35 gives f ≈ 0.9 Hz, so cycles last longer than max_update_interval_s and the mid-cycle
// re-evaluation runs too; s = 1 is the saturated end; tempo scales the frequency.
INSTANTIATE_TEST_SUITE_P(SpeedsAndTempos, ManeuverConstantSpeed,
                         ::testing::Values(ConstantSpeedCase{1.0, 1.0}, ConstantSpeedCase{0.8, 1.0},
                                           ConstantSpeedCase{0.5, 1.0}, ConstantSpeedCase{0.35, 1.0},
                                           ConstantSpeedCase{0.65, 1.7}, ConstantSpeedCase{1.0, 2.5}));

TEST(Maneuver, FrequencyScalesWithTempo) {
  Maneuver a, b;
  settle(a, 0.9, 1.0, 30);
  settle(b, 0.9, 2.0, 30);
  EXPECT_NEAR(b.flap_frequency_hz(), 2.0 * a.flap_frequency_hz(), 1e-12);
  // The amplitude does not depend on tempo.
  EXPECT_NEAR(b.flap_amplitude_pp_deg(), a.flap_amplitude_pp_deg(), 1e-12);
}

TEST(Maneuver, OwnAccumulatorRunsAtItsOwnFrequency) {
  // The table's own reading of β: 0-3 Hz on its own accumulator, 30°, -90°, mean 0°.
  ManeuverParams params;
  params.angle[0] = {3.0, 30.0, -90.0, 0.0, Angle::beta};
  Maneuver m(params);
  const double s = 0.9, tempo = 1.3;
  settle(m, s, tempo, 120);  // ≥ 40 of β's cycles at 3/11 of the flap rate
  const double sig = sigma_ref(s);
  const double fb = 3.0 * sig * tempo;
  const double hb = deg2rad(15.0) * sig;
  EXPECT_NEAR(m.flap_frequency_hz(), 11.0 * sig * tempo, 1e-12);

  // β = hb cos(Φβ - 90°) = hb sin Φβ and β' = hb 2π fb cos Φβ: recover Φβ from both.
  auto beta_phase = [&] {
    return std::atan2(m.angles()[Angle::beta] / hb, m.rates()[Angle::beta] / (hb * kTwoPi * fb));
  };
  double prev = beta_phase();
  for (int k = 0; k < 2000; ++k) {
    m.step(kDt, s, tempo);
    // The recovered point lies on the unit circle: β has exactly amplitude hb at frequency fb.
    const double sn = m.angles()[Angle::beta] / hb;
    const double cs = m.rates()[Angle::beta] / (hb * kTwoPi * fb);
    ASSERT_NEAR(sn * sn + cs * cs, 1.0, 1e-9);
    const double ph = beta_phase();
    ASSERT_NEAR(wrap_pi(ph - prev), kTwoPi * fb * kDt, 1e-9) << "step " << k;
    prev = ph;
    // The four followers still run on the flapping accumulator.
    const double phi = m.flap_phase();
    for (int i = 1; i < kAngleCount; ++i) {
      const double want = half_amp(params, i) * sig * std::cos(phi + phase_off(params, i)) + mean_of(params, i);
      ASSERT_NEAR(m.angles().v[i], want, 1e-9);
    }
  }
}

TEST(Maneuver, FollowChainsResolveToTheOwner) {
  // ψ follows ζ, which follows γ: ψ must end up on γ's accumulator, as by default.
  ManeuverParams chained;
  chained.angle[3].follows = Angle::zeta;
  chained.angle[4].follows = Angle::psi;
  Maneuver a, b(chained);
  for (int k = 0; k < 3000; ++k) {
    const double s = 0.4 + 0.5 * std::sin(k * 0.003);
    a.step(kDt, s);
    b.step(kDt, s);
    for (int i = 0; i < kAngleCount; ++i) ASSERT_EQ(a.angles().v[i], b.angles().v[i]);
  }
}

// ---------------------------------------------------------------------------------------------
// The cycle rule: c_next = 0.5 mean(last k cycles) + 0.5 c_now, applied at the top of the stroke.

void check_sliding_window(int window) {
  ManeuverParams params;
  params.window_cycles = window;
  Maneuver m(params);
  const double s1 = 1.0, s2 = 0.6;  // both fast enough that no cycle outlasts 0.5 s
  settle(m, s1, 1.0, 30);
  const double f1 = 11.0 * sigma_ref(s1), l1 = sigma_ref(s1);
  const double f2 = 11.0 * sigma_ref(s2), l2 = sigma_ref(s2);

  // Expected targets, by the rule written out here.
  std::deque<double> hf(window, f1), hl(window, l1);
  std::vector<double> want_f, want_l;
  for (int c = 0; c < 15; ++c) {
    const double mf = std::accumulate(hf.begin(), hf.end(), 0.0) / window;
    const double ml = std::accumulate(hl.begin(), hl.end(), 0.0) / window;
    want_f.push_back(0.5 * mf + 0.5 * f2);
    want_l.push_back(0.5 * ml + 0.5 * l2);
    hf.pop_front();
    hf.push_back(want_f.back());
    hl.pop_front();
    hl.push_back(want_l.back());
  }

  // Observed: the settled value at the end of each cycle (each blend finishes within its cycle).
  std::vector<double> got_f, got_l;
  double prev_f = m.flap_frequency_hz(), prev_l = m.flap_amplitude_pp_deg() / 150.0;
  for (long k = 0; k < 100000 && got_f.size() < want_f.size() + 1; ++k) {
    const std::uint64_t before = m.flap_cycles();
    m.step(kDt, s2);
    if (m.flap_cycles() != before) {
      got_f.push_back(prev_f);
      got_l.push_back(prev_l);
    }
    prev_f = m.flap_frequency_hz();
    prev_l = m.flap_amplitude_pp_deg() / 150.0;
  }
  ASSERT_EQ(got_f.size(), want_f.size() + 1);
  EXPECT_NEAR(got_f[0], f1, 1e-9);  // the cycle running when the speed changed
  for (std::size_t c = 0; c < want_f.size(); ++c) {
    EXPECT_NEAR(got_f[c + 1], want_f[c], 1e-9) << "cycle " << c;
    EXPECT_NEAR(got_l[c + 1], want_l[c], 1e-12) << "cycle " << c;
  }
}

TEST(Maneuver, CycleRuleAppliesTheSlidingWindowOfTen) { check_sliding_window(10); }
TEST(Maneuver, CycleRuleHonoursAShorterWindow) { check_sliding_window(3); }

TEST(Maneuver, LongCyclesAreReEvaluatedMidCycle) {
  // At rest a flapping cycle lasts ~270 s; the mid-cycle re-evaluation must respond within
  // max_update_interval_s plus the blend, not at the end of the cycle.
  ManeuverParams never;
  never.max_update_interval_s = 1e9;
  Maneuver m, frozen(never);
  for (int k = 0; k < 3000; ++k) {
    m.step(kDt, 0.0);
    frozen.step(kDt, 0.0);
  }
  EXPECT_LT(m.flap_frequency_hz(), 0.01);
  for (int k = 0; k < 800; ++k) {
    m.step(kDt, 1.0);
    frozen.step(kDt, 1.0);
  }
  EXPECT_GT(m.flap_frequency_hz(), 5.0);  // the first re-evaluation alone gives 0.5·(rest) + 0.5·11 Hz
  EXPECT_LT(m.flap_frequency_hz(), 11.0);
  EXPECT_LT(frozen.flap_frequency_hz(), 0.01);  // waits for the ~270 s cycle to end
}

// ---------------------------------------------------------------------------------------------
// §5.2: the shared accumulator keeps the phase offsets exactly, at any speed and while it changes.

using Schedule = std::function<double(double /*t*/)>;

// A few speed schedules: steps up and down, and random steps every 100-500 ms.
Schedule rest_to_full() {
  return [](double t) { return t < 2.0 ? 0.0 : 1.0; };
}
Schedule full_to_slow() {
  return [](double t) { return t < 3.0 ? 1.0 : 0.2; };
}
Schedule mid_to_full() {
  return [](double t) { return t < 20.007 ? 0.39 : 1.0; };
}
Schedule random_steps(std::uint64_t seed) {
  auto times = std::make_shared<std::vector<std::pair<double, double>>>();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (double t = 0.0; t < 1000.0; t += 0.1 + 0.4 * u(rng)) times->push_back({t, u(rng)});
  return [times](double t) {
    auto it = std::upper_bound(times->begin(), times->end(), std::make_pair(t, 2.0));
    return it == times->begin() ? 0.0 : std::prev(it)->second;
  };
}

void check_phase_locking(const ManeuverParams& params, const Schedule& speed, double seconds) {
  Maneuver m(params);
  const long steps = std::lround(seconds / kDt);
  for (long k = 0; k < steps; ++k) {
    m.step(kDt, speed(k * kDt));
    const double level = m.flap_amplitude_pp_deg() / params.angle[1].amp_pp_deg;
    const double phi = m.flap_phase();
    // Every follower is A·level·cos(Φ + p) + m of the one accumulator.
    double norm[kAngleCount] = {};
    for (int i = 0; i < kAngleCount; ++i) {
      if (params.angle[i].follows != Angle::gamma) continue;
      const double a = m.angles().v[i] - mean_of(params, i);
      ASSERT_NEAR(a, half_amp(params, i) * level * std::cos(phi + phase_off(params, i)), 1e-12)
          << kAngleNames[i] << " step " << k;
      norm[i] = a / half_amp(params, i);
    }
    // Without the accessors: ψ (0°) equals γ, φ (-180°) is its opposite, ζ (-90°) is its
    // quadrature: γ = level cos Φ, ζ = level sin Φ, so ζ peaks a quarter cycle after γ.
    ASSERT_NEAR(norm[3], norm[1], 1e-12);
    ASSERT_NEAR(norm[4], -norm[1], 1e-12);
    ASSERT_NEAR(std::hypot(norm[1], norm[2]), level, 1e-12);
    if (level > 1e-3) {
      ASSERT_NEAR(wrap_pi(std::atan2(norm[2], norm[1]) - phi), 0.0, 1e-9) << "step " << k;
    }
  }
}

TEST(ManeuverPhaseLock, OffsetsHoldAtConstantSpeed) {
  check_phase_locking(
      ManeuverParams{}, [](double) { return 0.8; }, 5.0);
}
TEST(ManeuverPhaseLock, OffsetsHoldWhileSpeedSteps) {
  check_phase_locking(ManeuverParams{}, rest_to_full(), 6.0);
  check_phase_locking(ManeuverParams{}, full_to_slow(), 8.0);
}
TEST(ManeuverPhaseLock, OffsetsHoldUnderRandomSpeedSteps) {
  check_phase_locking(ManeuverParams{}, random_steps(11), 30.0);
}
TEST(ManeuverPhaseLock, DefaultBetaIsLockedToTheFlap) {
  // The tuned default: β = 15° cos(Φ - 90°) - 15°, level at mid-downstroke, nose-up at mid-upstroke.
  Maneuver m;
  settle(m, 1.0, 1.0, 20);
  const ManeuverParams& p = m.params();
  for (int k = 0; k < 500; ++k) {
    m.step(kDt, 1.0);
    const double level = m.flap_amplitude_pp_deg() / 150.0;
    ASSERT_NEAR(m.angles()[Angle::beta], deg2rad(15.0) * level * std::sin(m.flap_phase()) - deg2rad(15.0), 1e-12);
    ASSERT_EQ(p.angle[0].follows, Angle::gamma);
  }
}

// ---------------------------------------------------------------------------------------------
// §5.3: no jumps. The per-step change is bounded by the analytic rate, and the rate is continuous.

// A bound on |θ''| for angle i near frequency f (Hz), from θ = A λ(t) cos Φ(t) with λ and f moved
// by smoothsteps at progress rate R = max(f / blend_cycle_fraction, 1 / blend_max_s):
// |θ''| <= A (|λ''| + 2|λ'|ω + λω² + λ|ω'|), |λ'| <= 1.5R, |λ''| <= 6R² + 9R f_max, |ω'| <= 3πR f_max.
double second_derivative_bound(const ManeuverParams& p, int i, double f, double f_max) {
  const double R = std::max(f / p.blend_cycle_fraction, 1.0 / p.blend_max_s);
  const double w = kTwoPi * f;
  return half_amp(p, i) * (6.0 * R * R + 9.0 * R * f_max + 3.0 * R * w + w * w + 3.0 * kPi * R * f_max);
}
// A bound on |θ'''| in the same spirit, for the trapezoid rule's remainder.
double third_derivative_bound(const ManeuverParams& p, int i, double f, double f_max) {
  const double R = std::max(f / p.blend_cycle_fraction, 1.0 / p.blend_max_s);
  const double w = kTwoPi * f;
  const double wm = kTwoPi * f_max;
  return half_amp(p, i) * 4.0 * (12.0 * R * R * R + w * w * w + 6.0 * R * R * wm + 6.0 * R * wm * wm);
}

struct Trace {
  std::vector<AngleSet> angle, rate;
  std::vector<double> freq;
};

Trace run(const ManeuverParams& params, const Schedule& speed, double seconds, double tempo = 1.0) {
  Maneuver m(params);
  Trace tr;
  tr.angle.push_back(m.angles());
  tr.rate.push_back(m.rates());
  tr.freq.push_back(m.flap_frequency_hz());
  const long steps = std::lround(seconds / kDt);
  for (long k = 0; k < steps; ++k) {
    m.step(kDt, speed(k * kDt), tempo);
    tr.angle.push_back(m.angles());
    tr.rate.push_back(m.rates());
    tr.freq.push_back(m.flap_frequency_hz());
  }
  return tr;
}

// The analytic rates are exact except while a blend accelerates itself (its progress rate grows
// with f, which the blend is raising): rates() uses the progress rate of the step's start, which lags
// by up to ~5% when f climbs 6% per step at start-up. Rate checks allow this much.
constexpr double kRateTolerance = 0.1;

// Value continuity: |Δθ| <= max(|θ'| at both ends) Δt + |θ''|max Δt²/8, and the trapezoid rule with
// the analytic rates predicts Δθ to within its remainder, the rate tolerance and half the rate change
// (so a jump in the value of more than about 1e-3 rad fails, while a kink in the slope alone does not).
void check_value_continuity(const Trace& tr, const ManeuverParams& p, double tempo) {
  const double f_max = p.angle[1].freq_max_hz * tempo;
  for (std::size_t n = 1; n < tr.angle.size(); ++n) {
    const double f = std::max(tr.freq[n - 1], tr.freq[n]);
    for (int i = 0; i < kAngleCount; ++i) {
      const double d = tr.angle[n].v[i] - tr.angle[n - 1].v[i];
      const double r0 = tr.rate[n - 1].v[i], r1 = tr.rate[n].v[i];
      const double rmax = std::max(std::abs(r0), std::abs(r1));
      const double b2 = second_derivative_bound(p, i, f, f_max);
      const double b3 = third_derivative_bound(p, i, f, f_max);
      ASSERT_LE(std::abs(d), rmax * kDt * (1.0 + kRateTolerance) + b2 * kDt * kDt / 8.0 + 1e-12)
          << kAngleNames[i] << " step " << n;
      ASSERT_LE(std::abs(d - 0.5 * (r0 + r1) * kDt),
                (0.5 * std::abs(r1 - r0) + kRateTolerance * rmax) * kDt + b3 * kDt * kDt * kDt / 12.0 + 1e-12)
          << kAngleNames[i] << " step " << n;
    }
  }
}

// Slope continuity: the analytic rate changes per step by at most |θ''|max Δt; it is the slope of
// the angle (the trapezoid rule holds to the rate tolerance and its O(Δt³) remainder); and no single
// step changes the slope much more than its neighbours do, neither the analytic rate nor the angle's
// own second difference (a kink shows as an isolated spike there, a smooth blend does not).
void check_slope_continuity(const Trace& tr, const ManeuverParams& p, double tempo) {
  const double f_max = p.angle[1].freq_max_hz * tempo;
  auto spike_free = [](double before, double now, double after, double floor) {
    return std::abs(now) <= 4.0 * std::max(std::abs(before), std::abs(after)) + floor;
  };
  for (std::size_t n = 1; n < tr.angle.size(); ++n) {
    const double f = std::max(tr.freq[n - 1], tr.freq[n]);
    for (int i = 0; i < kAngleCount; ++i) {
      const auto th = [&](std::size_t j) { return tr.angle[j].v[i]; };
      const auto rt = [&](std::size_t j) { return tr.rate[j].v[i]; };
      const double d = th(n) - th(n - 1);
      const double r0 = rt(n - 1), r1 = rt(n);
      const double b2 = second_derivative_bound(p, i, f, f_max);
      const double b3 = third_derivative_bound(p, i, f, f_max);
      const double floor = 1e-7 * half_amp(p, i);
      ASSERT_LE(std::abs(r1 - r0), b2 * kDt) << kAngleNames[i] << " step " << n;
      ASSERT_LE(std::abs(d - 0.5 * (r0 + r1) * kDt),
                kRateTolerance * std::max(std::abs(r0), std::abs(r1)) * kDt + b3 * kDt * kDt * kDt / 12.0 + 1e-12)
          << kAngleNames[i] << " step " << n << ": rate " << r0 << " -> " << r1 << ", slope " << d / kDt;
      if (n >= 2 && n + 1 < tr.angle.size()) {
        ASSERT_TRUE(spike_free(rt(n - 1) - rt(n - 2), r1 - r0, rt(n + 1) - r1, floor))
            << kAngleNames[i] << " step " << n << ": rate " << rt(n - 2) << ", " << r0 << ", " << r1 << ", "
            << rt(n + 1);
      }
      if (n >= 2 && n + 2 < tr.angle.size()) {
        const double d2_before = th(n) - 2 * th(n - 1) + th(n - 2);
        const double d2_now = th(n + 1) - 2 * th(n) + th(n - 1);
        const double d2_after = th(n + 2) - 2 * th(n + 1) + th(n);
        ASSERT_TRUE(spike_free(d2_before, d2_now, d2_after, floor * kDt))
            << kAngleNames[i] << " step " << n << ": slopes " << (th(n) - th(n - 1)) / kDt << " then "
            << (th(n + 1) - th(n)) / kDt;
      }
    }
  }
}

TEST(ManeuverNoJumps, StartUpFromRestIsContinuous) {
  for (double s : {0.0, 0.5, 1.0}) {
    Maneuver m;
    m.step(kDt, s);
    const AngleSet rest = m.mean_pose();
    for (int i = 0; i < kAngleCount; ++i) {
      // The first step moves at most a thousandth of the amplitude from the mean pose.
      EXPECT_LE(std::abs(m.angles().v[i] - rest.v[i]), 1e-3 * half_amp(m.params(), i)) << kAngleNames[i];
      EXPECT_LE(std::abs(m.rates().v[i]), 1.0) << kAngleNames[i];
    }
  }
  const Trace tr = run(
      ManeuverParams{}, [](double) { return 1.0; }, 1.0);
  check_value_continuity(tr, ManeuverParams{}, 1.0);
  check_slope_continuity(tr, ManeuverParams{}, 1.0);
}

TEST(ManeuverNoJumps, ValueContinuousRestToFull) {
  check_value_continuity(run(ManeuverParams{}, rest_to_full(), 6.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, ValueContinuousFullToSlow) {
  check_value_continuity(run(ManeuverParams{}, full_to_slow(), 25.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, ValueContinuousWhenACycleStartsMidBlend) {
  check_value_continuity(run(ManeuverParams{}, mid_to_full(), 22.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, ValueContinuousUnderRandomSpeedSteps) {
  check_value_continuity(run(ManeuverParams{}, random_steps(3), 60.0), ManeuverParams{}, 1.0);
  check_value_continuity(run(ManeuverParams{}, random_steps(4), 30.0, 1.6), ManeuverParams{}, 1.6);
}

TEST(ManeuverNoJumps, SlopeContinuousRestToFull) {
  check_slope_continuity(run(ManeuverParams{}, rest_to_full(), 6.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, SlopeContinuousAtConstantSpeedWithMidCycleUpdates) {
  check_slope_continuity(run(
                             ManeuverParams{}, [](double) { return 0.35; }, 20.0),
                         ManeuverParams{}, 1.0);
}

// KNOWN LIBRARY BUG (reported, not fixed here): when a parameter update (a cycle start, or the
// mid-cycle re-evaluation) arrives while the previous blend is still running, Blended::retarget
// restarts the smoothstep from zero slope and throws away the level's current rate of change, so
// the angle's slope jumps. Holding s = 0.39 and then s = 1 from t = 20.007 s, γ's slope went from
// +18.4 to -0.8 rad/s in one 1 ms step (step 20519) when this was written; docs/model.md §2 requires
// continuity in slope. Run with --gtest_also_run_disabled_tests to see them fail.
TEST(ManeuverNoJumps, SlopeContinuousWhenACycleStartsMidBlend) {
  check_slope_continuity(run(ManeuverParams{}, mid_to_full(), 22.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, SlopeContinuousFullToSlow) {
  check_slope_continuity(run(ManeuverParams{}, full_to_slow(), 25.0), ManeuverParams{}, 1.0);
}
TEST(ManeuverNoJumps, SlopeContinuousUnderRandomSpeedSteps) {
  check_slope_continuity(run(ManeuverParams{}, random_steps(3), 60.0), ManeuverParams{}, 1.0);
  check_slope_continuity(run(ManeuverParams{}, random_steps(4), 30.0, 1.6), ManeuverParams{}, 1.6);
}

TEST(ManeuverNoJumps, FrequencyAndAmplitudeChangeSmoothly) {
  // Under a hard step 1 -> 0 the blended f and A never change by more than their blend allows.
  Maneuver m;
  settle(m, 1.0, 1.0, 20);
  double f0 = m.flap_frequency_hz(), a0 = m.flap_amplitude_pp_deg();
  for (int k = 0; k < 20000; ++k) {
    m.step(kDt, 0.0);
    const double f = m.flap_frequency_hz(), a = m.flap_amplitude_pp_deg();
    const double R = std::max(std::max(f, f0) / 0.25, 4.0);
    // |d value/dt| <= 1.5 R |to - from|, and |to - from| <= 11 Hz or 150°.
    ASSERT_LE(std::abs(f - f0), 1.5 * R * 11.0 * kDt * 1.01) << k;
    ASSERT_LE(std::abs(a - a0), 1.5 * R * 150.0 * kDt * 1.01) << k;
    f0 = f;
    a0 = a;
  }
  EXPECT_LT(f0, 1.0);  // and it did slow down
}

}  // namespace
}  // namespace papilio::flight
