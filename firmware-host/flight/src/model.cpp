#include "papilio/flight/model.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::flight {

Mat3 rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 m;
  m << 1, 0, 0, 0, c, -s, 0, s, c;
  return m;
}
Mat3 rot_y(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 m;
  m << c, 0, s, 0, 1, 0, -s, 0, c;
  return m;
}
Mat3 rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 m;
  m << c, -s, 0, s, c, 0, 0, 0, 1;
  return m;
}

double FlightParams::mass() const { return mass_kg > 0.0 ? mass_kg : species_info(species).mass_kg; }
double FlightParams::wing_area() const {
  return wing_area_m2 > 0.0 ? wing_area_m2 : species_info(species).wing_area_m2;
}

FlightModel::FlightModel(const FlightParams& params)
    : FlightModel(params,
                  std::make_shared<const CurlNoise>(params.seed, params.vortex_scale_m, params.vortex_scroll_per_s),
                  std::make_shared<const Wings>(build_wings(params.species, params.wing_triangles,
                                                            params.wing_area()))) {}

FlightModel::FlightModel(const FlightParams& params, std::shared_ptr<const CurlNoise> vortex,
                         std::shared_ptr<const Wings> wings)
    : params_(params),
      mass_(params.mass()),
      wings_(std::move(wings)),
      maneuver_(params.maneuver),
      vortex_(std::move(vortex)),
      restlessness_(params.seed ^ 0x5265737465737321ULL),  // a field of its own, from the same seed
      path_(params.path),
      glide_rng_(params.seed ^ 0x476c696465732121ULL) {  // a stream of its own, from the same seed
  state_.position_m = params.start_position_m;
  path_.start(params.start_position_m);
  state_.velocity_mps = params.start_velocity_mps;
  state_.heading_rad = deg2rad(params.start_heading_deg);
  state_.angles = maneuver_.angles();
}

