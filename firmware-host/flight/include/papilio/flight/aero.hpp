#pragma once
// Quasi-steady aerodynamic force on wing triangles (docs/model.md §3, after Ellington 1984).
#include <Eigen/Core>

#include <array>
#include <optional>
#include <string_view>

#include "papilio/flight/units.hpp"
#include "papilio/flight/wing.hpp"

namespace papilio::flight {

/// Which coefficient fits to use.
enum class LiftModel {
  paper,      ///< the paper's polynomials in α (degrees), with docs/model.md's corrected C_l
  dickinson,  ///< C_l = 1.8 sin 2α, C_d = 1.9 sin²α + 0.028
};
std::optional<LiftModel> lift_model_from_name(std::string_view name);

struct Coefficients {
  double cl;
  double cd;
};

/// C_l and C_d at angle of attack α (radians, in [0, π/2]).
Coefficients coefficients(LiftModel model, double alpha_rad);

/// atan(y / x) for x, y >= 0, branch-free, within 2e-6 rad; (0, 0) gives 0.
float atan_first_quadrant(float y, float x);

/// Reference force on one flat triangle: V the air velocity relative to it, n its unit normal,
/// t the wing's unit span axis, area in m², rho in kg/m³. Drag along V, lift perpendicular to V in
/// the plane of V and n, on the side n·V points to. Plain and scalar: the kernel below is checked
/// against it.
Vec3 triangle_force(const Vec3& V, const Vec3& n, const Vec3& t, double area, LiftModel model, double rho);

/// The rigid motion of one wing, in the wing's own frame (see WingMesh).
struct WingMotion {
  Eigen::Vector3f air;     ///< wind minus the velocity of the wing root
  Eigen::Vector3f omega;   ///< angular velocity of the wing
  float span_sign = 1.0f;  ///< +1 for a left wing, -1 for its mirror image on the right
};

/// Sum of the triangle forces on one wing, in the wing's frame (N). Vectorised over triangles;
/// allocates nothing. On an x86-64 CPU with AVX2 the paper's model runs eight triangles at a time,
/// with the same bits as wing_force_portable() (docs/model.md §3).
Vec3 wing_force(const WingMesh& wing, const WingMotion& motion, LiftModel model, double rho);
/// wing_force on two wings of one mesh, a left wing and its mirror image: the same bits as two
/// calls, in less time (on AVX2 the mesh is read once and the two wings' sums run side by side).
std::array<Vec3, 2> wing_force_pair(const WingMesh& wing, const WingMotion& a, const WingMotion& b, LiftModel model,
                                    double rho);
/// The portable kernel, as the compiler vectorises it for the target's baseline: what wing_force
/// runs everywhere else, and the bits its wide kernel must give.
Vec3 wing_force_portable(const WingMesh& wing, const WingMotion& motion, LiftModel model, double rho);
/// True when wing_force runs the AVX2 kernel on this CPU.
bool wing_force_is_wide();

}  // namespace papilio::flight
