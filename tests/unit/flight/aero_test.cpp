// Unit tests of the quasi-steady aerodynamics (docs/model.md §3; §5 items 4 and 7).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "papilio/flight/aero.hpp"
#include "papilio/flight/units.hpp"
#include "papilio/flight/wing.hpp"

namespace papilio::flight {
namespace {

constexpr double kRho = 1.225;

// The fits of docs/model.md §3 written out by hand, α in degrees, with the corrected first C_l term.
double cl_paper(double a) { return -9.5953e-4 * a * a + 0.090635 * a - 0.34182; }
double cd_paper(double a) { return -7.9518e-6 * a * a * a + 1.1527e-3 * a * a + 6.3148e-3 * a + 0.51127; }

void expect_vec_near(const Vec3& got, const Vec3& want, double tol, const char* what = "") {
  EXPECT_NEAR(got.x(), want.x(), tol) << what;
  EXPECT_NEAR(got.y(), want.y(), tol) << what;
  EXPECT_NEAR(got.z(), want.z(), tol) << what;
}

// ---------------------------------------------------------------------------------------------
// Coefficient models (§5.4)

// docs/model.md §3: the paper's C_d and corrected C_l polynomials, tabulated by hand.
TEST(Coefficients, PaperFitsMatchTabulatedValues) {
  struct Row {
    double deg, cl, cd;
  };
  // cl = -9.5953e-4 a² + 0.090635 a - 0.34182;  cd = -7.9518e-6 a³ + 1.1527e-3 a² + 6.3148e-3 a + 0.51127
  const Row rows[] = {
      {0.0, -0.34182, 0.51127},
      {10.0, -0.34182 + 0.90635 - 0.095953, 0.51127 + 0.063148 + 0.115270 - 0.0079518},
      {45.0, 1.79370675, 2.405045725},
      {90.0, 0.043137, 4.6196098},
  };
  for (const Row& r : rows) {
    const Coefficients c = coefficients(LiftModel::paper, deg2rad(r.deg));
    EXPECT_NEAR(c.cl, r.cl, 1e-9) << r.deg << "°";
    EXPECT_NEAR(c.cd, r.cd, 1e-9) << r.deg << "°";
  }
  for (double a = 0.0; a <= 90.0; a += 2.5) {
    const Coefficients c = coefficients(LiftModel::paper, deg2rad(a));
    EXPECT_NEAR(c.cl, cl_paper(a), 1e-12) << a;
    EXPECT_NEAR(c.cd, cd_paper(a), 1e-12) << a;
  }
}

// docs/model.md §3, Decision (lift): zero near 4° and 90°, peak of about 1.8 near 47°.
TEST(Coefficients, CorrectedPaperLiftHasZerosNear4And90AndPeaksNear47) {
  EXPECT_LT(coefficients(LiftModel::paper, deg2rad(3.0)).cl, 0.0);
  EXPECT_GT(coefficients(LiftModel::paper, deg2rad(5.0)).cl, 0.0);
  // Roots of the quadratic: 3.935° and 90.52°.
  EXPECT_NEAR(coefficients(LiftModel::paper, deg2rad(3.9353)).cl, 0.0, 1e-3);
  EXPECT_LT(std::abs(coefficients(LiftModel::paper, deg2rad(90.0)).cl), 0.05);
  double best = -1e9, best_a = 0.0;
  for (double a = 0.0; a <= 90.0; a += 0.01) {
    const double cl = coefficients(LiftModel::paper, deg2rad(a)).cl;
    if (cl > best) best = cl, best_a = a;
  }
  EXPECT_NEAR(best_a, 47.23, 0.02);
  EXPECT_NEAR(best, 1.7985, 1e-3);
  // With the misprinted -0.0095953 the lift would be negative at every angle; here it is positive
  // everywhere between the roots.
  for (double a = 5.0; a <= 90.0; a += 1.0) EXPECT_GT(coefficients(LiftModel::paper, deg2rad(a)).cl, 0.0) << a;
}

// docs/model.md §3: C_l = 1.8 sin 2α, C_d = 1.9 sin²α + 0.028 (after Dickinson).
TEST(Coefficients, DickinsonMatchesItsSines) {
  EXPECT_NEAR(coefficients(LiftModel::dickinson, 0.0).cl, 0.0, 1e-15);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, 0.0).cd, 0.028, 1e-15);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, deg2rad(45.0)).cl, 1.8, 1e-12);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, deg2rad(45.0)).cd, 0.978, 1e-12);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, deg2rad(90.0)).cl, 0.0, 1e-12);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, deg2rad(90.0)).cd, 1.928, 1e-12);
  const double a34 = std::atan2(3.0, 4.0);  // sin = 0.6, cos = 0.8
  EXPECT_NEAR(coefficients(LiftModel::dickinson, a34).cl, 1.728, 1e-12);
  EXPECT_NEAR(coefficients(LiftModel::dickinson, a34).cd, 0.712, 1e-12);
  for (double a = 0.0; a <= 90.0; a += 3.0) {
    const double r = deg2rad(a);
    const Coefficients c = coefficients(LiftModel::dickinson, r);
    EXPECT_NEAR(c.cl, 1.8 * std::sin(2 * r), 1e-12);
    EXPECT_NEAR(c.cd, 1.9 * std::sin(r) * std::sin(r) + 0.028, 1e-12);
  }
}

