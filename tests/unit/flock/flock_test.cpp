// Unit and property tests of the flock (docs/model.md §7): a lone butterfly of a flock is a
// FlightModel bit for bit; the same bits whatever the thread count; the minimum separation never
// broken over random crowded flights; the three rules' directions and budget; addressing and
// reactions; the worker pool.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "../../support/slow_builds.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/noise.hpp"
#include "papilio/flight/worker_pool.hpp"

namespace papilio::flight {
namespace {

// A coarse butterfly (cheap to step) at `start`, flying the sim's default loop.
FlightParams coarse(const Vec3& start, std::uint64_t seed) {
  FlightParams p;
  p.wing_triangles = 16;
  p.seed = seed;
  p.start_position_m = start;
  p.path.keypoints = {{0, 0, 1.5}, {2, 0, 1.6}, {2, 2, 1.4}, {0, 2, 1.5}};
  return p;
}

// The bytes of what a butterfly is: where, how fast, its heading and angles.
void append_state(std::string& out, const FlightModel& m) {
  const FlightState& s = m.state();
  out.append(reinterpret_cast<const char*>(s.position_m.data()), sizeof(double) * 3);
  out.append(reinterpret_cast<const char*>(s.velocity_mps.data()), sizeof(double) * 3);
  out.append(reinterpret_cast<const char*>(&s.heading_rad), sizeof(double));
  out.append(reinterpret_cast<const char*>(s.angles.v.data()), sizeof(double) * kAngleCount);
}

// n butterflies on a lattice 0.5 m apart, each with its own seed and a keypoint of the loop to start at.
FlockParams lattice(int n) {
  FlockParams f;
  f.room.seed = 7;
  for (int i = 0; i < n; ++i) {
    FlightParams p = coarse(Vec3(0.5 * (i % 6), 0.5 * ((i / 6) % 6), 1.0 + 0.5 * (i / 36)), 100 + i);
    p.path.first_keypoint = i % 4;
    f.butterflies.push_back(p);
  }
  return f;
}

TEST(Flock, ALoneButterflyFliesBitForBitAsAFlightModel) {
  FlightParams p = coarse(Vec3(0.3, -0.2, 1.4), 5);
  FlockParams f;
  f.room = p;  // the same room: vortex seed, gravity, air, floor, step
  f.butterflies = {p};
  Flock alone_in_flock(f);
  Flock on_pool(f);
  WorkerPool pool(2);
  FlightModel model(p);
  for (int k = 0; k < 1500; ++k) {
    model.step();
    alone_in_flock.step();
    on_pool.step(pool);
    std::string a, b, c;
    append_state(a, model);
    append_state(b, alone_in_flock.butterfly(0));
    append_state(c, on_pool.butterfly(0));
    ASSERT_EQ(a, b) << "step " << k;
    ASSERT_EQ(a, c) << "step " << k;
  }
  EXPECT_GT(model.path().arrivals(), 0);  // it flew somewhere, not just hung there
  EXPECT_EQ(alone_in_flock.butterfly(0).forces().flock_mps2, Vec3::Zero());
}

TEST(Flock, SameBitsWhateverTheThreadCount) {
  const int steps = testing::slow_build_share(200, 2);
  // Crowded, so contacts (the constraint's path) happen too: 0.21 m apart, weak separation, and
  // half of them pulled to one flower among the others.
  FlockParams crowd = lattice(24);
  crowd.rules.separation_mps2 = 2.0;
  for (int i = 0; i < 24; ++i) {
    FlightParams& p = crowd.butterflies[static_cast<std::size_t>(i)];
    p.start_position_m = Vec3(0.21 * (i % 6), 0.21 * ((i / 6) % 6), 1.5);
    if (i % 2 == 0) p.path.keypoints = {{0.5, 0.3, 1.5}};
    p.path.first_keypoint = std::min<int>(p.path.first_keypoint, static_cast<int>(p.path.keypoints.size()) - 1);
  }
  std::uint64_t contacts = 0;
  auto fly = [&](int threads, int count) {
    Flock flock(crowd);
    std::string bytes;
    std::optional<WorkerPool> pool;
    if (threads > 0) pool.emplace(threads);
    for (int k = 0; k < count; ++k) {
      if (pool) {
        flock.step(*pool);
      } else {
        flock.step();
      }
      if (k == steps / 2)
        flock.react(Addressee::nearest_to(Vec3(1, 1, 1.5), 5), {Reaction::Kind::flee, {1, 1, 1}, 1.5});
      for (int i = 0; i < flock.size(); ++i) append_state(bytes, flock.butterfly(i));
    }
    contacts = flock.contacts();
    return bytes;
  };
  const std::string serial = fly(0, steps);
  EXPECT_GT(contacts, 0u) << "no contacts: the constraint's path went untested";
  ASSERT_EQ(serial.size(), static_cast<std::size_t>(steps) * 24 * 12 * sizeof(double));
  EXPECT_TRUE(fly(1, steps) == serial) << "1 thread";
  EXPECT_TRUE(fly(2, steps) == serial) << "2 threads";
  // Four threads on a 2-core machine that runs other tests too wait a scheduler's quantum for a
  // core on many steps: the first quarter of the flight (its contacts among them), not all of it.
  const std::string four = fly(4, steps / 4);
  EXPECT_GT(contacts, 0u) << "no contacts in the first quarter";
  EXPECT_TRUE(four == serial.substr(0, four.size())) << "4 threads";
}

// The rules shape the flight without stopping it: twelve butterflies on one loop, all from its
// first keypoint, for 20 s: every one goes round (a lone one arrives about 18 times in 20 s), none
// leaves the band, none comes closer than the minimum.
TEST(Flock, TwelveOnOneLoopAllFlyIt) {
  FlockParams f;
  for (int i = 0; i < 12; ++i) f.butterflies.push_back(coarse(Vec3(0.5 * (i % 4), 0.5 * (i / 4), 1.5), 40 + i));
  Flock flock(f);
  const int steps = testing::slow_build_share(20000, 10);
  double low = 1e9, high = -1e9;
  for (int k = 0; k < steps; ++k) {
    flock.step();
    for (int i = 0; i < 12; ++i) {
      low = std::min(low, flock.butterfly(i).state().position_m.z());
      high = std::max(high, flock.butterfly(i).state().position_m.z());
    }
  }
  for (int i = 0; i < 12; ++i) EXPECT_GE(flock.butterfly(i).path().arrivals(), std::max(1, steps / 4000)) << i;
  EXPECT_GT(low, 0.8);
  EXPECT_LT(high, 2.4);
  EXPECT_GE(flock.closest_pair_m(), f.rules.min_separation_m);
}

TEST(Flock, SharesOneRoom) {
  FlockParams f = lattice(3);
  f.room.gravity_mps2 = Vec3(0, 0, -9.7);
  f.room.ground_z_m = 0.2;
  f.butterflies[1].gravity_mps2 = Vec3(0, 0, -1);  // overruled by the room
  f.butterflies[2].wing_triangles = 64;
  const Flock flock(f);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(&flock.butterfly(i).vortex(), &flock.butterfly(0).vortex());
    EXPECT_EQ(flock.butterfly(i).params().gravity_mps2, Vec3(0, 0, -9.7));
    EXPECT_EQ(flock.butterfly(i).params().ground_z_m, 0.2);
  }
  // One mesh for the two that fly the same wings, another for the third.
  EXPECT_EQ(&flock.butterfly(0).wings(), &flock.butterfly(1).wings());
  EXPECT_NE(&flock.butterfly(0).wings(), &flock.butterfly(2).wings());
  EXPECT_EQ(flock.butterfly(2).wings().triangle_count(), 64);
  // Each has its own restlessness: the same start and path, other seeds, other flights.
}

TEST(Flock, RefusesWhatCannotFly) {
  FlockParams f;
  EXPECT_THROW(Flock{f}, std::invalid_argument);  // no butterflies
  f = lattice(2);
  f.butterflies[1].start_position_m = f.butterflies[0].start_position_m + Vec3(0.1, 0, 0);
  EXPECT_THROW(Flock{f}, std::invalid_argument);  // closer than 0.2 m
  f = lattice(2);
  f.rules.separation_range_m = f.rules.min_separation_m;
  EXPECT_THROW(Flock{f}, std::invalid_argument);
  f = lattice(2);
  f.rules.alignment_per_s = -1;
  EXPECT_THROW(Flock{f}, std::invalid_argument);
  f = lattice(2);
  f.butterflies.resize(Flock::kMaxButterflies + 1, f.butterflies[0]);
  EXPECT_THROW(Flock{f}, std::invalid_argument);
}

// Two butterflies with no physics but the flock: only the rules move them.
FlockParams pair(const Vec3& a, const Vec3& b, const Vec3& va, const Vec3& vb) {
  FlockParams f;
  f.room.vortex_gain_n = 0.0;
  f.room.gravity_mps2 = Vec3::Zero();
  f.room.ground_z_m.reset();
  for (const auto& [p, v] : {std::pair{a, va}, std::pair{b, vb}}) {
    FlightParams q = coarse(p, 1);
    q.attraction_force_n = 0.0;
    q.start_velocity_mps = v;
    q.air_density_kgpm3 = 0.0;
    f.butterflies.push_back(q);
  }
  f.room.air_density_kgpm3 = 0.0;  // no aerodynamic force either
  return f;
}

TEST(Flock, SeparationPushesApartAndCohesionPullsTogether) {
  {
    Flock f(pair({0, 0, 1}, {0.3, 0, 1}, Vec3::Zero(), Vec3::Zero()));
    f.step();
    // Within the separation range: pushed apart along x, more than cohesion pulls.
    EXPECT_LT(f.butterfly(0).forces().flock_mps2.x(), 0.0);
    EXPECT_GT(f.butterfly(1).forces().flock_mps2.x(), 0.0);
    EXPECT_EQ(f.butterfly(0).forces().flock_mps2, -f.butterfly(1).forces().flock_mps2);
  }
  {
    Flock f(pair({0, 0, 1}, {0.8, 0, 1}, Vec3::Zero(), Vec3::Zero()));
    f.step();
    // Beyond it but within the neighbourhood: cohesion alone, 0.5/s² times the 0.8 m offset.
    EXPECT_NEAR(f.butterfly(0).forces().flock_mps2.x(), 0.5 * 0.8, 1e-12);
    EXPECT_NEAR(f.butterfly(1).forces().flock_mps2.x(), -0.5 * 0.8, 1e-12);
  }
  {
    Flock f(pair({0, 0, 1}, {2.0, 0, 1}, Vec3::Zero(), Vec3::Zero()));
    f.step();
    EXPECT_EQ(f.butterfly(0).forces().flock_mps2, Vec3::Zero());  // out of sight
  }
}

TEST(Flock, AlignmentMatchesTheNeighboursVelocity) {
  FlockParams p = pair({0, 0, 1}, {0, 0.8, 1}, Vec3(1, 0, 0), Vec3(0, 0, 1));
  p.rules.cohesion_per_s2 = 0.0;
  Flock f(p);
  f.step();
  // a = 1/s × (v_other - v_self), from the velocities before the step.
  EXPECT_LT((f.butterfly(0).forces().flock_mps2 - Vec3(-1, 0, 1)).norm(), 1e-12);
  EXPECT_LT((f.butterfly(1).forces().flock_mps2 - Vec3(1, 0, -1)).norm(), 1e-12);
}

TEST(Flock, TheStrongestRulesTakeTheBudgetFirst) {
  FlockParams p = pair({0, 0, 1}, {0.25, 0, 1}, Vec3(0, 3, 0), Vec3(0, -3, 0));
  p.rules.max_steering_mps2 = 10.0;
  Flock f(p);
  f.step();
  // Separation asks for more than the whole budget (40 × 0.875² = 30.6): it gets all of it,
  // straight away from the other; alignment, across, gets nothing.
  const Vec3 a = f.butterfly(0).forces().flock_mps2;
  EXPECT_NEAR(a.norm(), 10.0, 1e-9);
  EXPECT_NEAR(a.x(), -10.0, 1e-9);
  EXPECT_EQ(a.y(), 0.0);
}

// The property: over random crowded flights, no two butterflies are ever closer than the
// minimum. The flights are made to collide: every butterfly of a flock wants the same one or two
// flowers, they start packed near the minimum, and in half of them the separation steering is
// off, so only the step constraint keeps them apart.
TEST(FlockProperty, TheMinimumSeparationIsNeverBroken) {
  const int flocks = testing::slow_build_share(12, 4);
  const int steps = testing::slow_build_share(4000, 8);
  std::uint64_t rng = 2026;
  auto uniform = [&](double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(splitmix64(rng) >> 11) * 0x1.0p-53;
  };
  std::uint64_t contacts = 0;
  double closest_seen = 1e9;
  for (int trial = 0; trial < flocks; ++trial) {
    FlockParams f;
    f.room.seed = splitmix64(rng);
    f.rules.min_separation_m = uniform(0.05, 0.3);
    f.rules.separation_range_m = f.rules.min_separation_m * uniform(1.2, 3.0);
    f.rules.separation_mps2 = trial % 2 == 0 ? 0.0 : uniform(1.0, 60.0);
    f.rules.alignment_per_s = uniform(0.0, 2.0);
    f.rules.cohesion_per_s2 = uniform(0.0, 3.0);
    const int n = 2 + static_cast<int>(splitmix64(rng) % 30);
    const Vec3 flower(uniform(-1, 1), uniform(-1, 1), uniform(1.0, 2.0));
    const Vec3 other = flower + Vec3(uniform(-2, 2), uniform(-2, 2), uniform(-0.3, 0.3));
    const double spacing = f.rules.min_separation_m * 1.01;
    for (int i = 0; i < n; ++i) {
      FlightParams p =
          coarse(flower + spacing * Vec3(i % 4, (i / 4) % 4, i / 16) - Vec3(0.5, 0.5, 0.3), splitmix64(rng));
      p.path.keypoints = trial % 3 == 0 ? std::vector<Vec3>{flower} : std::vector<Vec3>{flower, other};
      p.attraction_force_n = uniform(0.02, 0.06);
      p.start_velocity_mps = Vec3(uniform(-2, 2), uniform(-2, 2), uniform(-1, 1));
      f.butterflies.push_back(p);
    }
    Flock flock(f);
    for (int k = 0; k < steps; ++k) {
      flock.step();
      const double closest = flock.closest_pair_m();
      closest_seen = std::min(closest_seen, closest / f.rules.min_separation_m);
      ASSERT_GE(closest, f.rules.min_separation_m) << fmt::format("flock {} ({} butterflies), step {}", trial, n, k);
    }
    contacts += flock.contacts();
    EXPECT_EQ(flock.speed_cuts(), 0u);
  }
  // The constraint was what held them, not luck: it acted, and they came to the minimum itself.
  EXPECT_GT(contacts, 100u);
  EXPECT_LT(closest_seen, 1.001);
}

// Head-on at 10 m/s each with no steering, and at 30 m/s (past max_speed_mps, so the step is cut
// too): they meet at the minimum and no closer.
TEST(Flock, AHeadOnCollisionStopsAtTheMinimum) {
  for (const double speed : {10.0, 30.0}) {
    FlockParams p = pair({0, 0, 1}, {1.0, 0, 1}, Vec3(speed, 0, 0), Vec3(-speed, 0, 0));
    p.rules.separation_mps2 = 0.0;
    p.rules.alignment_per_s = 0.0;
    p.rules.cohesion_per_s2 = 0.0;
    Flock f(p);
    double closest = 1e9;
    for (int k = 0; k < 200; ++k) {
      f.step();
      closest = std::min(closest, f.closest_pair_m());
    }
    EXPECT_GE(closest, p.rules.min_separation_m) << speed;
    EXPECT_LT(closest, p.rules.min_separation_m + 1e-5) << speed;  // they did meet
    EXPECT_GT(f.contacts(), 0u) << speed;
    EXPECT_EQ(f.speed_cuts() > 0, speed > p.rules.max_speed_mps) << speed;
    // An inelastic contact: after it neither moves on toward the other.
    EXPECT_LE(f.butterfly(0).state().velocity_mps.x(), 1e-9) << speed;
    EXPECT_GE(f.butterfly(1).state().velocity_mps.x(), -1e-9) << speed;
  }
}

// A procession: four butterflies on one loop, 3 m of arc apart, each keeping its place behind the
// one ahead. Their restlessness (±30% of the attraction) makes their speeds differ: left free,
// their spacing drifts by metres within 25 s; kept, it stays within a metre.
TEST(FlockPaths, APlaceOnASharedPathIsKept) {
  PathParams curve;
  curve.mode = TargetMode::path;
  curve.spline.points = {{0, 0, 1.5}, {2, -0.5, 1.6}, {4, 0, 1.5}, {4, 3, 1.6}, {2, 3.5, 1.5}, {0, 3, 1.4}};
  const int steps = testing::slow_build_share(25000, 5);
  auto worst_spacing_error = [&](bool keep) {
    FlockParams f;
    for (int i = 0; i < 4; ++i) {
      FlightParams p;
      p.wing_triangles = 16;
      p.seed = 7 + 13 * static_cast<std::uint64_t>(i);
      p.path = curve;
      p.start_position_m = point_along(curve, 3.0 * (3 - i));
      f.butterflies.push_back(p);
      f.places.push_back(keep && i > 0 ? PathPlace{i - 1, 3.0} : PathPlace{});
    }
    Flock flock(f);
    double worst = 0.0;
    for (int k = 0; k < steps; ++k) {
      flock.step();
      if (k < steps / 4) continue;  // past the take-off
      for (int i = 1; i < 4; ++i)
        worst = std::max(worst, std::abs(flock.butterfly(i - 1).path().progress_m() - 3.0 -
                                         flock.butterfly(i).path().progress_m()));
    }
    // The last one flew on, at half a metre a second at least, not just hung back.
    EXPECT_GT(flock.butterfly(3).path().progress_m(), 0.5 * steps * 1e-3);
    return worst;
  };
  const double kept = worst_spacing_error(true);
  const double free = worst_spacing_error(false);
  EXPECT_LT(kept, 1.2);
  EXPECT_GT(free, kept);
  if (steps == 25000) {
    EXPECT_GT(free, 2.0);  // the full 25 s; a slow build's 5 s drifts less
  }

  FlockParams bad;
  bad.butterflies = {coarse({0, 0, 1.5}, 1), coarse({1, 0, 1.5}, 2)};
  bad.places = {PathPlace{}, PathPlace{0, 1.0}};
  EXPECT_THROW(Flock{bad}, std::invalid_argument);  // keypoint mode has no arc length
  bad.places = {PathPlace{}};
  EXPECT_THROW(Flock{bad}, std::invalid_argument);  // not one per butterfly
}

TEST(FlockAddress, OneNearestOrAll) {
  Flock flock(lattice(12));  // x = 0, 0.5, ... 2.5 on two rows y = 0 and 0.5
  const auto one = flock.select(Addressee::one_of(4));
  EXPECT_EQ(std::vector<int>(one.begin(), one.end()), std::vector<int>{4});
  EXPECT_TRUE(flock.select(Addressee::one_of(12)).empty());
  EXPECT_TRUE(flock.select(Addressee::one_of(-1)).empty());
  const auto all = flock.select(Addressee::everyone());
  EXPECT_EQ(all.size(), 12u);
  EXPECT_TRUE(std::is_sorted(all.begin(), all.end()));
  // The nearest three to a point by butterfly 7 (x = 0.5, y = 0.5): itself, then 1 and 6 and 8 tie
  // at 0.5 m: the lower indices win.
  const auto near = flock.select(Addressee::nearest_to(Vec3(0.5, 0.5, 1.0), 3));
  EXPECT_EQ(std::vector<int>(near.begin(), near.end()), (std::vector<int>{7, 1, 6}));
  EXPECT_EQ(flock.select(Addressee::nearest_to(Vec3::Zero(), 40)).size(), 12u);
  EXPECT_TRUE(flock.select(Addressee::nearest_to(Vec3::Zero(), 0)).empty());
}

TEST(FlockAddress, RestWakeAndFleeReachOnlyThoseAddressed) {
  Flock flock(lattice(12));
  for (int k = 0; k < 20; ++k) flock.step();  // 20 ms: nobody has moved more than a centimetre
  flock.react(Addressee::everyone(), {Reaction::Kind::rest});
  for (int i = 0; i < 12; ++i) {
    EXPECT_TRUE(flock.butterfly(i).path().diverted()) << i;
    EXPECT_EQ(flock.butterfly(i).manual_speed(), 0.0) << i;
  }
  // A PIR by the corner wakes the nearest three only.
  flock.react(Addressee::nearest_to(Vec3(2.5, 0.5, 1.0), 3), {Reaction::Kind::wake});
  const std::set<int> woken{11, 5, 10};
  for (int i = 0; i < 12; ++i) {
    EXPECT_EQ(flock.butterfly(i).path().diverted(), !woken.contains(i)) << i;
    EXPECT_EQ(flock.butterfly(i).manual_speed().has_value(), !woken.contains(i)) << i;
  }
  // One is scared off alone; then a door makes all flee, the same way: from the door toward the
  // flock's centroid, horizontally, each keeping its height.
  flock.react(Addressee::one_of(0), {Reaction::Kind::flee, Vec3(-5, 0, 1), 2.0});
  EXPECT_LT((flock.butterfly(0).path().target() - (flock.butterfly(0).state().position_m + Vec3(2, 0, 0))).norm(), 0.2);
  const Vec3 door(-5, 0.25, 3.0);
  flock.react(Addressee::everyone(), {Reaction::Kind::flee, door, 1.5});
  Vec3 centroid = Vec3::Zero();
  for (int i = 0; i < 12; ++i) centroid += flock.butterfly(i).state().position_m / 12.0;
  Vec3 away = centroid - door;
  away.z() = 0;
  away.normalize();
  for (int i = 0; i < 12; ++i) {
    const FlightModel& m = flock.butterfly(i);
    EXPECT_FALSE(m.manual_speed().has_value()) << i;
    EXPECT_LT((m.path().target() - (m.state().position_m + 1.5 * away)).norm(), 1e-12) << i;
  }
  // A flee is a detour: arriving ends it, and each flies on along its path.
  for (int k = 0; k < 3000; ++k) flock.step();
  for (int i = 0; i < 12; ++i) EXPECT_FALSE(flock.butterfly(i).path().diverted()) << i;
}

TEST(FlockPaths, OffsetAndPhase) {
  PathParams p;
  p.keypoints = {{0, 0, 1}, {1, 0, 1}};
  const PathParams lane = offset_path(p, Vec3(0, 0.5, 0.2));
  EXPECT_EQ(lane.keypoints[1], Vec3(1, 0.5, 1.2));
  p.first_keypoint = 1;
  EXPECT_EQ(Path(p).target(), Vec3(1, 0, 1));
  p.first_keypoint = 2;
  EXPECT_THROW(Path{p}, std::invalid_argument);

  PathParams curve;
  curve.mode = TargetMode::path;
  curve.spline.points = {{0, 0, 1.5}, {3, 0, 1.5}, {3, 3, 1.5}, {0, 3, 1.5}};
  const SampledSpline s(curve.spline);
  const Vec3 a = point_along(curve, 2.0);
  EXPECT_LT((a - s.point_at(2.0)).norm(), 1e-12);
  // A butterfly started there picks up the path at that arc length: one path, two phases.
  Path behind(curve), ahead(curve);
  behind.start(point_along(curve, 0.0));
  ahead.start(point_along(curve, 0.5 * s.length()));
  EXPECT_NEAR(ahead.progress_m() - behind.progress_m(), 0.5 * s.length(), 0.02);
  const PathParams moved = offset_path(curve, Vec3(0, 0, 0.4));
  EXPECT_EQ(moved.spline.points[2], Vec3(3, 3, 1.9));
  EXPECT_THROW(point_along(p, 1.0), std::invalid_argument);
}

TEST(WorkerPool, RunsEveryPartOnceOnItsOwnThread) {
  for (const int threads : {1, 2, 4}) {
    WorkerPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    std::vector<std::atomic<int>> ran(static_cast<std::size_t>(threads));
    std::vector<std::thread::id> ids(static_cast<std::size_t>(threads));
    std::atomic<bool> wrong_parts{false};
    const int runs = testing::slow_build_share(100, 2);
    for (int r = 0; r < runs; ++r) {
      auto job = [&](int part, int parts) {
        if (parts != threads) wrong_parts = true;
        ran[static_cast<std::size_t>(part)].fetch_add(1);
        ids[static_cast<std::size_t>(part)] = std::this_thread::get_id();
      };
      pool.run(job);
      // run() returns only once every part has: all counts equal the runs so far.
      for (int p = 0; p < threads; ++p) ASSERT_EQ(ran[static_cast<std::size_t>(p)].load(), r + 1) << p;
    }
    EXPECT_FALSE(wrong_parts);
    EXPECT_EQ(ids[0], std::this_thread::get_id());  // part 0 is the caller's
    EXPECT_EQ(std::set<std::thread::id>(ids.begin(), ids.end()).size(), static_cast<std::size_t>(threads));
  }
  EXPECT_THROW(WorkerPool{0}, std::invalid_argument);
  EXPECT_THROW(WorkerPool{WorkerPool::kMaxThreads + 1}, std::invalid_argument);
}

}  // namespace
}  // namespace papilio::flight
