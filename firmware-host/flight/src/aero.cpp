#include "papilio/flight/aero.hpp"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

// One wing's motion, as the kernels read it.
struct Motion {
  float ax, ay, az, ox, oy, oz, s, half_rho;
};

// The force on triangle i: (tx, ty, tz). Branch-free so the compiler vectorises it; the wing is
// flat, so n = z and t = y for every triangle, and V = air - omega x c with c = (cx, s·cy, 0).
template <LiftModel kModel>
inline void triangle_terms(const float* __restrict cx, const float* __restrict cy, const float* __restrict area, int i,
                           const Motion& m, float& tx, float& ty, float& tz) {
  const float px = cx[i];
  const float py = m.s * cy[i];
  const float vx = m.ax + m.oz * py;
  const float vy = m.ay - m.oz * px;
  const float vz = m.az - m.ox * py + m.oy * px;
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
  const float q = m.half_rho * area[i];
  // Drag: q |V|² C_d V̂ = q C_d |V| V.
  const float kd = q * cd * speed;
  // Lift: q |V|² C_l (n - (n·V̂)V̂)/|…| sgn(n·V), which reduces to
  // q C_l |V|/h (-|vz| vx, -|vz| vy, sgn(vz) h²) with h = |V - (V·n)n|. With V along n (h = 0)
  // its direction is undefined and C_l is near zero, so it is dropped.
  const float has_lift = h > 1e-6f ? 1.0f : 0.0f;
  const float kl = has_lift * q * cl * speed / std::max(h, 1e-6f);
  tx = kd * vx - kl * avz * vx;
  ty = kd * vy - kl * avz * vy;
  tz = kd * vz + kl * std::copysign(h2, vz);
}

// The sum is written out, not left to the vectoriser, so it is the same at every optimisation
// level, on every target and in the AVX2 kernel below: four lane sums, lane j taking triangles
// j, j + 4, j + 8, ... in turn; the triangles after the last whole four one by one into lane 0; the
// result 0 + lane 0 + lane 1 + lane 2 + lane 3, in that order. (It is the order GCC 12 gave the
// earlier `omp simd reduction` loop for SSE2, so the traces flown before are flown again bit for
// bit.) Each group of four is one vector step of the compiler's.
template <LiftModel kModel>
Vec3 wing_force_kernel(const WingMesh& wing, const WingMotion& wm, double rho) {
  const float* __restrict cx = wing.cx.data();
  const float* __restrict cy = wing.cy.data();
  const float* __restrict area = wing.area.data();
  const int n = static_cast<int>(wing.cx.size());
  const Motion m{wm.air.x(),   wm.air.y(),   wm.air.z(),   wm.omega.x(),
                 wm.omega.y(), wm.omega.z(), wm.span_sign, static_cast<float>(0.5 * rho)};
  alignas(16) float lx[4] = {}, ly[4] = {}, lz[4] = {};
  int i = 0;
  for (; i + 4 <= n; i += 4) {
#pragma omp simd
    for (int j = 0; j < 4; ++j) {
      float tx, ty, tz;
      triangle_terms<kModel>(cx, cy, area, i + j, m, tx, ty, tz);
      lx[j] += tx;
      ly[j] += ty;
      lz[j] += tz;
    }
  }
  for (; i < n; ++i) {
    float tx, ty, tz;
    triangle_terms<kModel>(cx, cy, area, i, m, tx, ty, tz);
    lx[0] += tx;
    ly[0] += ty;
    lz[0] += tz;
  }
  return Vec3((((0.0f + lx[0]) + lx[1]) + lx[2]) + lx[3], (((0.0f + ly[0]) + ly[1]) + ly[2]) + ly[3],
              (((0.0f + lz[0]) + lz[1]) + lz[2]) + lz[3]);
}

#if defined(__x86_64__)
#define PAPILIO_WIDE_AERO 1
// The paper's kernel eight triangles at a time on AVX2, bit for bit the portable kernel: the same
// operations on every triangle in the order triangle_terms writes them (no FMA: AVX2 alone does
// not enable it, and ISO mode contracts nothing), summed the same way, each block of eight adding
// its low four to the lane sums and then its high four, which is the portable kernel's sequence
// of additions per lane. AeroKernel.TheWideKernelGivesThePortableBits holds the two together.
struct Block {
  __m256 x, y, z;
};

struct WideMotion {
  __m256 ax, ay, az, ox, oy, oz, s, half_rho;
};

// Eight triangles: their centroids' x and y and their areas.
struct Triangles {
  __m256 cx, cy, area;
};

