#include "papilio/flight/noise.hpp"

#include <cmath>
#include <numeric>

namespace papilio::flight {

std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

namespace {

// The twelve cube-edge gradients of improved noise, padded to sixteen as in Perlin's reference.
constexpr double kGrad[16][3] = {{1, 1, 0},  {-1, 1, 0},  {1, -1, 0}, {-1, -1, 0}, {1, 0, 1},  {-1, 0, 1},
                                 {1, 0, -1}, {-1, 0, -1}, {0, 1, 1},  {0, -1, 1},  {0, 1, -1}, {0, -1, -1},
                                 {1, 1, 0},  {0, -1, 1},  {-1, 1, 0}, {0, -1, -1}};

double fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

// The trilinear blend of eight corner values c[i + 2j + 4k], written as the coefficients of
// k0 + k1 u + k2 v + k3 w + k4 uv + k5 vw + k6 wu + k7 uvw. Used for the corner values and, with the
// same weights, for the corner gradients.
template <typename T>
std::array<T, 8> trilinear(const T (&c)[8]) {
  return {c[0],
          c[1] - c[0],
          c[2] - c[0],
          c[4] - c[0],
          c[0] - c[1] - c[2] + c[3],
          c[0] - c[2] - c[4] + c[6],
          c[0] - c[1] - c[4] + c[5],
          -c[0] + c[1] + c[2] - c[3] + c[4] - c[5] - c[6] + c[7]};
}
double fade_slope(double t) { return 30.0 * t * t * (t * (t - 2.0) + 1.0); }

// Corner c = (i, j, k), i = bit 0, j = bit 1, k = bit 2, of the cell: its gradient gv dotted with
// the offset (x, y, z) from it. Every gradient has two components ±1 and one 0, so the three
// products are exact and at most two are not zero: their sum is the same in any order.
double corner_value(const double* gv, double x, double y, double z, int c) {
  return gv[0] * (x - (c & 1)) + gv[1] * (y - ((c >> 1) & 1)) + gv[2] * (z - ((c >> 2) & 1));
}

}  // namespace

ImprovedNoise::ImprovedNoise(std::uint64_t seed) {
  std::array<std::uint8_t, 256> p{};
  std::iota(p.begin(), p.end(), 0);
  // Fisher–Yates with our own generator: std::shuffle's sequence is not specified by the standard.
  std::uint64_t state = seed;
  for (int i = 255; i > 0; --i) {
    const int j = static_cast<int>(splitmix64(state) % static_cast<std::uint64_t>(i + 1));
    std::swap(p[i], p[j]);
  }
  for (int i = 0; i < 512; ++i) perm_[i] = p[i & 255];
}

void ImprovedNoise::corner_hashes(const Cell& cell, int (&h)[8]) const {
  const int X = cell.X, Y = cell.Y, Z = cell.Z;
  const int A = perm_[X] + Y, AA = perm_[A] + Z, AB = perm_[A + 1] + Z;
  const int B = perm_[X + 1] + Y, BA = perm_[B] + Z, BB = perm_[B + 1] + Z;
  h[0] = perm_[AA];
  h[1] = perm_[BA];
  h[2] = perm_[AB];
  h[3] = perm_[BB];
  h[4] = perm_[AA + 1];
  h[5] = perm_[BA + 1];
  h[6] = perm_[AB + 1];
  h[7] = perm_[BB + 1];
}

double ImprovedNoise::value(const Vec3& q) const {
  // value_and_gradient's value, without the gradient: the same corners and the same blend.
  const Cell cell = cell_of(q);
  int h[8];
  corner_hashes(cell, h);
  double n[8];
  for (int c = 0; c < 8; ++c) n[c] = corner_value(kGrad[h[c] & 15], cell.x, cell.y, cell.z, c);
  const auto [k0, k1, k2, k3, k4, k5, k6, k7] = trilinear(n);
  const double u = cell.u, v = cell.v, w = cell.w;
  return k0 + k1 * u + k2 * v + k3 * w + k4 * u * v + k5 * v * w + k6 * w * u + k7 * u * v * w;
}

ImprovedNoise::Cell ImprovedNoise::cell_of(const Vec3& q) {
  const double fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
  const double x = q.x() - fx, y = q.y() - fy, z = q.z() - fz;
  return {static_cast<int>(static_cast<long long>(fx) & 255),
          static_cast<int>(static_cast<long long>(fy) & 255),
          static_cast<int>(static_cast<long long>(fz) & 255),
          x,
          y,
          z,
          fade(x),
          fade(y),
          fade(z),
          fade_slope(x),
          fade_slope(y),
          fade_slope(z)};
}

double ImprovedNoise::value_and_gradient(const Vec3& q, Vec3& gradient) const {
  return value_and_gradient(cell_of(q), gradient);
}

double ImprovedNoise::value_and_gradient(const Cell& cell, Vec3& gradient) const {
  const double x = cell.x, y = cell.y, z = cell.z;
  const double u = cell.u, v = cell.v, w = cell.w;
  const double du = cell.du, dv = cell.dv, dw = cell.dw;

  int h[8];
  corner_hashes(cell, h);
  // Written per axis in plain doubles (each Eigen expression of a Vec3 here is the same
  // operations, one axis at a time, which is what keeps the bits): the compiler keeps them in
  // registers.
  double gx[8], gy[8], gz[8], n[8];
  for (int c = 0; c < 8; ++c) {
    const double* gv = kGrad[h[c] & 15];
    gx[c] = gv[0];
    gy[c] = gv[1];
    gz[c] = gv[2];
    n[c] = corner_value(gv, x, y, z, c);
  }
  // Trilinear blend written as a polynomial in (u, v, w), which makes the gradient exact.
  const auto [k0, k1, k2, k3, k4, k5, k6, k7] = trilinear(n);
  const double uv = u * v, vw = v * w, wu = w * u, uvw = u * v * w;
  const auto blend = [&](const double(&g)[8]) {
    const auto gk = trilinear(g);
    return gk[0] + u * gk[1] + v * gk[2] + w * gk[3] + uv * gk[4] + vw * gk[5] + wu * gk[6] + uvw * gk[7];
  };
  gradient =
      Vec3(blend(gx) + du * (k1 + k4 * v + k6 * w + k7 * v * w), blend(gy) + dv * (k2 + k5 * w + k4 * u + k7 * w * u),
           blend(gz) + dw * (k3 + k6 * u + k5 * v + k7 * u * v));
  return k0 + k1 * u + k2 * v + k3 * w + k4 * u * v + k5 * v * w + k6 * w * u + k7 * u * v * w;
}

namespace {
std::uint64_t field_seed(std::uint64_t seed, int i) {
  std::uint64_t s = seed * 3 + static_cast<std::uint64_t>(i) + 1;
  return splitmix64(s);
}
}  // namespace

CurlNoise::CurlNoise(std::uint64_t seed, const Vec3& scale, const Vec3& scroll)
    : fields_{ImprovedNoise(field_seed(seed, 0)), ImprovedNoise(field_seed(seed, 1)),
              ImprovedNoise(field_seed(seed, 2))},
      inv_scale_(scale.cwiseInverse()),
      scroll_(scroll) {}

Vec3 CurlNoise::curl(const Vec3& p, double t) const {
  const Vec3 q = p.cwiseProduct(inv_scale_) + scroll_ * t;
  const ImprovedNoise::Cell cell = ImprovedNoise::cell_of(q);  // the three fields share q
  Vec3 d[3];                                                   // d[i] = ∇ψ_i with respect to p
  for (int i = 0; i < 3; ++i) {
    fields_[i].value_and_gradient(cell, d[i]);
    d[i] = d[i].cwiseProduct(inv_scale_);
  }
  return Vec3(d[2].y() - d[1].z(), d[0].z() - d[2].x(), d[1].x() - d[0].y());
}

}  // namespace papilio::flight