namespace {
// splitmix64 (Steele, Lea and Flood 2014): one 64-bit state, no allocation, the same on every
// platform; a uniform double in [0, 1).
double next_uniform(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

// std::remainder(x, kTwoPi): x wrapped to [-π, π]. A heading and its error come within a turn of
// that range, where the answer is x itself or x ∓ 2π, exactly (a remainder is always
// representable, so the one subtraction does not round); anything else takes the library's
// general path. The same bits as std::remainder, without its cost on every step.
double wrap_angle(double x) {
  const double a = std::abs(x);
  if (a <= kPi) return x;  // x / 2π in [-1/2, 1/2]: the quotient rounds to 0 (a tie to the even 0)
  // Under 3π it rounds to ±1: ±(|x| - 2π), whose zero keeps x's sign as the library's does.
  if (a < 9.0) return x > 0.0 ? a - kTwoPi : -(a - kTwoPi);
  return std::remainder(x, kTwoPi);
}

// The rotation of a left wing relative to the body, and its angular velocity (body frame):
// sweep ψ about z, then flap γ about x, then feather ζ about the span (y).
struct WingPose {
  Mat3 rotation;
  Vec3 omega;
};
// rz = rot_z(ψ), rx = rot_x(γ), ry = rot_y(ζ): passed in, so the fore- and hind-wings share one
// rot_x(γ) and the hind-wing's ψ = ζ = 0 cost no trigonometry (the same matrices, so the same bits).
WingPose left_wing_pose(const Mat3& rz, const Mat3& rx, const Mat3& ry, double psi_dot, double gamma_dot,
                        double zeta_dot) {
  const Mat3 rzx = rz * rx;
  return {rzx * ry, psi_dot * Vec3::UnitZ() + gamma_dot * (rz * Vec3::UnitX()) + zeta_dot * (rzx * Vec3::UnitY())};
}
}  // namespace

Vec3 FlightModel::aerodynamic_force(const Mat3& body, const Vec3& body_omega) const {
  const AngleSet& a = state_.angles;
  const AngleSet& r = state_.rates;
  // Fore-wings have flap, feather and sweep; hind-wings flap only (docs/model.md §2).
  const double psi = a[Angle::psi], gamma = a[Angle::gamma], zeta = a[Angle::zeta];
  const double dpsi = r[Angle::psi], dgamma = r[Angle::gamma], dzeta = r[Angle::zeta];
  static const Mat3 kRz0 = rot_z(0.0), kRy0 = rot_y(0.0);
  const Mat3 rx = rot_x(gamma);
  const WingPose fore_l = left_wing_pose(rot_z(psi), rx, rot_y(zeta), dpsi, dgamma, dzeta);
  const WingPose hind_l = left_wing_pose(kRz0, rx, kRy0, 0.0, dgamma, 0.0);
  // The right side is the mirror image through the body's x-z plane: M R M, with ω an axial vector.
  const Mat3 mirror = Eigen::Vector3d(1.0, -1.0, 1.0).asDiagonal();
  const WingPose fore_r{mirror * fore_l.rotation * mirror, -(mirror * fore_l.omega)};
  const WingPose hind_r{mirror * hind_l.rotation * mirror, -(mirror * hind_l.omega)};

  // Each wing and its mirror image share a mesh, and their forces are computed in one pass over it.
  struct Side {
    const WingPose* pose;
    Vec3 root;
    float sign;
  };
  struct Pair {
    const WingMesh* mesh;
    Side side[2];
  };
  const Wings& w = *wings_;
  const Pair pairs[2] = {
      {&w.fore, {{&fore_l, w.fore_root, 1.0f}, {&fore_r, mirror * w.fore_root, -1.0f}}},
      {&w.hind, {{&hind_l, w.hind_root, 1.0f}, {&hind_r, mirror * w.hind_root, -1.0f}}},
  };
  Vec3 total = Vec3::Zero();
  for (const Pair& pair : pairs) {
    Mat3 world_from_wing[2];
    WingMotion motion[2];
    for (int k = 0; k < 2; ++k) {
      const Side& it = pair.side[k];
      world_from_wing[k] = body * it.pose->rotation;
      const Vec3 root_world = body * it.root;
      const Vec3 root_velocity = state_.velocity_mps + body_omega.cross(root_world);
      const Vec3 omega_world = body_omega + body * it.pose->omega;
      motion[k].air = (world_from_wing[k].transpose() * (params_.wind_mps - root_velocity)).cast<float>();
      motion[k].omega = (world_from_wing[k].transpose() * omega_world).cast<float>();
      motion[k].span_sign = it.sign;
    }
    const std::array<Vec3, 2> f =
        wing_force_pair(*pair.mesh, motion[0], motion[1], params_.lift_model, params_.air_density_kgpm3);
    // Left, then right: the order the four wings have always been summed in.
    total += world_from_wing[0] * f[0];
    total += world_from_wing[1] * f[1];
  }
  return total;
}

void FlightModel::update_glide(double speed) {
  const double dt = params_.dt_s;
  if (state_.gliding) {
    state_.glide_left_s -= dt;
    const bool dropped = path_.target().z() - state_.position_m.z() > params_.glide_max_drop_m;
    if (state_.glide_left_s <= 0.0 || speed < params_.glide_end_speed_mps || dropped || manual_speed_) {
      state_.gliding = false;
      state_.glide_left_s = 0.0;
    }
  } else if (params_.glide_rate_per_s > 0.0 && !manual_speed_ && speed >= params_.glide_min_speed_mps &&
             path_.target().z() - state_.position_m.z() < 0.5 * params_.glide_max_drop_m) {
    // One draw a step: a Poisson process at glide_rate_per_s while the butterfly may glide. A
    // manual speed is the artist's: the wings then never stop.
    if (next_uniform(glide_rng_) < params_.glide_rate_per_s * dt) {
      state_.gliding = true;
      ++state_.glides;
      state_.glide_left_s =
          params_.glide_min_s + (params_.glide_max_s - params_.glide_min_s) * next_uniform(glide_rng_);
    }
  }
  maneuver_.set_gliding(state_.gliding);
}

void FlightModel::step() { advance(nullptr); }
void FlightModel::step(const FlockInput& flock) { advance(&flock); }

void FlightModel::advance(const FlockInput* flock) {
  const double dt = params_.dt_s;
  const double speed = state_.velocity_mps.norm();
  speed_input_ = manual_speed_ ? std::clamp(*manual_speed_, 0.0, 1.0) : speed / params_.maneuver.u_max_mps;
  update_glide(speed);
  maneuver_.step(dt, speed_input_, tempo_);
  state_.angles = maneuver_.angles();
  state_.rates = maneuver_.rates();

  // Body: heading about world z, then thorax pitch β about the body y axis.
  const double beta = state_.angles[Angle::beta];
  const Mat3 yaw = rot_z(state_.heading_rad);
  const Mat3 body = yaw * rot_y(beta);
  const Vec3 body_omega = state_.yaw_rate_radps * Vec3::UnitZ() + state_.rates[Angle::beta] * (yaw * Vec3::UnitY());

  forces_.aero_n = aerodynamic_force(body, body_omega);
  forces_.vortex_n = params_.vortex_gain_n * vortex_->curl(state_.position_m, state_.t_s);
  // Noise along one line, off the lattice's integer points (where it is zero): a smooth swing.
  const double wander =
      params_.attraction_wander > 0.0
          ? 1.0 + params_.attraction_wander *
                      std::clamp(restlessness_.value(Vec3(state_.t_s / params_.attraction_wander_period_s, 0.5, 0.5)) *
                                     2.0,
                                 -1.0, 1.0)
          : 1.0;
  forces_.preferred_mps2 = preferred_acceleration(state_.position_m, path_.target(),
                                                  params_.attraction_force_n * wander, mass_, params_.sensory_range_m);
  // A gliding butterfly steers but does not pull: its wish is a share of what it was, and its
  // altitude hold waits (its integral would wind up through the glide's descent).
  if (state_.gliding) forces_.preferred_mps2 *= params_.glide_attraction_share;
  if (!state_.gliding && params_.altitude_hold_gain > 0.0 && params_.attraction_force_n > 0.0 &&
      (path_.target() - state_.position_m).norm() < params_.sensory_range_m) {
    const double below_m = path_.target().z() - state_.position_m.z();
    state_.altitude_hold_mps2 = std::clamp(state_.altitude_hold_mps2 + params_.altitude_hold_gain * below_m * dt,
                                           -params_.altitude_hold_max_mps2, params_.altitude_hold_max_mps2);
    forces_.preferred_mps2.z() += state_.altitude_hold_mps2;
  }

  // The paper writes (ΣF + F_vor + g)/m; g is an acceleration, so it is added after the division.
  const Vec3 a_loc = (forces_.aero_n + forces_.vortex_n) / mass_ + params_.gravity_mps2;
  Vec3 a = a_loc + forces_.preferred_mps2;
  if (flock) {
    forces_.flock_mps2 = flock->steering_mps2;
    // Only a steering that is there is added: adding a zero would turn a -0 into +0, and a lone
    // butterfly of a flock must fly bit for bit as one alone.
    if (flock->steering_mps2 != Vec3::Zero()) a += flock->steering_mps2;
  }
  const Vec3 from = state_.position_m;
  state_.velocity_mps += a * dt;
  state_.position_m += state_.velocity_mps * dt;
  if (params_.ground_z_m && state_.position_m.z() < *params_.ground_z_m) {
    state_.position_m.z() = *params_.ground_z_m;
    state_.velocity_mps.z() = std::max(state_.velocity_mps.z(), 0.0);
  }
  if (flock && flock->constraint) {
    const Vec3 wanted = state_.position_m - from;
    const Vec3 allowed = flock->constraint->limit(from, wanted);
    if (allowed != wanted) {
      // Held back (by a neighbour, in practice): it moves only as far as allowed, and its velocity
      // is what moved it, so the next step starts from a consistent state.
      state_.position_m = from + allowed;
      state_.velocity_mps = allowed / dt;
    }
  }

  // Heading turns toward the horizontal velocity, rate-limited; translation never depends on it
  // except through the wing pose.
  const double vx = state_.velocity_mps.x(), vy = state_.velocity_mps.y();
  state_.yaw_rate_radps = 0.0;
  if (std::hypot(vx, vy) > params_.heading_min_speed_mps) {
    const double error = wrap_angle(std::atan2(vy, vx) - state_.heading_rad);
    const double max_rate = deg2rad(params_.max_yaw_rate_dps);
    // error / τ for small errors, tending to the limit for large ones, with no corner between.
    const double tau = std::max(params_.heading_time_constant_s, dt);
    state_.yaw_rate_radps = max_rate > 0.0 ? max_rate * std::tanh(error / (tau * max_rate)) : 0.0;
    state_.heading_rad = wrap_angle(state_.heading_rad + state_.yaw_rate_radps * dt);
  }

  path_.update(state_.position_m);
  state_.t_s = static_cast<double>(++state_.step) * dt;
}

}  // namespace papilio::flight