TEST(Coefficients, LiftModelNamesParse) {
  EXPECT_EQ(lift_model_from_name("paper"), LiftModel::paper);
  EXPECT_EQ(lift_model_from_name("dickinson"), LiftModel::dickinson);
  EXPECT_FALSE(lift_model_from_name("Paper").has_value());
  EXPECT_FALSE(lift_model_from_name("").has_value());
}

TEST(AtanFirstQuadrant, MatchesAtan2OverAGrid) {
  double worst = 0.0;
  for (double scale : {1e-6, 1e-2, 1.0, 7.3, 1e4}) {
    for (int i = 0; i <= 200; ++i) {
      for (int j = 0; j <= 200; ++j) {
        const float y = static_cast<float>(scale * i / 200.0);
        const float x = static_cast<float>(scale * j / 200.0);
        const double want = (i == 0 && j == 0) ? 0.0 : std::atan2(double(y), double(x));
        worst = std::max(worst, std::abs(double(atan_first_quadrant(y, x)) - want));
      }
    }
  }
  EXPECT_LT(worst, 2e-6);
  EXPECT_EQ(atan_first_quadrant(0.0f, 0.0f), 0.0f);
  EXPECT_EQ(atan_first_quadrant(0.0f, 2.0f), 0.0f);
  EXPECT_NEAR(atan_first_quadrant(2.0f, 0.0f), kPi / 2, 2e-6);
  EXPECT_NEAR(atan_first_quadrant(1.0f, 1.0f), kPi / 4, 2e-6);
}

TEST(AtanFirstQuadrant, IsMonotoneInTheRatio) {
  float prev = -1.0f;
  for (int k = 0; k <= 2000; ++k) {
    const double a = kPi / 2 * k / 2000.0;
    const float v = atan_first_quadrant(static_cast<float>(std::sin(a)), static_cast<float>(std::cos(a)));
    EXPECT_GE(v, prev - 1e-7f) << k;
    prev = v;
  }
}

// ---------------------------------------------------------------------------------------------
// One flat triangle by hand (§5.7)

// V = (0, -4, 3) m/s over a 1 cm² plate with n = z, span t = y: |V| = 5, α = atan(3/4) = 36.87°.
// q = ½ ρ A |V|² = 0.5 · 1.225 · 1e-4 · 25 = 1.53125e-3 N. Drag along V̂ = (0, -0.8, 0.6); lift along
// n - (n·V̂)V̂ normalised = (0, 0.6, 0.8), on n·V's side (n·V = 3 > 0).
TEST(TriangleForce, FlatPlateByHandPaperModel) {
  const Vec3 V(0.0, -4.0, 3.0), n(0, 0, 1), t(0, 1, 0);
  const double q = 1.53125e-3;
  const double cl = 1.6955083078082935, cd = 1.9125155762385364;  // the fits at 36.8699°
  EXPECT_NEAR(cl_paper(rad2deg(std::atan2(3.0, 4.0))), cl, 1e-12);
  EXPECT_NEAR(cd_paper(rad2deg(std::atan2(3.0, 4.0))), cd, 1e-12);
  const Vec3 want = q * cd * Vec3(0.0, -0.8, 0.6) + q * cl * Vec3(0.0, 0.6, 0.8);
  expect_vec_near(triangle_force(V, n, t, 1e-4, LiftModel::paper, kRho), want, 1e-15);
  // Numerically: F = (0, -7.8508e-4, 3.8341e-3) N.
  expect_vec_near(triangle_force(V, n, t, 1e-4, LiftModel::paper, kRho),
                  Vec3(0.0, -7.850833230933375e-4, 3.834121362734315e-3), 1e-15);
}

