// Unit tests of the motion limiter (tempo/amplitude shaping per accumulator), the per-joint guard
// and the coordinated ramps (docs/contracts.md, "One tick": the limiter "must never exceed a soft limit").
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "papilio/control/limiter.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::control {
namespace {

using flight::Angle;
using flight::kTwoPi;

JointSpec flap_joint(double vmax = 450.0, double amax = 9000.0, double min_deg = -90.0, double max_deg = 90.0) {
  JointSpec j;
  j.name = "flap";
  j.source = Angle::gamma;
  j.min_deg = min_deg;
  j.max_deg = max_deg;
  j.max_velocity_dps = vmax;
  j.max_accel_dps2 = amax;
  return j;
}

// The default maneuver: γ has R_A = 150° (half stroke 75° at σ = 1) and mean 10°, so a flap joint
// with limits ±90° sits at 10° with 80° of room.
const flight::ManeuverParams kManeuver{};

struct Check {
  double amp_deg;  // half stroke at σ = 1
  double room_deg;
  double vmax, amax;
};

// The limits a shaped (freq, level) must respect, with a relative tolerance.
void expect_within(const Check& c, double margin, double freq_hz, double level, double rel = 1e-12) {
  const double a = c.amp_deg * level;
  const double w = kTwoPi * freq_hz;
  EXPECT_LE(a * w, margin * c.vmax * (1 + rel)) << "velocity";
  EXPECT_LE(a * w * w, margin * c.amax * (1 + rel)) << "acceleration";
  EXPECT_LE(a, c.room_deg * (1 + rel)) << "position";
}

TEST(MotionLimiter, LeavesMotionThatFitsAlone) {
  const MotionLimiter lim({flap_joint(1e5, 1e8)}, kManeuver, {});
  double f = 2.0, level = 0.8;
  lim.shape(1, f, level);
  EXPECT_EQ(f, 2.0);
  EXPECT_EQ(level, 0.8);
  // Zero level or zero frequency: nothing to limit.
  const MotionLimiter tight({flap_joint(10.0, 10.0)}, kManeuver, {});
  double f0 = 3.0, l0 = 0.0;
  tight.shape(1, f0, l0);
  EXPECT_EQ(f0, 3.0);
  EXPECT_EQ(l0, 0.0);
  double f1 = 0.0, l1 = 0.5;
  tight.shape(1, f1, l1);
  EXPECT_EQ(f1, 0.0);
  EXPECT_EQ(l1, 0.5);
}

TEST(MotionLimiter, PreferTempoSlowsTheFlappingToTheTighterLimit) {
  LimiterParams p;  // margin 0.9, prefer tempo
  const MotionLimiter lim({flap_joint(450.0, 9000.0)}, kManeuver, p);
  double f = 11.0, level = 1.0;
  lim.shape(1, f, level);
  EXPECT_EQ(level, 1.0);  // the stroke is kept
  const double a = 75.0;
  // Velocity is the binding limit here: a·2πf = margin·vmax.
  const double f_vel = 0.9 * 450.0 / (a * kTwoPi);
  const double f_acc = std::sqrt(0.9 * 9000.0 / a) / kTwoPi;
  ASSERT_LT(f_vel, f_acc);
  EXPECT_NEAR(f, f_vel, 1e-12);
  expect_within({a, 80.0, 450.0, 9000.0}, 0.9, f, level);

  // A joint with plenty of velocity but little acceleration: acceleration binds.
  const MotionLimiter acc_bound({flap_joint(1e5, 3000.0)}, kManeuver, p);
  double f2 = 11.0, l2 = 1.0;
  acc_bound.shape(1, f2, l2);
  EXPECT_EQ(l2, 1.0);
  EXPECT_NEAR(a * std::pow(kTwoPi * f2, 2), 0.9 * 3000.0, 1e-9);
  expect_within({a, 80.0, 1e5, 3000.0}, 0.9, f2, l2);
}

TEST(MotionLimiter, TheTightestJointOfTheAccumulatorSetsTheTempoForAll) {
  // Three joints on the flapping accumulator: flap, feather (ζ, R_A 10°), abdomen (φ, R_A 35°).
  std::vector<JointSpec> joints{flap_joint(450.0, 9000.0)};
  JointSpec feather = flap_joint(20.0, 200.0, -30.0, 30.0);
  feather.source = Angle::zeta;
  joints.push_back(feather);
  JointSpec abdomen = flap_joint(200.0, 4000.0, -40.0, 20.0);
  abdomen.source = Angle::phi;
  joints.push_back(abdomen);
  const MotionLimiter lim(joints, kManeuver, {});
  double f = 11.0, level = 0.9;
  lim.shape(1, f, level);
  EXPECT_EQ(level, 0.9);
  const std::vector<Check> checks{{75.0, 80.0, 450.0, 9000.0}, {5.0, 30.0, 20.0, 200.0}, {17.5, 30.0, 200.0, 4000.0}};
  bool some_tight = false;
  for (const Check& c : checks) {
    expect_within(c, 0.9, f, level);
    const double a = c.amp_deg * level, w = kTwoPi * f;
    some_tight = some_tight || std::abs(a * w - 0.9 * c.vmax) < 1e-9 || std::abs(a * w * w - 0.9 * c.amax) < 1e-9;
  }
  EXPECT_TRUE(some_tight) << "the tempo is lower than any limit needs";
  // The frequency is the lowest of the joints' own maxima at this level.
  double lowest = 1e9;
  for (const Check& c : checks) {
    const double a = c.amp_deg * 0.9;
    lowest = std::min({lowest, 0.9 * c.vmax / (a * kTwoPi), std::sqrt(0.9 * c.amax / a) / kTwoPi});
  }
  EXPECT_NEAR(f, lowest, 1e-12);
}

TEST(MotionLimiter, JointsOnAnotherAccumulatorDoNotSlowTheFlap) {
  flight::ManeuverParams m;
  m.angle[0].follows = Angle::beta;                      // the thorax on its own accumulator
  JointSpec thorax = flap_joint(1.0, 1.0, -45.0, 45.0);  // nearly immovable
  thorax.source = Angle::beta;
  const MotionLimiter lim({flap_joint(1e5, 1e8), thorax}, m, {});
  double f = 11.0, level = 1.0;
  lim.shape(1, f, level);
  EXPECT_EQ(f, 11.0);
  EXPECT_EQ(level, 1.0);
  // ... but its own accumulator (owner 0) is slowed.
  double fb = 3.0, lb = 1.0;
  lim.shape(0, fb, lb);
  EXPECT_LT(fb * lb, 3.0 * 0.01);
  expect_within({15.0, 45.0 - 15.0, 1.0, 1.0}, 0.9, fb, lb);
}

TEST(MotionLimiter, PreferAmplitudeShrinksTheStrokeInstead) {
  LimiterParams p;
  p.prefer_tempo = false;
  const MotionLimiter lim({flap_joint(450.0, 9000.0)}, kManeuver, p);
  double f = 11.0, level = 1.0;
  lim.shape(1, f, level);
  EXPECT_EQ(f, 11.0);
  const double w = kTwoPi * 11.0;
  const double l_vel = 0.9 * 450.0 / (75.0 * w);
  const double l_acc = 0.9 * 9000.0 / (75.0 * w * w);
  EXPECT_NEAR(level, std::min(l_vel, l_acc), 1e-15);
  expect_within({75.0, 80.0, 450.0, 9000.0}, 0.9, f, level);
}

TEST(MotionLimiter, PositionRoomLimitsTheAmplitude) {
  // Home at 10°, limits -20° .. 40°: 30° of room for a 75° half stroke.
  for (bool prefer_tempo : {true, false}) {
    LimiterParams p;
    p.prefer_tempo = prefer_tempo;
    const MotionLimiter lim({flap_joint(1e5, 1e8, -20.0, 40.0)}, kManeuver, p);
    EXPECT_NEAR(lim.max_level(0), 0.4, 1e-15);
    double f = 5.0, level = 1.0;
    lim.shape(1, f, level);
    EXPECT_NEAR(level, 0.4, 1e-15) << prefer_tempo;
    EXPECT_EQ(f, 5.0) << "room is not a reason to slow down";
    // A level already inside the room is left alone.
    double f2 = 5.0, l2 = 0.3;
    lim.shape(1, f2, l2);
    EXPECT_EQ(l2, 0.3);
  }
  // The nearer limit counts: home at 10° with limits -90 .. 30 leaves 20°.
  const MotionLimiter near({flap_joint(1e5, 1e8, -90.0, 30.0)}, kManeuver, {});
  EXPECT_NEAR(near.max_level(0), 20.0 / 75.0, 1e-15);
}

TEST(MotionLimiter, BelowTheTempoFloorTheStrokeShrinks) {
  LimiterParams p;
  p.min_tempo_scale = 0.5;
  const MotionLimiter lim({flap_joint(450.0, 9000.0)}, kManeuver, p);
  double f = 11.0, level = 1.0;
  lim.shape(1, f, level);
  EXPECT_NEAR(f, 5.5, 1e-12);  // the floor, not the 0.078 the limits would need
  const double w = kTwoPi * 5.5;
  EXPECT_NEAR(level, std::min(0.9 * 450.0 / (75.0 * w), 0.9 * 9000.0 / (75.0 * w * w)), 1e-15);
  expect_within({75.0, 80.0, 450.0, 9000.0}, 0.9, f, level);
  // With a floor of 1 no tempo is given up at all.
  p.min_tempo_scale = 1.0;
  const MotionLimiter none({flap_joint(450.0, 9000.0)}, kManeuver, p);
  double f2 = 11.0, l2 = 1.0;
  none.shape(1, f2, l2);
  EXPECT_EQ(f2, 11.0);
  expect_within({75.0, 80.0, 450.0, 9000.0}, 0.9, f2, l2);
}

TEST(MotionLimiter, MarginScalesTheUsableLimits) {
  LimiterParams p;
  p.margin = 0.5;
  p.min_tempo_scale = 0.0;  // no floor: tempo alone takes it
  const MotionLimiter lim({flap_joint(450.0, 9000.0)}, kManeuver, p);
  double f = 11.0, level = 1.0;
  lim.shape(1, f, level);
  EXPECT_EQ(level, 1.0);
  EXPECT_NEAR(75.0 * kTwoPi * f, 0.5 * 450.0, 1e-9);
}

TEST(MotionLimiter, MaxFrequencyMatchesTheClosedForm) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int n = 0; n < 200; ++n) {
    LimiterParams p;
    p.margin = 0.2 + 0.8 * u(rng);
    const double vmax = 20 + 2000 * u(rng), amax = 200 + 50000 * u(rng);
    const double lo = -90 + 95 * u(rng);  // keeps home (10°) inside
    const double hi = 15 + 75 * u(rng);
    const MotionLimiter lim({flap_joint(vmax, amax, std::min(lo, 5.0), hi)}, kManeuver, p);
    const double room = std::min(hi - 10.0, 10.0 - std::min(lo, 5.0));
    const double a = 75.0 * std::min(1.0, room / 75.0);
    const double expected = std::min(p.margin * vmax / a, std::sqrt(p.margin * amax / a)) / kTwoPi;
    EXPECT_NEAR(lim.max_frequency_hz(0), expected, 1e-12 * expected);
    EXPECT_NEAR(lim.max_level(0), std::min(1.0, room / 75.0), 1e-15);
    // And the shaper agrees: at full stroke (within the room) that frequency is exactly allowed.
    double f = expected * 0.999, level = std::min(1.0, room / 75.0);
    lim.shape(1, f, level);
    EXPECT_NEAR(f, expected * 0.999, 1e-12);
    double f_over = expected * 2.0, l_over = std::min(1.0, room / 75.0);
    lim.shape(1, f_over, l_over);
    EXPECT_NEAR(f_over, std::max(expected, p.min_tempo_scale * expected * 2.0), 1e-9 * expected);
  }
  // A joint on an angle with no stroke can follow any frequency.
  JointSpec still = flap_joint();
  still.source = Angle::zeta;
  flight::ManeuverParams m;
  m.angle[2].amp_pp_deg = 0.0;
  EXPECT_TRUE(std::isinf(MotionLimiter({still}, m, {}).max_frequency_hz(0)));
}