__attribute__((target("avx2"))) inline Block paper_block(const Triangles& t, const WideMotion& m) {
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256 sign_mask = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(0x80000000u)));
  const __m256 px = t.cx;
  const __m256 py = _mm256_mul_ps(m.s, t.cy);
  const __m256 vx = _mm256_add_ps(m.ax, _mm256_mul_ps(m.oz, py));
  const __m256 vy = _mm256_sub_ps(m.ay, _mm256_mul_ps(m.oz, px));
  const __m256 vz = _mm256_add_ps(_mm256_sub_ps(m.az, _mm256_mul_ps(m.ox, py)), _mm256_mul_ps(m.oy, px));
  const __m256 avy = _mm256_and_ps(vy, abs_mask);
  const __m256 avz = _mm256_and_ps(vz, abs_mask);
  const __m256 h2 = _mm256_add_ps(_mm256_mul_ps(vx, vx), _mm256_mul_ps(vy, vy));
  const __m256 speed = _mm256_sqrt_ps(_mm256_add_ps(h2, _mm256_mul_ps(vz, vz)));
  const __m256 h = _mm256_sqrt_ps(h2);

  // atan_quadrant1(avz, avy); both are |…|, so max and min agree with std::max and std::min.
  const __m256 hi = _mm256_max_ps(avy, avz);
  const __m256 lo = _mm256_min_ps(avy, avz);
  const __m256 r = _mm256_div_ps(lo, _mm256_max_ps(hi, _mm256_set1_ps(1e-30f)));
  const __m256 r2 = _mm256_mul_ps(r, r);
  __m256 poly = _mm256_add_ps(_mm256_set1_ps(kAtan[4]), _mm256_mul_ps(r2, _mm256_set1_ps(kAtan[5])));
  poly = _mm256_add_ps(_mm256_set1_ps(kAtan[3]), _mm256_mul_ps(r2, poly));
  poly = _mm256_add_ps(_mm256_set1_ps(kAtan[2]), _mm256_mul_ps(r2, poly));
  poly = _mm256_add_ps(_mm256_set1_ps(kAtan[1]), _mm256_mul_ps(r2, poly));
  poly = _mm256_add_ps(_mm256_set1_ps(kAtan[0]), _mm256_mul_ps(r2, poly));
  const __m256 p = _mm256_mul_ps(r, poly);
  const __m256 steep = _mm256_cmp_ps(avz, avy, _CMP_GT_OQ);
  const __m256 atan = _mm256_blendv_ps(p, _mm256_sub_ps(_mm256_set1_ps(1.5707963f), p), steep);
  const __m256 a = _mm256_mul_ps(atan, _mm256_set1_ps(57.29577951f));

  const __m256 cl = _mm256_add_ps(
      _mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(float(kCl2)), a), _mm256_set1_ps(float(kCl1))), a),
      _mm256_set1_ps(float(kCl0)));
  __m256 cd = _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(float(kCd3)), a), _mm256_set1_ps(float(kCd2)));
  cd = _mm256_add_ps(_mm256_mul_ps(cd, a), _mm256_set1_ps(float(kCd1)));
  cd = _mm256_add_ps(_mm256_mul_ps(cd, a), _mm256_set1_ps(float(kCd0)));

  const __m256 q = _mm256_mul_ps(m.half_rho, t.area);
  const __m256 kd = _mm256_mul_ps(_mm256_mul_ps(q, cd), speed);
  const __m256 has_lift = _mm256_and_ps(_mm256_cmp_ps(h, _mm256_set1_ps(1e-6f), _CMP_GT_OQ), _mm256_set1_ps(1.0f));
  const __m256 kl = _mm256_div_ps(_mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(has_lift, q), cl), speed),
                                  _mm256_max_ps(h, _mm256_set1_ps(1e-6f)));
  const __m256 kl_avz = _mm256_mul_ps(kl, avz);
  const __m256 signed_h2 = _mm256_or_ps(_mm256_and_ps(h2, abs_mask), _mm256_and_ps(vz, sign_mask));
  return {_mm256_sub_ps(_mm256_mul_ps(kd, vx), _mm256_mul_ps(kl_avz, vx)),
          _mm256_sub_ps(_mm256_mul_ps(kd, vy), _mm256_mul_ps(kl_avz, vy)),
          _mm256_add_ps(_mm256_mul_ps(kd, vz), _mm256_mul_ps(kl, signed_h2))};
}

// The four partial sums of each component.
struct Sums {
  __m128 x, y, z;
};
__attribute__((target("avx2"))) inline void add_low(Sums& s, const Block& b) {
  s.x = _mm_add_ps(s.x, _mm256_castps256_ps128(b.x));
  s.y = _mm_add_ps(s.y, _mm256_castps256_ps128(b.y));
  s.z = _mm_add_ps(s.z, _mm256_castps256_ps128(b.z));
}
__attribute__((target("avx2"))) inline void add_high(Sums& s, const Block& b) {
  s.x = _mm_add_ps(s.x, _mm256_extractf128_ps(b.x, 1));
  s.y = _mm_add_ps(s.y, _mm256_extractf128_ps(b.y, 1));
  s.z = _mm_add_ps(s.z, _mm256_extractf128_ps(b.z, 1));
}

