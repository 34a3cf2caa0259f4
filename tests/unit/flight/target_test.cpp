// Unit tests of target attraction and keypoint paths (docs/model.md §3; §5 items 4 and 5).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "papilio/flight/target.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::flight {
namespace {

// docs/model.md §3: R(d) = 15/8 d - 10/8 d³ + 3/8 d⁵.
TEST(AttractionRamp, MatchesTabulatedValues) {
  EXPECT_EQ(attraction_ramp(0.0), 0.0);
  EXPECT_NEAR(attraction_ramp(1.0), 1.0, 1e-15);
  EXPECT_NEAR(attraction_ramp(0.5), 15.0 / 16.0 - 10.0 / 64.0 + 3.0 / 256.0, 1e-15);
  EXPECT_NEAR(attraction_ramp(0.5), 0.79296875, 1e-15);
  EXPECT_NEAR(attraction_ramp(0.25), 15.0 / 32.0 - 10.0 / 512.0 + 3.0 / 8192.0, 1e-15);
  EXPECT_NEAR(attraction_ramp(0.8), 1.5 - 0.64 + 0.12288, 1e-15);
}

TEST(AttractionRamp, HasZeroSlopeAtOneAndSlope15Over8AtZero) {
  const double h = 1e-5;
  EXPECT_NEAR((attraction_ramp(1.0 + h) - attraction_ramp(1.0 - h)) / (2 * h), 0.0, 1e-9);
  EXPECT_NEAR((attraction_ramp(h) - attraction_ramp(-h)) / (2 * h), 15.0 / 8.0, 1e-9);
  // R''(1) = -60/8 + 60/8 = 0 too: the ramp meets 1 very flatly.
  EXPECT_NEAR((attraction_ramp(1.0 + h) - 2 * attraction_ramp(1.0) + attraction_ramp(1.0 - h)) / (h * h), 0.0, 1e-4);
}

TEST(AttractionRamp, RisesMonotonicallyFromZeroToOne) {
  double prev = attraction_ramp(0.0);
  for (int k = 1; k <= 1000; ++k) {
    const double v = attraction_ramp(k / 1000.0);
    EXPECT_GT(v, prev) << k;
    EXPECT_LE(v, 1.0 + 1e-15);
    prev = v;
  }
}

TEST(PreferredAcceleration, PointsTowardTheTargetWithTheRampedMagnitude) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  const double F = 0.03, m = 0.428e-3, L = 4.5;
  int checked = 0;
  for (int k = 0; k < 1000; ++k) {
    const Vec3 p(u(rng), u(rng), u(rng)), q(u(rng), u(rng), u(rng));
    const Vec3 r = q - p;
    const double d = r.norm();
    if (d > L) continue;
    ++checked;
    const Vec3 a = preferred_acceleration(p, q, F, m, L);
    // q - p, not the paper's p - q (docs/model.md §3, Decision (sign)).
    EXPECT_GT(a.dot(r), 0.0);
    EXPECT_LT(a.cross(r).norm(), 1e-12 * a.norm() * d);
    const double dl = d / L;
    EXPECT_NEAR(a.norm(), (F / m) * (15.0 / 8 * dl - 10.0 / 8 * dl * dl * dl + 3.0 / 8 * std::pow(dl, 5)),
                1e-12 * F / m);
  }
  EXPECT_GT(checked, 500);
}

TEST(PreferredAcceleration, ByHand) {
  // 2.25 m straight up to a flower with L = 4.5: d = 0.5, R = 0.79296875, F/m = 0.01/0.001 = 10.
  const Vec3 a = preferred_acceleration(Vec3(1, 2, 0), Vec3(1, 2, 2.25), 0.01, 0.001, 4.5);
  EXPECT_NEAR(a.x(), 0.0, 1e-15);
  EXPECT_NEAR(a.y(), 0.0, 1e-15);
  EXPECT_NEAR(a.z(), 7.9296875, 1e-12);
}