TEST(MotionLimiter, RandomShapesAlwaysFitEveryJoint) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int n = 0; n < 500; ++n) {
    LimiterParams p;
    p.margin = 0.3 + 0.7 * u(rng);
    p.prefer_tempo = u(rng) < 0.5;
    p.min_tempo_scale = 0.3 * u(rng);
    flight::ManeuverParams m;
    m.angle[1].amp_pp_deg = 20 + 160 * u(rng);
    m.angle[2].amp_pp_deg = 40 * u(rng);
    m.angle[3].amp_pp_deg = 40 * u(rng);
    m.angle[4].amp_pp_deg = 50 * u(rng);
    std::vector<JointSpec> joints;
    std::vector<Check> checks;
    for (Angle a : {Angle::gamma, Angle::gamma, Angle::zeta, Angle::psi, Angle::phi}) {
      JointSpec j;
      j.source = a;
      j.sign = u(rng) < 0.5 ? -1.0 : 1.0;
      const double home = home_degrees(j, m);
      j.min_deg = std::min(0.0, home - 1 - 90 * u(rng));
      j.max_deg = std::max(0.0, home + 1 + 90 * u(rng));
      j.max_velocity_dps = 30 + 1500 * u(rng);
      j.max_accel_dps2 = 300 + 30000 * u(rng);
      joints.push_back(j);
      checks.push_back({m.angle[static_cast<int>(a)].amp_pp_deg / 2, std::min(j.max_deg - home, home - j.min_deg),
                        j.max_velocity_dps, j.max_accel_dps2});
    }
    const MotionLimiter lim(joints, m, p);
    const double f_in = 0.1 + 20 * u(rng), l_in = 0.02 + 0.98 * u(rng);
    double f = f_in, level = l_in;
    lim.shape(1, f, level);
    SCOPED_TRACE(n);
    EXPECT_LE(f, f_in);
    EXPECT_LE(level, l_in);
    EXPECT_GT(level, 0.0);
    if (p.prefer_tempo) {
      EXPECT_GE(f, std::min(f_in, p.min_tempo_scale * f_in) * (1 - 1e-12));
    } else {
      EXPECT_EQ(f, f_in);
    }
    for (const Check& c : checks) expect_within(c, p.margin, f, level, 1e-9);
  }
}

