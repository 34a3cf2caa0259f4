// Unit tests of Perlin's improved noise and the curl noise of the vortex force (docs/model.md §3; §5 item 6).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "papilio/flight/noise.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::flight {
namespace {

Vec3 random_point(std::mt19937_64& rng, double extent) {
  std::uniform_real_distribution<double> u(-extent, extent);
  return Vec3(u(rng), u(rng), u(rng));
}

// splitmix64's published reference output for state 0 (Vigna); the model's seeding rests on it.
TEST(Splitmix64, MatchesTheReferenceSequence) {
  std::uint64_t s = 0;
  EXPECT_EQ(splitmix64(s), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(splitmix64(s), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(splitmix64(s), 0x06C45D188009454Full);
  EXPECT_EQ(s, 3 * 0x9E3779B97F4A7C15ull);
}

// docs/model.md §3 (Perlin's improved noise, 2002): gradient noise is zero on every lattice point.
TEST(ImprovedNoise, IsZeroOnLatticePoints) {
  const ImprovedNoise n(7);
  for (int x = -5; x <= 5; ++x)
    for (int y = -5; y <= 5; ++y)
      for (int z = -5; z <= 5; ++z) EXPECT_EQ(n.value(Vec3(x, y, z)), 0.0);
}

// docs/model.md §3 (Perlin 2002): the gradients are the twelve cube-edge vectors, so on a lattice point
// the gradient has two components of ±1 and one of 0.
TEST(ImprovedNoise, LatticeGradientsAreCubeEdgeVectors) {
  const ImprovedNoise n(99);
  int seen[3] = {0, 0, 0};  // how often each axis is the zero one
  for (int x = -4; x <= 4; ++x)
    for (int y = -4; y <= 4; ++y)
      for (int z = -4; z <= 4; ++z) {
        Vec3 g;
        n.value_and_gradient(Vec3(x, y, z), g);
        int zeros = 0;
        for (int i = 0; i < 3; ++i) {
          EXPECT_TRUE(g[i] == 0.0 || std::abs(g[i]) == 1.0) << g.transpose();
          if (g[i] == 0.0) ++zeros, ++seen[i];
        }
        EXPECT_EQ(zeros, 1) << g.transpose();
      }
  // All three families of edges occur.
  for (int i = 0; i < 3; ++i) EXPECT_GT(seen[i], 50);
}

TEST(ImprovedNoise, AnalyticGradientMatchesFiniteDifferences) {
  const ImprovedNoise n(3);
  std::mt19937_64 rng(1);
  const double h = 1e-6;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 q = random_point(rng, 40.0);
    Vec3 g;
    const double v = n.value_and_gradient(q, g);
    EXPECT_EQ(v, n.value(q));
    for (int i = 0; i < 3; ++i) {
      Vec3 a = q, b = q;
      a[i] += h;
      b[i] -= h;
      EXPECT_NEAR(g[i], (n.value(a) - n.value(b)) / (2 * h), 1e-6) << "at " << q.transpose();
    }
  }
}

TEST(ImprovedNoise, GradientIsContinuousAcrossCellFaces) {
  // The quintic fade makes the noise C² (Perlin 2002): value and gradient match across a face.
  const ImprovedNoise n(12);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int k = 0; k < 300; ++k) {
    const int axis = k % 3;
    Vec3 q(std::floor(10 * u(rng)) + u(rng), std::floor(10 * u(rng)) + u(rng), std::floor(10 * u(rng)) + u(rng));
    q[axis] = std::round(q[axis]);
    Vec3 lo = q, hi = q, glo, ghi;
    lo[axis] -= 1e-9;
    hi[axis] += 1e-9;
    const double vlo = n.value_and_gradient(lo, glo), vhi = n.value_and_gradient(hi, ghi);
    EXPECT_NEAR(vlo, vhi, 1e-8);
    EXPECT_LT((glo - ghi).norm(), 1e-7);
  }
}

TEST(ImprovedNoise, RepeatsEvery256Cells) {
  const ImprovedNoise n(5);
  std::mt19937_64 rng(3);
  for (int k = 0; k < 200; ++k) {
    const Vec3 q = random_point(rng, 10.0);
    EXPECT_NEAR(n.value(q), n.value(q + Vec3(256, 0, 0)), 1e-9);
    EXPECT_NEAR(n.value(q), n.value(q + Vec3(0, -256, 512)), 1e-9);
  }
}

TEST(ImprovedNoise, IsBoundedAndNotTrivial) {
  const ImprovedNoise n(8);
  std::mt19937_64 rng(4);
  double lo = 0, hi = 0, sum2 = 0;
  const int count = 20000;
  for (int k = 0; k < count; ++k) {
    const double v = n.value(random_point(rng, 100.0));
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    sum2 += v * v;
  }
  EXPECT_GT(lo, -1.1);
  EXPECT_LT(hi, 1.1);
  EXPECT_LT(lo, -0.5);
  EXPECT_GT(hi, 0.5);
  EXPECT_GT(std::sqrt(sum2 / count), 0.1);
}

TEST(ImprovedNoise, SameSeedSameFieldDifferentSeedsDiffer) {
  const ImprovedNoise a(1), b(1), c(2);
  std::mt19937_64 rng(5);
  int differ = 0;
  for (int k = 0; k < 100; ++k) {
    const Vec3 q = random_point(rng, 20.0);
    EXPECT_EQ(a.value(q), b.value(q));
    if (std::abs(a.value(q) - c.value(q)) > 1e-6) ++differ;
  }
  EXPECT_GT(differ, 90);
}

// ---------------------------------------------------------------------------------------------
// Curl noise (Bridson et al. 2007)

const Vec3 kScale(2.2, 2.2, 0.55);  // the model's default g

Vec3 partial(const CurlNoise& c, const Vec3& p, int axis, double h, double t = 0.0) {
  Vec3 a = p, b = p;
  a[axis] += h;
  b[axis] -= h;
  return (c.curl(a, t) - c.curl(b, t)) / (2 * h);
}

// docs/model.md §3 and §5.6: the curl field is divergence-free.
TEST(CurlNoise, NumericalDivergenceIsNearZero) {
  std::mt19937_64 rng(6);
  for (std::uint64_t seed : {1ull, 2ull, 12345ull}) {
    for (const Vec3& scale : {kScale, Vec3(22, 5.5, 22), Vec3(1, 1, 1)}) {
      const CurlNoise c(seed, scale);
      const double h = 1e-4 * scale.minCoeff();
      double typical = 0.0;
      double worst_div = 0.0;
      const int count = 300;
      for (int k = 0; k < count; ++k) {
        const Vec3 p = random_point(rng, 5.0).cwiseProduct(scale);
        const Vec3 dx = partial(c, p, 0, h), dy = partial(c, p, 1, h), dz = partial(c, p, 2, h);
        typical += (dx.norm() + dy.norm() + dz.norm()) / 3.0;
        worst_div = std::max(worst_div, std::abs(dx.x() + dy.y() + dz.z()));
      }
      typical /= count;
      EXPECT_GT(typical, 0.0);
      EXPECT_LT(worst_div, 1e-5 * typical) << "seed " << seed << " scale " << scale.transpose();
    }
  }
}

TEST(CurlNoise, FieldIsNotTrivial) {
  const CurlNoise c(1, kScale);
  std::mt19937_64 rng(7);
  double sum = 0.0;
  for (int k = 0; k < 500; ++k) sum += c.curl(random_point(rng, 10.0)).norm();
  // ∇ψ is O(1) per noise unit, so |curl| is O(1 / g) = O(1) per metre here.
  EXPECT_GT(sum / 500, 0.1);
  EXPECT_LT(sum / 500, 10.0);
}

TEST(CurlNoise, ScalingTheFieldScalesItsCurl) {
  // curl is a derivative in metres: a field twice as large has half the curl at the matching point.
  const CurlNoise a(4, kScale), b(4, 2.0 * kScale);
  std::mt19937_64 rng(8);
  for (int k = 0; k < 100; ++k) {
    const Vec3 p = random_point(rng, 5.0);
    EXPECT_LT((b.curl(2.0 * p) - 0.5 * a.curl(p)).norm(), 1e-12 * (1.0 + a.curl(p).norm()));
  }
}

TEST(CurlNoise, FrozenWithoutScrollAndMovesWithIt) {
  const CurlNoise frozen(3, kScale);
  const Vec3 scroll(0.1, -0.05, 0.2);  // noise units per second
  const CurlNoise moving(3, kScale, scroll);
  std::mt19937_64 rng(9);
  for (int k = 0; k < 100; ++k) {
    const Vec3 p = random_point(rng, 5.0);
    const double t = 0.37 * k;
    EXPECT_EQ(frozen.curl(p, t), frozen.curl(p, 0.0));
    // Sampling at time t is sampling the frozen field at p + (scroll t) ⊙ g.
    const Vec3 want = frozen.curl(p + (scroll * t).cwiseProduct(kScale));
    EXPECT_LT((moving.curl(p, t) - want).norm(), 1e-9 * (1.0 + want.norm()));
  }
}

TEST(CurlNoise, SameSeedSameFieldDifferentSeedsDiffer) {
  const CurlNoise a(10, kScale), b(10, kScale), c(11, kScale);
  std::mt19937_64 rng(10);
  int differ = 0;
  for (int k = 0; k < 100; ++k) {
    const Vec3 p = random_point(rng, 5.0);
    EXPECT_EQ(a.curl(p), b.curl(p));
    if ((a.curl(p) - c.curl(p)).norm() > 1e-6) ++differ;
  }
  EXPECT_GT(differ, 90);
}

TEST(CurlNoise, ThreeComponentFieldsAreIndependent) {
  // Each of the three potentials has its own seed: the curl's components are not copies.
  const CurlNoise c(1, Vec3(1, 1, 1));
  std::mt19937_64 rng(11);
  double sxy = 0, sxx = 0, syy = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 v = c.curl(random_point(rng, 30.0));
    sxy += v.x() * v.y();
    sxx += v.x() * v.x();
    syy += v.y() * v.y();
  }
  EXPECT_LT(std::abs(sxy) / std::sqrt(sxx * syy), 0.2);
}

}  // namespace
}  // namespace papilio::flight