TEST(PreferredAcceleration, IsExactlyZeroBeyondTheRangeAndAtTheTarget) {
  const Vec3 q(0.5, -1.0, 2.0);
  const double L = 4.5;
  EXPECT_EQ(preferred_acceleration(q, q, 0.03, 0.4e-3, L), Vec3::Zero());
  EXPECT_EQ(preferred_acceleration(q + Vec3(L + 1e-9, 0, 0), q, 0.03, 0.4e-3, L), Vec3::Zero());
  EXPECT_EQ(preferred_acceleration(q + Vec3(0, 3.0, 3.5), q, 0.03, 0.4e-3, L), Vec3::Zero());
  EXPECT_EQ(preferred_acceleration(q + Vec3(100, 0, 0), q, 0.03, 0.4e-3, L), Vec3::Zero());
  // At exactly L the pull is the full F/m (R(1) = 1), toward the target.
  const Vec3 at_l = preferred_acceleration(q + Vec3(0, 0, L), q, 0.03, 0.4e-3, L);
  EXPECT_NEAR(at_l.z(), -0.03 / 0.4e-3, 1e-9);
  // Very close to the target it fades out linearly: |a| ≈ (F/m)(15/8)(d/L).
  const Vec3 near = preferred_acceleration(q + Vec3(1e-6, 0, 0), q, 0.03, 0.4e-3, L);
  EXPECT_NEAR(near.norm(), (0.03 / 0.4e-3) * 15.0 / 8.0 * 1e-6 / L, 1e-12);
  EXPECT_LT(near.x(), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Paths

PathParams three_points(bool loop) { return PathParams{{Vec3(0, 0, 1), Vec3(2, 0, 1), Vec3(2, 2, 1)}, 0.5, loop}; }

TEST(Path, RejectsAnEmptyPath) { EXPECT_THROW(Path(PathParams{{}, 0.5, true}), std::invalid_argument); }

TEST(Path, AdvancesOnlyWithinTheArrivalRadius) {
  Path path(three_points(true));
  EXPECT_EQ(path.index(), 0);
  EXPECT_EQ(path.target(), Vec3(0, 0, 1));
  EXPECT_FALSE(path.update(Vec3(0.51, 0, 1)));
  EXPECT_FALSE(path.update(Vec3(0.3, 0.3, 1.3)));  // 0.52 m away
  EXPECT_EQ(path.index(), 0);
  EXPECT_EQ(path.arrivals(), 0);
  EXPECT_TRUE(path.update(Vec3(0.49, 0, 1)));
  EXPECT_EQ(path.index(), 1);
  EXPECT_EQ(path.target(), Vec3(2, 0, 1));
  EXPECT_EQ(path.arrivals(), 1);
  // Still near keypoint 0 does not count for keypoint 1.
  EXPECT_FALSE(path.update(Vec3(0.0, 0, 1)));
  EXPECT_EQ(path.index(), 1);
}

TEST(Path, LoopsBackToTheFirstKeypoint) {
  Path path(three_points(true));
  for (int lap = 0; lap < 3; ++lap) {
    for (const Vec3& k : path.params().keypoints) {
      EXPECT_EQ(path.target(), k);
      EXPECT_TRUE(path.update(k + Vec3(0.1, -0.1, 0.2)));
    }
    EXPECT_EQ(path.index(), 0);
    EXPECT_FALSE(path.finished());
  }
  EXPECT_EQ(path.arrivals(), 9);
}

TEST(Path, OpenPathFinishesAndStaysOnItsLastKeypoint) {
  Path path(three_points(false));
  EXPECT_TRUE(path.update(Vec3(0, 0, 1)));
  EXPECT_TRUE(path.update(Vec3(2, 0, 1)));
  EXPECT_FALSE(path.finished());
  EXPECT_TRUE(path.update(Vec3(2, 2, 1)));
  EXPECT_TRUE(path.finished());
  EXPECT_EQ(path.index(), 2);
  EXPECT_EQ(path.target(), Vec3(2, 2, 1));
  // Further visits anywhere change nothing.
  EXPECT_FALSE(path.update(Vec3(2, 2, 1)));
  EXPECT_FALSE(path.update(Vec3(0, 0, 1)));
  EXPECT_EQ(path.index(), 2);
  EXPECT_EQ(path.arrivals(), 3);
}

TEST(Path, SingleFlowerIsReachedOnce) {
  Path path(PathParams{{Vec3(1, 1, 1)}, 0.2, true});
  EXPECT_TRUE(path.update(Vec3(1, 1, 1.1)));
  EXPECT_TRUE(path.finished());
  EXPECT_EQ(path.target(), Vec3(1, 1, 1));
  EXPECT_FALSE(path.update(Vec3(1, 1, 1)));
  EXPECT_EQ(path.arrivals(), 1);
}

}  // namespace
}  // namespace papilio::flight