// ---------------------------------------------------------------------------------------------
// JointGuard

struct GuardStats {
  int pos = 0, vel = 0, acc = 0;    // ticks beyond each limit
  double worst_v = 0, worst_a = 0;  // largest |v|/vmax and |a|/amax
  std::string first_acc;            // the first acceleration violation, for the report
};

// Applies `wanted` through a fresh guard and checks every output against the joint's limits.
GuardStats guard_run(const JointSpec& j, double period, double start, const std::vector<double>& wanted,
                     std::vector<double>* out = nullptr) {
  JointGuard g(j, period);
  g.reset(start);
  GuardStats st;
  double x_prev = g.position(), v_prev = 0.0;
  for (std::size_t k = 0; k < wanted.size(); ++k) {
    const double x = g.apply(wanted[k]);
    const double v = (x - x_prev) / period;
    const double a = (v - v_prev) / period;
    st.pos += x < j.min_deg || x > j.max_deg;
    st.vel += std::abs(v) > j.max_velocity_dps * (1 + 1e-9) + 1e-9;
    if (std::abs(a) > j.max_accel_dps2 * (1 + 1e-9) + 1e-6) {
      if (st.acc++ == 0) {
        std::ostringstream o;
        o << "tick " << k << ": x " << x_prev << " -> " << x << ", v " << v_prev << " -> " << v << " deg/s, |a| "
          << std::abs(a) << " > amax " << j.max_accel_dps2 << " (limits [" << j.min_deg << ", " << j.max_deg
          << "], vmax " << j.max_velocity_dps << ", period " << period << ", wanted " << wanted[k] << ")";
        st.first_acc = o.str();
      }
    }
    st.worst_v = std::max(st.worst_v, std::abs(v) / j.max_velocity_dps);
    st.worst_a = std::max(st.worst_a, std::abs(a) / j.max_accel_dps2);
    EXPECT_DOUBLE_EQ(g.position(), x);
    EXPECT_NEAR(g.velocity(), v, 1e-9 * std::max(1.0, std::abs(v)));
    if (out) out->push_back(x);
    x_prev = x;
    v_prev = v;
  }
  return st;
}