TEST(TriangleForce, FlatPlateByHandDickinsonModel) {
  const Vec3 V(0.0, -4.0, 3.0), n(0, 0, 1), t(0, 1, 0);
  const double q = 1.53125e-3;
  // C_l = 1.8 · 2 · 0.6 · 0.8 = 1.728, C_d = 1.9 · 0.36 + 0.028 = 0.712.
  const Vec3 want = q * Vec3(0.0, 0.712 * -0.8 + 1.728 * 0.6, 0.712 * 0.6 + 1.728 * 0.8);
  expect_vec_near(triangle_force(V, n, t, 1e-4, LiftModel::dickinson, kRho), want, 1e-15);
  expect_vec_near(want, Vec3(0.0, 1.53125e-3 * 0.4672, 1.53125e-3 * 1.8096), 1e-15);
}

// V = (1, 2, -2): |V| = 3, n·V = -2, t·V = 2, α = 45°. A = 2 cm²: q = 0.5·1.225·2e-4·9 = 1.1025e-3.
// V̂ = (1, 2, -2)/3; n - (n·V̂)V̂ = (2, 4, 5)/9, of norm √5/3; n·V < 0 so lift is along -(2, 4, 5)/(3√5).
TEST(TriangleForce, FlatPlateByHandLiftOnTheSideNDotVPointsTo) {
  const Vec3 V(1.0, 2.0, -2.0), n(0, 0, 1), t(0, 1, 0);
  const double q = 1.1025e-3;
  const Vec3 drag_dir = Vec3(1, 2, -2) / 3.0;
  const Vec3 lift_dir = -Vec3(2, 4, 5) / (3.0 * std::sqrt(5.0));
  const Vec3 paper = q * (2.405045725 * drag_dir + 1.79370675 * lift_dir);
  const Vec3 dick = q * (0.978 * drag_dir + 1.8 * lift_dir);
  expect_vec_near(triangle_force(V, n, t, 2e-4, LiftModel::paper, kRho), paper, 1e-14);
  expect_vec_near(triangle_force(V, n, t, 2e-4, LiftModel::dickinson, kRho), dick, 1e-14);
  // Flipping the normal changes nothing: the side comes from n·V, not from n's orientation.
  expect_vec_near(triangle_force(V, -n, t, 2e-4, LiftModel::paper, kRho), paper, 1e-14);
  expect_vec_near(triangle_force(V, n, -t, 2e-4, LiftModel::paper, kRho), paper, 1e-14);
}

TEST(TriangleForce, AirAlongTheNormalIsPureDragAt90Degrees) {
  const Vec3 V(0, 0, -2.0);
  const Vec3 f = triangle_force(V, Vec3::UnitZ(), Vec3::UnitY(), 1e-4, LiftModel::paper, kRho);
  // Lift's direction is undefined when V ∥ n; C_l(90°) is tiny and the lift is dropped.
  expect_vec_near(f, Vec3(0, 0, -0.5 * kRho * 1e-4 * 4.0 * 4.6196098), 1e-12);
}

TEST(TriangleForce, StillAirGivesNoForce) {
  EXPECT_EQ(triangle_force(Vec3::Zero(), Vec3::UnitZ(), Vec3::UnitY(), 1e-4, LiftModel::paper, kRho), Vec3::Zero());
}

