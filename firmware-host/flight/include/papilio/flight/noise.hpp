#pragma once
// Curl noise (Bridson et al. 2007) over Perlin's improved noise (2002), for the vortex force.
#include <array>
#include <cstdint>

#include "papilio/flight/units.hpp"

namespace papilio::flight {

/// Perlin's improved noise with its analytic gradient. The permutation comes from the seed.
class ImprovedNoise {
 public:
  explicit ImprovedNoise(std::uint64_t seed);

  /// Noise value at q (about [-1, 1]).
  double value(const Vec3& q) const;
  /// Noise value and its exact gradient at q.
  double value_and_gradient(const Vec3& q, Vec3& gradient) const;

  /// Where q falls in the lattice: what every field sampled at q shares.
  struct Cell {
    int X, Y, Z;                 // the lattice cell, wrapped to the permutation
    double x, y, z;              // the offset in it
    double u, v, w, du, dv, dw;  // the fade curve and its slope per axis
  };
  static Cell cell_of(const Vec3& q);
  /// value_and_gradient at the point `c` was made for (the same bits).
  double value_and_gradient(const Cell& c, Vec3& gradient) const;

 private:
  /// The permutation's hashes of the cell's eight corners, corner (i, j, k) at i + 2j + 4k.
  void corner_hashes(const Cell& c, int (&h)[8]) const;

  std::array<std::uint8_t, 512> perm_{};
};

/// The curl of three independent noise fields sampled at p / scale: divergence-free by construction.
class CurlNoise {
 public:
  /// `scale` is g of docs/model.md §3 (metres per noise unit, per axis); `scroll` moves the field through
  /// time in noise units per second (zero: a frozen field).
  CurlNoise(std::uint64_t seed, const Vec3& scale, const Vec3& scroll = Vec3::Zero());

  /// curl(N1, N2, N3) at position p (m) and time t (s), in 1/m.
  Vec3 curl(const Vec3& p, double t = 0.0) const;

 private:
  std::array<ImprovedNoise, 3> fields_;
  Vec3 inv_scale_;
  Vec3 scroll_;
};

/// A 64-bit mixing step (splitmix64): seeds everything random in the model, the same on every machine.
std::uint64_t splitmix64(std::uint64_t& state);

}  // namespace papilio::flight