TEST(JointGuard, ResetClampsIntoTheLimitsAndStartsAtRest) {
  JointGuard g(flap_joint(100, 1000, -30, 40), 0.01);
  g.reset(55.0);
  EXPECT_EQ(g.position(), 40.0);
  EXPECT_EQ(g.velocity(), 0.0);
  g.reset(-100.0);
  EXPECT_EQ(g.position(), -30.0);
  g.reset(12.5);
  EXPECT_EQ(g.position(), 12.5);
}

TEST(JointGuard, PassesMotionThatFitsUnchanged) {
  const JointSpec j = flap_joint(300, 6000, -60, 60);
  std::vector<double> wanted;
  // 20° amplitude at 1 Hz: 126 °/s and 790 °/s², well inside; starts at its own position, at rest.
  for (int k = 1; k <= 500; ++k) wanted.push_back(20.0 * (1 - std::cos(kTwoPi * k * 0.01)));
  JointGuard g(j, 0.01);
  g.reset(0.0);
  for (double w : wanted) EXPECT_NEAR(g.apply(w), w, 1e-9);
  EXPECT_EQ(g.clips(), 0);
}

// Random joints and periods; wanted sequences with steps (some beyond a limit, some far outside),
// noise, and stretches far too fast to follow.
struct RandomGuardCase {
  JointSpec joint;
  double period, start;
  std::vector<double> wanted;
};