TEST(TriangleForce, DragAlongVLiftPerpendicularInThePlaneOfVAndN) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int k = 0; k < 500; ++k) {
    const Vec3 V(3 * g(rng), 3 * g(rng), 3 * g(rng));
    const Vec3 n = Vec3(g(rng), g(rng), g(rng)).normalized();
    const Vec3 t = n.cross(Vec3(g(rng), g(rng), g(rng))).normalized();  // a span axis in the plate
    const double area = 1e-5 * (1.0 + std::abs(g(rng)));
    for (LiftModel model : {LiftModel::paper, LiftModel::dickinson}) {
      const Vec3 f = triangle_force(V, n, t, area, model, kRho);
      const double alpha = std::atan2(std::abs(V.dot(n)), std::abs(V.dot(t)));
      const Coefficients c = coefficients(model, alpha);
      const double q = 0.5 * kRho * area * V.squaredNorm();
      const Vec3 vh = V.normalized();
      const double drag = f.dot(vh);
      const Vec3 lift = f - drag * vh;
      EXPECT_NEAR(drag, q * c.cd, 1e-12 * q);
      EXPECT_NEAR(lift.norm(), q * std::abs(c.cl), 1e-9 * q);
      EXPECT_NEAR(lift.dot(vh), 0.0, 1e-12 * q);                      // perpendicular to V
      EXPECT_NEAR(lift.dot(V.cross(n).normalized()), 0.0, 1e-9 * q);  // in the plane of V and n
      if (std::abs(c.cl) > 1e-3) {
        // On the side n·V points to (reversed where C_l < 0, below 3.9° in the paper's fit).
        EXPECT_GT(lift.dot(n) * V.dot(n) * c.cl, 0.0);
      }
    }
  }
}

