#include "papilio/flight/aero.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::flight {

namespace {

// The paper's fits, α in degrees. The first C_l coefficient is -9.5953e-4, not the printed
// -0.0095953 (docs/model.md §3, Decision (lift)).
constexpr double kCd3 = -7.9518e-6, kCd2 = 1.1527e-3, kCd1 = 6.3148e-3, kCd0 = 0.51127;
constexpr double kCl2 = -9.5953e-4, kCl1 = 0.090635, kCl0 = -0.34182;

template <typename T>
T paper_cl(T a_deg) {
  return (T(kCl2) * a_deg + T(kCl1)) * a_deg + T(kCl0);
}
template <typename T>
T paper_cd(T a_deg) {
  return ((T(kCd3) * a_deg + T(kCd2)) * a_deg + T(kCd1)) * a_deg + T(kCd0);
}

// Odd polynomial fitted (Lawson-weighted least squares) to atan on [0, 1].
constexpr float kAtan[6] = {0.99997722f, -0.33262283f, 0.19354039f, -0.11642649f, 0.05264734f, -0.01171913f};

// Written with selects and a clamped divisor so it inlines into the vectorised kernel.
inline float atan_quadrant1(float y, float x) {
  const float hi = std::max(x, y);
  const float lo = std::min(x, y);
  const float r = lo / std::max(hi, 1e-30f);
  const float r2 = r * r;
  const float p =
      r * (kAtan[0] + r2 * (kAtan[1] + r2 * (kAtan[2] + r2 * (kAtan[3] + r2 * (kAtan[4] + r2 * kAtan[5])))));
  return y > x ? 1.5707963f - p : p;
}

}  // namespace

std::optional<LiftModel> lift_model_from_name(std::string_view name) {
  if (name == "paper") return LiftModel::paper;
  if (name == "dickinson") return LiftModel::dickinson;
  return std::nullopt;
}

Coefficients coefficients(LiftModel model, double alpha_rad) {
  if (model == LiftModel::paper) {
    const double a = rad2deg(alpha_rad);
    return {paper_cl(a), paper_cd(a)};
  }
  const double s = std::sin(alpha_rad);
  return {1.8 * std::sin(2.0 * alpha_rad), 1.9 * s * s + 0.028};
}

float atan_first_quadrant(float y, float x) { return atan_quadrant1(y, x); }

Vec3 triangle_force(const Vec3& V, const Vec3& n, const Vec3& t, double area, LiftModel model, double rho) {
  const double speed = V.norm();
  if (speed == 0.0) return Vec3::Zero();
  const double vn = V.dot(n);
  const double alpha = std::atan2(std::abs(vn), std::abs(V.dot(t)));
  const Coefficients c = coefficients(model, alpha);
  const double q = 0.5 * rho * area * speed * speed;
  const Vec3 v_hat = V / speed;
  Vec3 f = q * c.cd * v_hat;
  const Vec3 across = n - n.dot(v_hat) * v_hat;  // n's part perpendicular to V
  const double across_norm = across.norm();
  if (across_norm > 1e-9) f += q * c.cl * std::copysign(1.0, vn) * across / across_norm;
  return f;
}

namespace {

template <LiftModel kModel>
Vec3 wing_force_kernel(const WingMesh& wing, const WingMotion& m, double rho) {
  const float* __restrict cx = wing.cx.data();
  const float* __restrict cy = wing.cy.data();
  const float* __restrict area = wing.area.data();
  const int n = static_cast<int>(wing.cx.size());
  const float ax = m.air.x(), ay = m.air.y(), az = m.air.z();
  const float ox = m.omega.x(), oy = m.omega.y(), oz = m.omega.z();
  const float s = m.span_sign;
  const float half_rho = static_cast<float>(0.5 * rho);
  float fx = 0.0f, fy = 0.0f, fz = 0.0f;

  // Branch-free body so the compiler vectorises it; the wing is flat, so n = z and t = y for every
  // triangle, and V = air - omega x c with c = (cx, s·cy, 0).
#pragma omp simd reduction(+ : fx, fy, fz)
  for (int i = 0; i < n; ++i) {
    const float px = cx[i];
    const float py = s * cy[i];
    const float vx = ax + oz * py;
    const float vy = ay - oz * px;
    const float vz = az - ox * py + oy * px;
    const float avy = std::fabs(vy);
    const float avz = std::fabs(vz);
    const float h2 = vx * vx + vy * vy;
    const float speed = std::sqrt(h2 + vz * vz);
    const float h = std::sqrt(h2);

    float cl, cd;
    if constexpr (kModel == LiftModel::paper) {
      const float a_deg = atan_quadrant1(avz, avy) * 57.29577951f;
      cl = paper_cl(a_deg);
      cd = paper_cd(a_deg);
    } else {
      const float r2 = avz * avz + avy * avy;
      const float inv_r2 = 1.0f / std::max(r2, 1e-30f);
      cl = 3.6f * avz * avy * inv_r2;           // 1.8 sin 2α
      cd = 1.9f * avz * avz * inv_r2 + 0.028f;  // 1.9 sin²α + 0.028
    }
    const float q = half_rho * area[i];
    // Drag: q |V|² C_d V̂ = q C_d |V| V.
    const float kd = q * cd * speed;
    // Lift: q |V|² C_l (n - (n·V̂)V̂)/|…| sgn(n·V), which reduces to
    // q C_l |V|/h (-|vz| vx, -|vz| vy, sgn(vz) h²) with h = |V - (V·n)n|. With V along n (h = 0)
    // its direction is undefined and C_l is near zero, so it is dropped.
    const float has_lift = h > 1e-6f ? 1.0f : 0.0f;
    const float kl = has_lift * q * cl * speed / std::max(h, 1e-6f);
    fx += kd * vx - kl * avz * vx;
    fy += kd * vy - kl * avz * vy;
    fz += kd * vz + kl * std::copysign(h2, vz);
  }
  return Vec3(fx, fy, fz);
}

}  // namespace

Vec3 wing_force(const WingMesh& wing, const WingMotion& m, LiftModel model, double rho) {
  return model == LiftModel::paper ? wing_force_kernel<LiftModel::paper>(wing, m, rho)
                                   : wing_force_kernel<LiftModel::dickinson>(wing, m, rho);
}

}  // namespace papilio::flight