std::vector<RandomGuardCase> random_guard_cases() {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<RandomGuardCase> cases;
  for (int n = 0; n < 300; ++n) {
    RandomGuardCase c;
    c.joint = flap_joint(20 + 1000 * u(rng), 100 + 30000 * u(rng), -90 * u(rng) - 1, 90 * u(rng) + 1);
    const JointSpec& j = c.joint;
    c.period = u(rng) < 0.5 ? 0.01 : 0.001 + 0.03 * u(rng);
    const double span = j.max_deg - j.min_deg;
    double w = j.min_deg + span * u(rng);
    for (int k = 0; k < 2000; ++k) {
      const double r = u(rng);
      if (r < 0.02) w = j.min_deg - 0.5 * span + 2 * span * u(rng);
      else if (r < 0.03) w = u(rng) < 0.5 ? j.min_deg - 1000 : j.max_deg + 1000;
      else if (r < 0.3) w += (u(rng) - 0.5) * 0.2 * span;
      double out = w;
      if (k % 500 > 250) out = j.min_deg + span * (0.5 + 0.8 * std::sin(kTwoPi * 7.0 * k * c.period));
      c.wanted.push_back(out);
    }
    c.start = j.min_deg + span * u(rng);
    cases.push_back(std::move(c));
  }
  return cases;
}

TEST(JointGuard, NeverLeavesThePositionOrVelocityLimits) {
  long clips = 0;
  for (const RandomGuardCase& c : random_guard_cases()) {
    const GuardStats st = guard_run(c.joint, c.period, c.start, c.wanted);
    EXPECT_EQ(st.pos, 0);
    EXPECT_EQ(st.vel, 0) << "worst |v|/vmax " << st.worst_v;
    JointGuard g(c.joint, c.period);
    g.reset(c.start);
    for (double x : c.wanted) g.apply(x);
    clips += g.clips();
  }
  EXPECT_GT(clips, 0);  // the sequences did ask for the impossible
}