TEST(TriangleForce, ScalesWithDensityAreaAndSpeedSquared) {
  const Vec3 V(0.3, -1.2, 0.7), n(0, 0, 1), t(0, 1, 0);
  const Vec3 f = triangle_force(V, n, t, 1e-4, LiftModel::paper, kRho);
  expect_vec_near(triangle_force(V, n, t, 3e-4, LiftModel::paper, kRho), 3.0 * f, 1e-15);
  expect_vec_near(triangle_force(V, n, t, 1e-4, LiftModel::paper, 2 * kRho), 2.0 * f, 1e-15);
  expect_vec_near(triangle_force(2.0 * V, n, t, 1e-4, LiftModel::paper, kRho), 4.0 * f, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// The vectorised kernel against the reference (§5.7)

const Wings& monarch() {
  static const Wings w = build_wings(Species::monarch, 2096, 26e-4);
  return w;
}

// Σ triangle_force with V = air - ω × c, c = (cx, s·cy, 0), n = z, t = y.
Vec3 reference_force(const WingMesh& mesh, const WingMotion& m, LiftModel model) {
  const Vec3 air = m.air.cast<double>(), omega = m.omega.cast<double>();
  Vec3 sum = Vec3::Zero();
  for (std::size_t i = 0; i < mesh.size(); ++i) {
    const Vec3 c(mesh.cx[i], m.span_sign * mesh.cy[i], 0.0);
    sum += triangle_force(air - omega.cross(c), Vec3::UnitZ(), Vec3::UnitY(), mesh.area[i], model, kRho);
  }
  return sum;
}

TEST(WingForce, MatchesTheSumOfTriangleForcesForRandomMotions) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> air(-4.0f, 4.0f), om(-120.0f, 120.0f);
  double worst = 0.0;
  for (int k = 0; k < 40; ++k) {
    WingMotion m;
    m.air = Eigen::Vector3f(air(rng), air(rng), air(rng));
    m.omega = Eigen::Vector3f(om(rng), om(rng), om(rng));
    for (float sign : {1.0f, -1.0f}) {
      m.span_sign = sign;
      for (const WingMesh* mesh : {&monarch().fore, &monarch().hind}) {
        for (LiftModel model : {LiftModel::paper, LiftModel::dickinson}) {
          const Vec3 want = reference_force(*mesh, m, model);
          const Vec3 got = wing_force(*mesh, m, model, kRho);
          ASSERT_GT(want.norm(), 0.0);
          const double rel = (got - want).norm() / want.norm();
          worst = std::max(worst, rel);
          EXPECT_LT(rel, 1e-4) << "motion " << k << " sign " << sign;
        }
      }
    }
  }
  RecordProperty("worst_relative_error", std::to_string(worst));
}

TEST(WingForce, MatchesTheReferenceForAFlappingWingInForwardFlight) {
  // A flap about the root's x axis at 11 Hz, 75° amplitude, in 1 m/s of head wind.
  WingMotion m;
  m.air = Eigen::Vector3f(-1.0f, 0.0f, 0.1f);
  m.omega = Eigen::Vector3f(static_cast<float>(kTwoPi * 11.0 * deg2rad(75.0)), 0.0f, 0.0f);
  for (float sign : {1.0f, -1.0f}) {
    m.span_sign = sign;
    for (LiftModel model : {LiftModel::paper, LiftModel::dickinson}) {
      const Vec3 want = reference_force(monarch().fore, m, model);
      const Vec3 got = wing_force(monarch().fore, m, model, kRho);
      EXPECT_LT((got - want).norm(), 1e-4 * want.norm());
    }
  }
}

TEST(WingForce, UniformAirOnTheWholeWingIsTheFlatPlateByHand) {
  // No rotation: every triangle sees V = (0, -4, 3), so the wing is one flat plate of its area.
  WingMotion m;
  m.air = Eigen::Vector3f(0.0f, -4.0f, 3.0f);
  m.omega = Eigen::Vector3f::Zero();
  const double area = monarch().fore.total_area();
  const double q = 0.5 * kRho * area * 25.0;
  const Vec3 paper = q * (1.9125155762385364 * Vec3(0, -0.8, 0.6) + 1.6955083078082935 * Vec3(0, 0.6, 0.8));
  const Vec3 dick = q * (0.712 * Vec3(0, -0.8, 0.6) + 1.728 * Vec3(0, 0.6, 0.8));
  for (float sign : {1.0f, -1.0f}) {
    m.span_sign = sign;
    EXPECT_LT((wing_force(monarch().fore, m, LiftModel::paper, kRho) - paper).norm(), 1e-5 * paper.norm());
    EXPECT_LT((wing_force(monarch().fore, m, LiftModel::dickinson, kRho) - dick).norm(), 1e-5 * dick.norm());
  }
  // Air straight down the normal: pure drag, C_d(90°) = 4.6196.
  m.air = Eigen::Vector3f(0.0f, 0.0f, -2.0f);
  m.span_sign = 1.0f;
  const Vec3 f = wing_force(monarch().fore, m, LiftModel::paper, kRho);
  const Vec3 want(0, 0, -0.5 * kRho * area * 4.0 * 4.6196098);
  EXPECT_LT((f - want).norm(), 1e-5 * want.norm());
}

TEST(WingForce, RightWingIsTheMirrorImageOfTheLeft) {
  // Left wing with (air, ω); its mirror image through the x-z plane moves with (M air, -M ω)
  // (ω is an axial vector) and must feel the mirrored force M F.
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f), w(-80.0f, 80.0f);
  const Eigen::Vector3f mf(1.0f, -1.0f, 1.0f);
  const Vec3 md(1.0, -1.0, 1.0);
  for (int k = 0; k < 20; ++k) {
    WingMotion left{{u(rng), u(rng), u(rng)}, {w(rng), w(rng), w(rng)}, 1.0f};
    WingMotion right{left.air.cwiseProduct(mf), -left.omega.cwiseProduct(mf), -1.0f};
    for (LiftModel model : {LiftModel::paper, LiftModel::dickinson}) {
      const Vec3 fl = wing_force(monarch().hind, left, model, kRho);
      const Vec3 fr = wing_force(monarch().hind, right, model, kRho);
      EXPECT_LT((fr - fl.cwiseProduct(md)).norm(), 1e-6 * fl.norm()) << k;
    }
  }
}

TEST(WingForce, StillAirOnAStillWingGivesNoForce) {
  const WingMotion m{Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero(), 1.0f};
  EXPECT_EQ(wing_force(monarch().fore, m, LiftModel::paper, kRho), Vec3::Zero());
  EXPECT_EQ(wing_force(monarch().fore, m, LiftModel::dickinson, kRho), Vec3::Zero());
}

TEST(WingForce, ZeroDensityGivesNoForce) {
  const WingMotion m{{1.0f, -2.0f, 0.5f}, {30.0f, 0.0f, 5.0f}, 1.0f};
  EXPECT_EQ(wing_force(monarch().fore, m, LiftModel::paper, 0.0), Vec3::Zero());
}

