// Unit tests of the whole flight model: forces, integrator, determinism (docs/model.md §3-§4).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <optional>

#include "../../support/slow_builds.hpp"
#include "papilio/flight/model.hpp"

namespace papilio::flight {
namespace {

// A model with no vortex force and no attraction: only what a test switches on acts.
FlightParams quiet() {
  FlightParams p;
  p.vortex_gain_n = 0.0;
  p.attraction_force_n = 0.0;
  p.ground_z_m.reset();
  return p;
}

bool bit_identical(const Vec3& a, const Vec3& b) { return std::memcmp(a.data(), b.data(), sizeof(double) * 3) == 0; }

TEST(Rotations, FollowTheRightHandRule) {
  const double h = kPi / 2;
  EXPECT_LT((rot_x(h) * Vec3::UnitY() - Vec3::UnitZ()).norm(), 1e-15);
  EXPECT_LT((rot_y(h) * Vec3::UnitZ() - Vec3::UnitX()).norm(), 1e-15);
  EXPECT_LT((rot_z(h) * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-15);
  for (double a : {0.3, -1.2, 2.5}) {
    for (const Mat3& r : {rot_x(a), rot_y(a), rot_z(a)}) {
      EXPECT_LT((r * r.transpose() - Mat3::Identity()).norm(), 1e-15);
      EXPECT_NEAR(r.determinant(), 1.0, 1e-15);
    }
  }
}

TEST(FlightParams, MassAndAreaDefaultToTheSpecies) {
  FlightParams p;
  EXPECT_DOUBLE_EQ(p.mass(), 0.428e-3);
  EXPECT_DOUBLE_EQ(p.wing_area(), 26e-4);
  p.species = Species::swallowtail;
  EXPECT_DOUBLE_EQ(p.mass(), 0.34e-3);
  EXPECT_DOUBLE_EQ(p.wing_area(), 28e-4);
  p.mass_kg = 1e-3;
  p.wing_area_m2 = 3e-3;
  EXPECT_DOUBLE_EQ(p.mass(), 1e-3);
  EXPECT_DOUBLE_EQ(p.wing_area(), 3e-3);
}

TEST(FlightModel, BuildsTheRequestedWings) {
  FlightParams p;
  FlightModel a(p);
  EXPECT_EQ(a.wings().triangle_count(), 2096);
  EXPECT_NEAR(a.wings().total_area(), 26e-4, 1e-12);
  p.wing_triangles = 64;
  FlightModel b(p);
  EXPECT_EQ(b.wings().triangle_count(), 64);
  EXPECT_NEAR(b.wings().total_area(), 26e-4, 1e-12);
}

TEST(FlightModel, StartsWhereTheParamsSay) {
  FlightParams p;
  p.start_position_m = Vec3(1, 2, 3);
  p.start_velocity_mps = Vec3(0.1, 0, 0);
  p.start_heading_deg = 90.0;
  const FlightModel m(p);
  EXPECT_EQ(m.state().position_m, Vec3(1, 2, 3));
  EXPECT_EQ(m.state().velocity_mps, Vec3(0.1, 0, 0));
  EXPECT_NEAR(m.state().heading_rad, kPi / 2, 1e-15);
  EXPECT_EQ(m.state().step, 0u);
  EXPECT_EQ(m.state().t_s, 0.0);
  for (int i = 0; i < kAngleCount; ++i) EXPECT_EQ(m.state().angles.v[i], m.maneuver().mean_pose().v[i]);
}

TEST(FlightModel, CountsStepsAndTime) {
  FlightParams p;
  p.dt_s = 0.002;
  FlightModel m(p);
  for (int k = 0; k < 1500; ++k) m.step();
  EXPECT_EQ(m.state().step, 1500u);
  EXPECT_DOUBLE_EQ(m.state().t_s, 3.0);
}

// docs/model.md §4: the same seed and inputs give bit-for-bit the same flight.
TEST(FlightModel, IsBitForBitDeterministic) {
  const FlightParams p;
  FlightModel a(p), b(p);
  for (int k = 0; k < 5000; ++k) {
    a.step();
    b.step();
  }
  EXPECT_TRUE(bit_identical(a.state().position_m, b.state().position_m));
  EXPECT_TRUE(bit_identical(a.state().velocity_mps, b.state().velocity_mps));
  EXPECT_EQ(std::memcmp(&a.state().heading_rad, &b.state().heading_rad, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(a.state().angles.v.data(), b.state().angles.v.data(), sizeof(double) * kAngleCount), 0);
  EXPECT_TRUE(bit_identical(a.forces().aero_n, b.forces().aero_n));
  // A third model built after other work still agrees: nothing depends on hidden global state.
  FlightModel c(p);
  for (int k = 0; k < 5000; ++k) c.step();
  EXPECT_TRUE(bit_identical(a.state().position_m, c.state().position_m));
}

TEST(FlightModel, DifferentSeedsFlyDifferently) {
  FlightParams p;
  FlightModel a(p);
  p.seed = 2;
  FlightModel b(p);
  for (int k = 0; k < 5000; ++k) {
    a.step();
    b.step();
  }
  EXPECT_GT((a.state().position_m - b.state().position_m).norm(), 1e-6);
  // The seed only enters through the vortex field and the restlessness: without them the seeds
  // agree exactly.
  FlightParams q = p;
  q.vortex_gain_n = 0.0;
  q.attraction_wander = 0.0;
  FlightParams r = q;
  r.seed = 77;
  FlightModel c(q), d(r);
  for (int k = 0; k < 2000; ++k) {
    c.step();
    d.step();
  }
  EXPECT_TRUE(bit_identical(c.state().position_m, d.state().position_m));
}

TEST(FlightModel, ReportsTheForcesItApplies) {
  FlightParams p;
  p.altitude_hold_gain = 0.0;  // a_pre as the paper writes it (the hold has its own test)
  p.attraction_wander = 0.0;   // ... with its constant F_att
  p.start_position_m = Vec3(0.5, -0.3, 1.2);
  p.path.keypoints = {Vec3(2.0, 1.0, 1.5)};
  FlightModel m(p);
  const CurlNoise field(p.seed, p.vortex_scale_m, p.vortex_scroll_per_s);
  for (int k = 0; k < 300; ++k) {
    const FlightState before = m.state();
    const Vec3 target = m.path().target();
    m.step();
    // a_pre at the position before the step.
    const Vec3 want_pre =
        preferred_acceleration(before.position_m, target, p.attraction_force_n, p.mass(), p.sensory_range_m);
    ASSERT_LT((m.forces().preferred_mps2 - want_pre).norm(), 1e-12 * (1.0 + want_pre.norm()));
    // F_vor = η curl(...) at the thorax position and time before the step.
    const Vec3 want_vor = p.vortex_gain_n * field.curl(before.position_m, before.t_s);
    ASSERT_LT((m.forces().vortex_n - want_vor).norm(), 1e-15 + 1e-12 * want_vor.norm());
    // Semi-implicit Euler: u += (a_loc + a_pre) dt, then p += u dt with the new u.
    const Vec3 a_loc = (m.forces().aero_n + m.forces().vortex_n) / p.mass() + p.gravity_mps2;
    const Vec3 u = before.velocity_mps + (a_loc + m.forces().preferred_mps2) * p.dt_s;
    ASSERT_LT((m.state().velocity_mps - u).norm(), 1e-12 * (1.0 + u.norm()));
    ASSERT_LT((m.state().position_m - (before.position_m + u * p.dt_s)).norm(), 1e-12);
    // The posture is the maneuver's.
    for (int i = 0; i < kAngleCount; ++i) {
      ASSERT_EQ(m.state().angles.v[i], m.maneuver().angles().v[i]);
      ASSERT_EQ(m.state().rates.v[i], m.maneuver().rates().v[i]);
    }
  }
}

TEST(FlightModel, FreeFallWithoutAirIsExactGravity) {
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  FlightModel m(p);
  for (int k = 1; k <= 1000; ++k) {
    m.step();
    ASSERT_EQ(m.forces().aero_n, Vec3::Zero());
    ASSERT_NEAR(m.state().velocity_mps.z(), -9.81 * 0.001 * k, 1e-12);
  }
  // Semi-implicit Euler: z = z0 - g dt² n(n+1)/2.
  EXPECT_NEAR(m.state().position_m.z(), 1.5 - 9.81 * 1e-6 * 1000.0 * 1001.0 / 2.0, 1e-9);
  EXPECT_EQ(m.state().position_m.x(), 0.0);
  EXPECT_EQ(m.state().position_m.y(), 0.0);
}

TEST(FlightModel, GravityPullsDownAndAirOpposesTheFall) {
  // Wings still (manual speed 0: σ(0) ≈ 3e-4 of the stroke at 0.004 Hz), no attraction, no vortex,
  // no ground: the butterfly drops like a leaf.
  FlightModel m(quiet());
  m.set_manual_speed(0.0);
  double prev_vz = 0.0;
  double first_accel = 0.0, last_accel = 0.0;
  for (int k = 1; k <= 2000; ++k) {
    m.step();
    EXPECT_EQ(m.speed_input(), 0.0);
    const Vec3& v = m.state().velocity_mps;
    const double az = (v.z() - prev_vz) / 0.001;
    ASSERT_LT(v.z(), 0.0) << k;                // falls,
    ASSERT_GE(az, -9.81 * (1.0 + 1e-9)) << k;  // never faster than free fall,
    ASSERT_LT(az, 1e-3) << k;                  // and the air never throws it upward
    if (k > 1) {
      ASSERT_GT(m.forces().aero_n.z(), 0.0) << k;     // the air holds it up
      ASSERT_LT(m.forces().aero_n.dot(v), 0.0) << k;  // and takes energy out
    }
    if (k == 2) first_accel = az;
    last_accel = az;
    prev_vz = v.z();
  }
  // Drag grows with speed: the fall approaches a terminal speed far below free fall's 19.6 m/s.
  EXPECT_LT(std::abs(last_accel), 0.5 * std::abs(first_accel));
  EXPECT_GT(m.state().velocity_mps.z(), -3.0);
  EXPECT_LT(m.forces().aero_n.z(), 9.81 * m.params().mass() * 1.001);
}

TEST(FlightModel, AttractionAloneMovesTheBodyTowardTheTarget) {
  // docs/model.md §3, Decision (sign): a_pre points from the butterfly to its target.
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  p.gravity_mps2 = Vec3::Zero();
  p.attraction_force_n = 0.03;
  p.altitude_hold_gain = 0.0;  // the paper's a_pre alone, exactly along the line to the target
  const Vec3 target(2.0, 1.0, 1.8);
  p.path = PathParams{{target}, 0.05, false};
  FlightModel m(p);
  double prev = (target - m.state().position_m).norm();
  const Vec3 dir = (target - p.start_position_m).normalized();
  for (int k = 0; k < 100; ++k) {
    m.step();
    const double d = (target - m.state().position_m).norm();
    ASSERT_LT(d, prev) << k;
    prev = d;
    // Straight at it: velocity and displacement along the initial line of sight.
    ASSERT_LT(m.state().velocity_mps.cross(dir).norm(), 1e-12 * (1.0 + m.state().velocity_mps.norm()));
    ASSERT_GT(m.state().velocity_mps.dot(dir), 0.0);
  }
  for (int k = 0; k < 3000 && m.path().arrivals() == 0; ++k) m.step();
  EXPECT_EQ(m.path().arrivals(), 1);
  EXPECT_TRUE(m.path().finished());
}

TEST(FlightModel, NoAttractionBeyondTheSensoryRange) {
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  p.gravity_mps2 = Vec3::Zero();
  p.attraction_force_n = 0.03;
  p.path = PathParams{{Vec3(5.0, 0.0, 1.5)}, 0.1, false};  // 5 m > L = 4.5 m
  FlightModel m(p);
  for (int k = 0; k < 100; ++k) m.step();
  EXPECT_EQ(m.forces().preferred_mps2, Vec3::Zero());
  EXPECT_EQ(m.state().velocity_mps, Vec3::Zero());
  EXPECT_EQ(m.state().position_m, p.start_position_m);
}

TEST(FlightModel, TheGroundStopsTheFall) {
  FlightParams p = quiet();
  p.ground_z_m = 0.0;
  p.air_density_kgpm3 = 0.0;
  p.start_position_m = Vec3(0, 0, 0.05);
  FlightModel m(p);
  for (int k = 0; k < 1000; ++k) {
    m.step();
    ASSERT_GE(m.state().position_m.z(), 0.0);
  }
  EXPECT_EQ(m.state().position_m.z(), 0.0);
  // Resting on the floor: each step's fall is undone, leaving at most one step of gravity.
  EXPECT_GE(m.state().velocity_mps.z(), -9.81 * p.dt_s * (1.0 + 1e-12));
}

TEST(FlightModel, SymmetricFlightHasNoSideForce) {
  // Flying straight along x with no wind and no vortex, left and right wings mirror each other.
  FlightParams p = quiet();
  p.start_velocity_mps = Vec3(0.8, 0.0, 0.0);
  p.max_yaw_rate_dps = 0.0;  // the nose stays on x even if the stroke pushes the body backwards
  FlightModel m(p);
  m.set_manual_speed(0.8);
  double worst = 0.0;
  for (int k = 0; k < 600; ++k) {
    m.step();
    const Vec3& f = m.forces().aero_n;
    ASSERT_GT(f.norm(), 0.0);
    worst = std::max(worst, std::abs(f.y()) / f.norm());
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(std::abs(m.state().position_m.y()), 1e-9);
  EXPECT_EQ(m.state().heading_rad, 0.0);
}

TEST(FlightModel, FlappingMakesForceInTimeWithTheStroke) {
  // At full stroke the aero force swings through each cycle: it is much larger and more variable
  // than the quasi-still wing's, and the wing's up-and-down velocity dominates it.
  auto spread = [](double speed) {
    FlightParams p = quiet();
    p.gravity_mps2 = Vec3::Zero();
    FlightModel m(p);
    m.set_manual_speed(speed);
    for (int k = 0; k < 2000; ++k) m.step();
    double lo = 1e9, hi = -1e9;
    for (int k = 0; k < 200; ++k) {
      m.step();
      lo = std::min(lo, m.forces().aero_n.z());
      hi = std::max(hi, m.forces().aero_n.z());
    }
    return hi - lo;
  };
  const double still = spread(0.0), flapping = spread(1.0);
  EXPECT_GT(flapping, 1e3 * still);
  EXPECT_GT(flapping, 1e-3);  // some body weights (4.2e-3 N) of swing
}

TEST(FlightModel, SpeedInputFollowsTheManualSliderOrTheFlightSpeed) {
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  p.gravity_mps2 = Vec3::Zero();
  p.start_velocity_mps = Vec3(1.5, 0.0, 0.0);
  FlightModel m(p);
  m.step();
  EXPECT_NEAR(m.speed_input(), 1.5 / 3.0, 1e-15);
  m.set_manual_speed(0.25);
  m.step();
  EXPECT_EQ(m.speed_input(), 0.25);
  m.set_manual_speed(4.0);
  m.step();
  EXPECT_EQ(m.speed_input(), 1.0);  // clamped
  m.set_manual_speed(-1.0);
  m.step();
  EXPECT_EQ(m.speed_input(), 0.0);
  m.set_manual_speed(std::nullopt);
  m.step();
  EXPECT_NEAR(m.speed_input(), 0.5, 1e-15);
}

TEST(FlightModel, TempoMultipliesTheFlapFrequency) {
  FlightParams p = quiet();
  FlightModel a(p), b(p);
  a.set_manual_speed(1.0);
  b.set_manual_speed(1.0);
  b.set_tempo(2.0);
  for (int k = 0; k < 2000; ++k) {
    a.step();
    b.step();
  }
  const double f = 11.0 / (1.0 + std::exp(-8.0));
  EXPECT_NEAR(a.maneuver().flap_frequency_hz(), f, 1e-9);
  EXPECT_NEAR(b.maneuver().flap_frequency_hz(), 2.0 * f, 1e-9);
}

// The heading turns toward the horizontal velocity as a first-order approach that eases into the
// rate limit (tanh), never past it: monotone, no overshoot, its rate continuous once the turn is
// under way (it changes by at most max_rate·dt/τ a step), and settled within the time the limit
// allows plus a few time constants.
TEST(FlightModel, HeadingTurnsTowardTheVelocityAtALimitedRateAndEasesIntoIt) {
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  p.gravity_mps2 = Vec3::Zero();
  p.start_velocity_mps = Vec3(0.0, 0.5, 0.0);  // flying along +y with the nose along +x
  FlightModel m(p);
  const double max_rate = deg2rad(360.0);
  double prev_heading = 0.0, prev_rate = 0.0, at_cap = 0.0;
  for (int k = 1; k <= 1000; ++k) {
    m.step();
    const double rate = m.state().yaw_rate_radps, heading = m.state().heading_rad;
    ASSERT_LE(std::abs(rate), max_rate * (1 + 1e-12));
    ASSERT_GE(heading, prev_heading) << k;
    ASSERT_LE(heading, kPi / 2 + 1e-12) << "overshot, at step " << k;
    if (k > 1) {
      ASSERT_LE(std::abs(rate - prev_rate), max_rate * p.dt_s / p.heading_time_constant_s * (1 + 1e-9)) << k;
    }
    if (rate > 0.99 * max_rate) ++at_cap;
    prev_heading = heading;
    prev_rate = rate;
  }
  EXPECT_NEAR(m.state().heading_rad, kPi / 2, 1e-4);  // an exponential tail: 2e-5 rad after 1 s
  EXPECT_NEAR(m.state().yaw_rate_radps, 0.0, 1e-3);
  EXPECT_GT(at_cap, 30) << "a quarter turn should reach the limit: this tests nothing";
  // Settled (within 1°) by the limit's own time plus five time constants.
  FlightModel again(p);
  int settled = 0;
  for (int k = 1; k <= 1000 && settled == 0; ++k) {
    again.step();
    if (std::abs(again.state().heading_rad - kPi / 2) < deg2rad(1.0)) settled = k;
  }
  ASSERT_GT(settled, 0);
  EXPECT_LE(settled * p.dt_s, (kPi / 2) / max_rate + 5 * p.heading_time_constant_s);
  // Below the minimum speed the heading holds.
  p.start_velocity_mps = Vec3(-0.01, 0.01, 0.0);
  FlightModel slow(p);
  for (int k = 0; k < 100; ++k) slow.step();
  EXPECT_EQ(slow.state().heading_rad, 0.0);
}

// The altitude hold: with no wings to carry it, the attraction alone holds a butterfly where
// F_att·R(d/L) = m g, below its target (docs/flight-tuning.md §2). The hold's integral lifts it to
// the target's height and keeps it there, bounded by altitude_hold_max_mps2.
TEST(FlightModel, TheAltitudeHoldBringsAHangingButterflyUpToItsTargetsHeight) {
  FlightParams p = quiet();  // the air stays: still wings damp the motion, so it settles
  p.wing_triangles = 64;     // the damping, not the aerodynamics, matters here
  p.attraction_force_n = 0.03;
  const Vec3 target(0.0, 0.0, 1.5);
  p.start_position_m = target;
  p.path = PathParams{{target}, 0.01, false};
  auto settle = [&](double gain, double most = 12.0) {
    FlightParams q = p;
    q.altitude_hold_gain = gain;
    q.altitude_hold_max_mps2 = most;
    FlightModel m(q);
    m.set_manual_speed(0.0);  // the wings held still (σ(0) is nearly 0): nothing but a_pre lifts it
    for (int k = 0; k < 30000; ++k) m.step();
    return m;
  };
  const FlightModel without = settle(0.0);
  const FlightModel with = settle(4.0);
  EXPECT_LT(without.state().position_m.z(), target.z() - 0.05) << "no sag to take away: this tests nothing";
  EXPECT_NEAR(with.state().position_m.z(), target.z(), 0.01);
  // It carries nearly all the weight: the attraction, a few millimetres off, the rest.
  EXPECT_NEAR(with.state().altitude_hold_mps2, 9.81, 0.3);
  // Bounded: at 6 m/s² it cannot carry all of it, and stops there, between the two.
  const FlightModel bounded = settle(4.0, 6.0);
  EXPECT_DOUBLE_EQ(bounded.state().altitude_hold_mps2, 6.0);
  EXPECT_GT(bounded.state().position_m.z(), without.state().position_m.z() + 0.05);
  EXPECT_LT(bounded.state().position_m.z(), target.z() - 0.05);
}

// Restlessness: F_att wanders smoothly within ±attraction_wander, from the seed, and is the
// paper's constant force at 0. Seen through a_pre at a fixed distance (wings and gravity off).
TEST(FlightModel, TheAttractionWandersSmoothlyWithinItsShare) {
  FlightParams p = quiet();
  p.air_density_kgpm3 = 0.0;
  p.gravity_mps2 = Vec3::Zero();
  p.attraction_force_n = 1e-6;  // so weak the butterfly hardly moves toward the target meanwhile
  p.altitude_hold_gain = 0.0;
  p.attraction_wander = 0.3;
  p.attraction_wander_period_s = 2.0;
  const Vec3 target(3.0, 0.0, 0.0);
  p.start_position_m = Vec3::Zero();
  p.path = PathParams{{target}, 0.01, false};
  FlightModel m(p);
  double lo = 1e9, hi = 0.0, prev = -1.0, worst_step = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const Vec3 at = m.state().position_m;  // a_pre is taken where the step starts
    m.step();
    const double base = preferred_acceleration(at, target, p.attraction_force_n, p.mass(), p.sensory_range_m).norm();
    const double share = m.forces().preferred_mps2.norm() / base;
    if (prev >= 0.0) worst_step = std::max(worst_step, std::abs(share - prev));
    prev = share;
    lo = std::min(lo, share);
    hi = std::max(hi, share);
  }
  EXPECT_GE(lo, 0.7 - 1e-9);
  EXPECT_LE(hi, 1.3 + 1e-9);
  EXPECT_LT(lo, 0.9) << "ten periods should swing it well below the mean";
  EXPECT_GT(hi, 1.1);
  EXPECT_LT(worst_step, 0.01) << "a jump, not a smooth wander";
  EXPECT_LT((m.state().position_m - p.start_position_m).norm(), 1.0) << "it flew off: R(d) changed under the test";
}

// The default flight with its glides: a few minutes of the default butterfly round its loop.
FlightParams gliding_loop() {
  FlightParams p;
  p.wing_triangles = 64;  // the glide is the test, not the aerodynamics' detail
  p.path = PathParams{{Vec3(2.0, 0.0, 1.5), Vec3(2.0, 2.0, 1.8), Vec3(0.0, 3.0, 1.6), Vec3(-2.0, 2.0, 1.4),
                       Vec3(-2.0, 0.0, 1.7), Vec3(0.0, -1.0, 1.5)},
                      0.5,
                      true};
  return p;
}

TEST(FlightModel, GlidesHoldTheWingsAtRestSlowTheButterflyAndEndWithinTheirBounds) {
  const FlightParams p = gliding_loop();
  FlightModel m(p);
  // Three minutes natively; under qemu-user or the sanitizers a quarter (support/slow_builds.hpp).
  const double seconds = papilio::testing::slow_build_share(180.0, 4);
  const auto steps = static_cast<long>(seconds / p.dt_s);
  long glide_steps = 0, flap_steps = 0, held = 0, held_checked = 0;
  double glide_speed = 0.0, flap_speed = 0.0, longest = 0.0, current = 0.0;
  const double rest = deg2rad(p.maneuver.angle[static_cast<int>(Angle::gamma)].mean_deg);
  for (long k = 0; k < steps; ++k) {
    m.step();
    const FlightState& s = m.state();
    ASSERT_TRUE(std::isfinite(s.velocity_mps.norm())) << "step " << k;
    const double speed = s.velocity_mps.norm();
    if (s.gliding) {
      ++glide_steps;
      glide_speed += speed;
      current += p.dt_s;
      longest = std::max(longest, current);
      // Past a model wingbeat into the glide the flap is at rest, within a degree.
      if (current > 0.2) {
        ++held_checked;
        held += std::abs(s.angles[Angle::gamma] - rest) < deg2rad(1.0);
      }
    } else {
      ++flap_steps;
      flap_speed += speed;
      current = 0.0;
    }
  }
  const auto glides = static_cast<double>(m.state().glides);
  // About one glide every ten seconds of eligible flight.
  EXPECT_GE(glides, seconds / 36.0);
  EXPECT_LE(glides, seconds / 4.5);
  EXPECT_LE(longest, p.glide_max_s + p.dt_s) << "a glide outlived glide_max_s";
  ASSERT_GT(held_checked, 50);
  EXPECT_EQ(held, held_checked) << "the wings held still through every glide";
  EXPECT_LT(glide_speed / static_cast<double>(glide_steps), flap_speed / static_cast<double>(flap_steps))
      << "gliding is slower than flapping";
}

TEST(FlightModel, NoGlidesUnderAManualSpeedOrWithARateOfZeroAndTheSameSeedGlidesTheSame) {
  FlightParams p = gliding_loop();
  auto glides_of = [](const FlightParams& q, std::optional<double> manual) {
    FlightModel m(q);
    m.set_manual_speed(manual);
    // A minute natively, 20 s under qemu-user or the sanitizers: the seed's first glides come early.
    for (long k = 0; k < static_cast<long>(papilio::testing::slow_build_share(60.0, 3) / q.dt_s); ++k) m.step();
    return m.state().glides;
  };
  const auto first = glides_of(p, std::nullopt);
  EXPECT_GT(first, 0U);
  EXPECT_EQ(glides_of(p, std::nullopt), first);
  EXPECT_EQ(glides_of(p, 0.7), 0U);
  p.glide_rate_per_s = 0.0;
  EXPECT_EQ(glides_of(p, std::nullopt), 0U);
}

}  // namespace
}  // namespace papilio::flight