TEST(JointGuard, NeverExceedsTheAccelerationLimit) {
  int cases = 0, bad_cases = 0;
  double worst = 0.0;
  std::string first;
  for (const RandomGuardCase& c : random_guard_cases()) {
    const GuardStats st = guard_run(c.joint, c.period, c.start, c.wanted);
    ++cases;
    if (st.acc > 0) {
      if (bad_cases++ == 0) first = st.first_acc;
      worst = std::max(worst, st.worst_a);
    }
  }
  EXPECT_EQ(bad_cases, 0) << bad_cases << " of " << cases << " random cases exceed amax, by up to x" << worst
                          << "; first: " << first;
}

TEST(JointGuard, BrakesBeforeALimitAndStopsOnIt) {
  for (double period : {0.01, 0.004, 0.02}) {
    const JointSpec j = flap_joint(400, 2000, -50, 50);
    // Asked to go far beyond the upper limit, from the lower one.
    std::vector<double> wanted(600, 500.0);
    std::vector<double> xs;
    const GuardStats st = guard_run(j, period, -50.0, wanted, &xs);
    EXPECT_EQ(st.pos + st.vel, 0) << period;
    EXPECT_EQ(st.acc, 0) << st.first_acc;
    EXPECT_GT(st.worst_v, 0.99) << "it should reach full speed on the way";
    EXPECT_NEAR(xs.back(), 50.0, 1e-9) << "it should end on the limit";
    EXPECT_NEAR(xs[xs.size() - 2], 50.0, 1e-9) << "and rest there";
    // It was already slowing before it got there: the last steps shrink.
    std::size_t arrive = 0;
    while (arrive < xs.size() && xs[arrive] < 50.0 - 1e-9) ++arrive;
    ASSERT_GT(arrive, 5u);
    ASSERT_LT(arrive, xs.size());
    const double v_end = (xs[arrive - 1] - xs[arrive - 2]) / period;
    EXPECT_LE(v_end, 2 * j.max_accel_dps2 * period + 1e-9) << "it arrived too fast to stop";
    // And back down to the lower limit.
    std::vector<double> back(600, -500.0);
    std::vector<double> ys;
    const GuardStats st2 = guard_run(j, period, 50.0, back, &ys);
    EXPECT_EQ(st2.pos + st2.vel, 0);
    EXPECT_EQ(st2.acc, 0) << st2.first_acc;
    EXPECT_NEAR(ys.back(), -50.0, 1e-9);
  }
}

TEST(JointGuard, ReachesAReachableTargetAndSettles) {
  const JointSpec j = flap_joint(300, 6000, -90, 90);
  for (double target : {37.0, -80.0, 0.25, 89.0}) {
    std::vector<double> wanted(1000, target);
    std::vector<double> xs;
    const GuardStats st = guard_run(j, 0.01, 0.0, wanted, &xs);
    EXPECT_EQ(st.pos + st.vel + st.acc, 0) << st.first_acc;
    EXPECT_NEAR(xs.back(), target, 1e-9) << target;
    EXPECT_NEAR(xs[xs.size() - 50], target, 1e-9) << target << ": it should have settled well before";
  }
}

// ---------------------------------------------------------------------------------------------
// JointRamp

std::vector<JointSpec> ramp_joints() {
  std::vector<JointSpec> js{flap_joint(450, 9000), flap_joint(200, 4000, -45, 45), flap_joint(300, 6000, -30, 30)};
  return js;
}

TEST(JointRamp, StartsAtFromEndsAtTargetAtRestAllTogether) {
  const auto joints = ramp_joints();
  const std::vector<double> from{-5.0, 30.0, 0.0}, v0{0.0, 0.0, 0.0}, to{10.0, -15.0, 20.0};
  JointRamp r;
  r.plan(joints, from, v0, to, 0.25, 1.0);
  const double T = r.duration();
  ASSERT_GE(T, 1.0);
  const double h = 1e-6;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    EXPECT_NEAR(r.at(j, 0.0), from[j], 1e-12);
    EXPECT_NEAR((r.at(j, h) - r.at(j, 0.0)) / h, v0[j], 1e-3);
    EXPECT_NEAR(r.at(j, T), to[j], 1e-12);
    EXPECT_NEAR((r.at(j, T) - r.at(j, T - h)) / h, 0.0, 1e-3) << "arrives at rest";
    EXPECT_NEAR(r.at(j, T + 5.0), to[j], 1e-12) << "holds the target after the end";
    EXPECT_NEAR(r.at(j, -1.0), from[j], 1e-12);
    // Still on its way until the common end: everyone arrives together.
    EXPECT_GT(std::abs(r.at(j, 0.9 * T) - to[j]), 1e-6);
  }
}