__attribute__((target("avx2"))) WideMotion wide_motion(const WingMotion& m, double rho) {
  return {_mm256_set1_ps(m.air.x()),   _mm256_set1_ps(m.air.y()),
          _mm256_set1_ps(m.air.z()),   _mm256_set1_ps(m.omega.x()),
          _mm256_set1_ps(m.omega.y()), _mm256_set1_ps(m.omega.z()),
          _mm256_set1_ps(m.span_sign), _mm256_set1_ps(static_cast<float>(0.5 * rho))};
}

// The paper's kernel on kWings wings of one mesh at once (a left wing and its mirror image): each
// block of triangles is loaded once, and the wings' chains of operations, independent of each
// other, run interleaved (one wing's is mostly latency: two square roots and two divisions a
// block). Every wing gets exactly the operations, and the additions, that it would get alone.
template <int kWings>
__attribute__((target("avx2"))) void wing_forces_paper_avx2(const WingMesh& wing,
                                                            const WingMotion* const (&motion)[kWings], double rho,
                                                            Vec3 (&out)[kWings]) {
  WideMotion w[kWings];
  Sums sums[kWings];
  for (int k = 0; k < kWings; ++k) {
    w[k] = wide_motion(*motion[k], rho);
    sums[k] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
  }
  const float* cx = wing.cx.data();
  const float* cy = wing.cy.data();
  const float* area = wing.area.data();
  const int n = static_cast<int>(wing.cx.size());
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const Triangles t{_mm256_loadu_ps(cx + i), _mm256_loadu_ps(cy + i), _mm256_loadu_ps(area + i)};
    for (int k = 0; k < kWings; ++k) {
      const Block b = paper_block(t, w[k]);
      add_low(sums[k], b);
      add_high(sums[k], b);
    }
  }
  const int rest = n - i;
  alignas(32) float tail[kWings][3][8];
  if (rest > 0) {
    // The last few, a block padded with zeros: a masked load reads only the real ones (a block
    // copied to the stack one float at a time and loaded back at once would stall on the stores),
    // and only the real ones are added.
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(rest), lane);
    const Triangles t{_mm256_maskload_ps(cx + i, mask), _mm256_maskload_ps(cy + i, mask),
                      _mm256_maskload_ps(area + i, mask)};
    for (int k = 0; k < kWings; ++k) {
      const Block b = paper_block(t, w[k]);
      if (rest >= 4) add_low(sums[k], b);
      _mm256_store_ps(tail[k][0], b.x);
      _mm256_store_ps(tail[k][1], b.y);
      _mm256_store_ps(tail[k][2], b.z);
    }
  }
  for (int k = 0; k < kWings; ++k) {
    alignas(32) float lanes[3][4];
    _mm_store_ps(lanes[0], sums[k].x);
    _mm_store_ps(lanes[1], sums[k].y);
    _mm_store_ps(lanes[2], sums[k].z);
    for (int t = rest >= 4 ? 4 : 0; t < rest; ++t)
      for (int c = 0; c < 3; ++c) lanes[c][0] = tail[k][c][t] + lanes[c][0];
    float f[3];
    for (int c = 0; c < 3; ++c) f[c] = (((0.0f + lanes[c][0]) + lanes[c][1]) + lanes[c][2]) + lanes[c][3];
    out[k] = Vec3(f[0], f[1], f[2]);
  }
}

bool cpu_has_avx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
#endif

}  // namespace

Vec3 wing_force_portable(const WingMesh& wing, const WingMotion& m, LiftModel model, double rho) {
  return model == LiftModel::paper ? wing_force_kernel<LiftModel::paper>(wing, m, rho)
                                   : wing_force_kernel<LiftModel::dickinson>(wing, m, rho);
}

bool wing_force_is_wide() {
#ifdef PAPILIO_WIDE_AERO
  return cpu_has_avx2();
#else
  return false;
#endif
}

Vec3 wing_force(const WingMesh& wing, const WingMotion& m, LiftModel model, double rho) {
#ifdef PAPILIO_WIDE_AERO
  if (model == LiftModel::paper && cpu_has_avx2()) {
    const WingMotion* const motion[1] = {&m};
    Vec3 f[1];
    wing_forces_paper_avx2<1>(wing, motion, rho, f);
    return f[0];
  }
#endif
  return wing_force_portable(wing, m, model, rho);
}

std::array<Vec3, 2> wing_force_pair(const WingMesh& wing, const WingMotion& a, const WingMotion& b, LiftModel model,
                                    double rho) {
#ifdef PAPILIO_WIDE_AERO
  if (model == LiftModel::paper && cpu_has_avx2()) {
    const WingMotion* const motion[2] = {&a, &b};
    Vec3 f[2];
    wing_forces_paper_avx2<2>(wing, motion, rho, f);
    return {f[0], f[1]};
  }
#endif
  return {wing_force_portable(wing, a, model, rho), wing_force_portable(wing, b, model, rho)};
}

}  // namespace papilio::flight