// docs/model.md §3: on an x86-64 CPU with AVX2, wing_force runs the paper's kernel eight triangles
// at a time; it must give the portable kernel's bits exactly (else a trace would change with the
// CPU it was flown on). Wings of 1 to about 30 triangles (every remainder of 8 and of 4), the
// coarse and full monarch and the swallowtail, both sides, random motions from still air to a
// stroke at full speed. Where the CPU has no AVX2 both are the portable kernel and this passes
// trivially: the test says so.
TEST(AeroKernel, TheWideKernelGivesThePortableBits) {
  if (!wing_force_is_wide()) GTEST_LOG_(INFO) << "no AVX2 here: wing_force is the portable kernel";
  std::mt19937 rng(18);
  std::uniform_real_distribution<float> air(-3.0f, 3.0f), spin(-120.0f, 120.0f);
  std::vector<WingMesh> meshes;
  for (int t = 4; t <= 100; t += 2) {
    const Wings w = build_wings(Species::monarch, t, 26e-4);
    meshes.push_back(w.fore);
    meshes.push_back(w.hind);
  }
  for (const int t : {64, 2096}) {
    const Wings w = build_wings(Species::monarch, t, 26e-4);
    meshes.push_back(w.fore);
    meshes.push_back(w.hind);
  }
  meshes.push_back(build_wings(Species::swallowtail, 4132, 28e-4).fore);
  int cases = 0;
  for (const WingMesh& mesh : meshes) {
    for (int k = 0; k < 40; ++k) {
      WingMotion m;
      m.air = k == 0 ? Eigen::Vector3f::Zero() : Eigen::Vector3f(air(rng), air(rng), air(rng));
      m.omega = k == 1 ? Eigen::Vector3f::Zero() : Eigen::Vector3f(spin(rng), spin(rng), spin(rng));
      m.span_sign = k % 2 == 0 ? 1.0f : -1.0f;
      const Vec3 wide = wing_force(mesh, m, LiftModel::paper, 1.225);
      const Vec3 portable = wing_force_portable(mesh, m, LiftModel::paper, 1.225);
      ASSERT_EQ(std::memcmp(wide.data(), portable.data(), sizeof(double) * 3), 0)
          << mesh.size() << " triangles, case " << k << ": " << wide.transpose() << " vs " << portable.transpose();
      ++cases;
    }
  }
  EXPECT_GT(cases, 3000);
}

// The model computes a wing and its mirror image in one pass over their mesh (wing_force_pair):
// each must get the bits it gets alone, for both lift models, on wings with every remainder of 8.
TEST(AeroKernel, APairOfWingsGivesTheBitsOfEachAlone) {
  std::mt19937 rng(19);
  std::uniform_real_distribution<float> air(-3.0f, 3.0f), spin(-120.0f, 120.0f);
  std::vector<WingMesh> meshes;
  for (const int t : {4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30, 32, 34, 64, 2096}) {
    const Wings w = build_wings(Species::monarch, t, 26e-4);
    meshes.push_back(w.fore);
    meshes.push_back(w.hind);
  }
  int cases = 0;
  for (const WingMesh& mesh : meshes) {
    for (int k = 0; k < 20; ++k) {
      WingMotion a, b;
      a.air = Eigen::Vector3f(air(rng), air(rng), air(rng));
      a.omega = Eigen::Vector3f(spin(rng), spin(rng), spin(rng));
      b.air = k == 0 ? a.air : Eigen::Vector3f(air(rng), air(rng), air(rng));
      b.omega = k == 0 ? a.omega : Eigen::Vector3f(spin(rng), spin(rng), spin(rng));
      b.span_sign = -1.0f;
      for (const LiftModel model : {LiftModel::paper, LiftModel::dickinson}) {
        const std::array<Vec3, 2> pair = wing_force_pair(mesh, a, b, model, 1.225);
        const Vec3 alone[2] = {wing_force(mesh, a, model, 1.225), wing_force(mesh, b, model, 1.225)};
        for (int w = 0; w < 2; ++w) {
          ASSERT_EQ(std::memcmp(pair[static_cast<std::size_t>(w)].data(), alone[w].data(), sizeof(double) * 3), 0)
              << mesh.size() << " triangles, case " << k << ", wing " << w;
        }
        EXPECT_NE(pair[0], pair[1]) << "the two wings' motions differ, and so must their forces";
        ++cases;
      }
    }
  }
  EXPECT_EQ(cases, 36 * 20 * 2);
}

}  // namespace
}  // namespace papilio::flight