TEST(JointRamp, KeepsWithinTheFractionOfTheLimitsAndIsTheShortestSuchMove) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int n = 0; n < 200; ++n) {
    std::vector<JointSpec> joints;
    std::vector<double> from, v0, to;
    const int count = 1 + static_cast<int>(6 * u(rng));
    const bool moving = u(rng) < 0.5;
    for (int k = 0; k < count; ++k) {
      joints.push_back(flap_joint(50 + 800 * u(rng), 500 + 20000 * u(rng)));
      from.push_back(-80 + 160 * u(rng));
      to.push_back(-80 + 160 * u(rng));
      v0.push_back(moving ? (u(rng) - 0.5) * joints.back().max_velocity_dps : 0.0);
    }
    const double fraction = 0.1 + 0.9 * u(rng), min_s = u(rng) < 0.3 ? 0.0 : 2 * u(rng);
    JointRamp r;
    r.plan(joints, from, v0, to, fraction, min_s);
    const double T = r.duration();
    SCOPED_TRACE(n);
    ASSERT_GE(T, min_s);
    // Sample densely (finer than the planner does) and differentiate numerically.
    const int N = 4000;
    const double dt = T / N;
    double worst_use = 0.0;  // the largest fraction of a limit any joint uses
    for (std::size_t j = 0; j < joints.size(); ++j) {
      const double vcap = std::max(fraction * joints[j].max_velocity_dps, std::abs(v0[j]));
      for (int k = 1; k < N; ++k) {
        const double t = k * dt;
        const double v = (r.at(j, t + dt / 2) - r.at(j, t - dt / 2)) / dt;
        const double a = (r.at(j, t + dt) - 2 * r.at(j, t) + r.at(j, t - dt)) / (dt * dt);
        EXPECT_LE(std::abs(v), vcap * (1 + 2e-3) + 1e-6) << "joint " << j << " at " << t;
        EXPECT_LE(std::abs(a), fraction * joints[j].max_accel_dps2 * (1 + 2e-3) + 1e-3) << "joint " << j << " at " << t;
        if (v0[j] == 0.0) {
          worst_use = std::max(worst_use, std::abs(v) / (fraction * joints[j].max_velocity_dps));
          worst_use = std::max(worst_use, std::sqrt(std::abs(a) / (fraction * joints[j].max_accel_dps2)));
        }
      }
      EXPECT_NEAR(r.at(j, T), to[j], 1e-9);
    }
    // From rest the planner grows T by 1.2 until it fits, so unless min_s decided, some joint uses
    // more than 1/1.2 of a limit (√ for acceleration, which scales with 1/T²).
    if (!moving && T > std::max(min_s, 1e-3) * (1 + 1e-9)) {
      EXPECT_GT(worst_use, 1 / 1.2 - 1e-3);
    }
  }
}

TEST(JointRamp, AStopCarriesTheStartingVelocity) {
  const auto joints = ramp_joints();
  const std::vector<double> from{40.0, 0.0, -10.0}, v0{400.0, -150.0, 0.0}, to{10.0, 0.0, 0.0};
  JointRamp r;
  r.plan(joints, from, v0, to, 0.5, 0.5);
  const double h = 1e-7;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    EXPECT_NEAR((r.at(j, h) - r.at(j, 0.0)) / h, v0[j], 1e-2) << j;
    EXPECT_NEAR(r.at(j, r.duration()), to[j], 1e-12);
  }
}

TEST(JointRamp, NoJointsMeansNoWait) {
  JointRamp r;
  r.plan({}, {}, {}, {}, 0.25, 1.0);
  EXPECT_EQ(r.duration(), 0.0);
}

}  // namespace
}  // namespace papilio::control
