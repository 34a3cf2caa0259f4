#pragma once
// The whole flight model of docs/model.md: maneuvering angles, posed wings, forces, target attraction and
// a semi-implicit Euler integrator at a fixed step. Pure: no I/O, no clock, no threads.
#include <cstdint>
#include <memory>
#include <optional>

#include "papilio/flight/aero.hpp"
#include "papilio/flight/maneuver.hpp"
#include "papilio/flight/noise.hpp"
#include "papilio/flight/target.hpp"
#include "papilio/flight/wing.hpp"

namespace papilio::flight {

/// Every constant of the model, in SI units. Defaults are the tuned ones of docs/flight-tuning.md.
struct FlightParams {
  Species species = Species::monarch;
  double mass_kg = 0.0;       ///< 0: the species' mass
  double wing_area_m2 = 0.0;  ///< 0: the species' area (all four wings)
  int wing_triangles = 2096;  ///< over all four wings
  LiftModel lift_model = LiftModel::paper;
  double air_density_kgpm3 = 1.225;
  Vec3 gravity_mps2{0.0, 0.0, -9.81};
  Vec3 wind_mps{0.0, 0.0, 0.0};
  double dt_s = 0.001;

  std::uint64_t seed = 1;
  double vortex_gain_n = 1.0e-3;        ///< η (N)
  Vec3 vortex_scale_m{2.2, 2.2, 0.55};  ///< g, per axis (the paper's y-up shape, z up here)
  /// The field drifts through time, so no two laps meet the same eddies (docs/flight-tuning.md §3);
  /// 0: a frozen field.
  Vec3 vortex_scroll_per_s{0.05, 0.05, 0.05};

  double attraction_force_n = 0.03;  ///< F_att (N), about 7 body weights
  double sensory_range_m = 4.5;      ///< L
  /// Altitude hold: the butterfly adds to its vertical wish the integral of its height below the
  /// target, at this gain (1/s², 0: off), so it flies at its target's height instead of sagging
  /// below it by what its wings do not carry (docs/flight-tuning.md §2).
  double altitude_hold_gain = 4.0;
  double altitude_hold_max_mps2 = 6.0;  ///< ... never more than this either way
  /// Restlessness: the attraction's strength wanders by up to this share either way (smooth noise
  /// from the seed), so the cruise speed, and the flapping with it, changes over seconds (0: the
  /// paper's constant F_att).
  double attraction_wander = 0.4;
  double attraction_wander_period_s = 20.0;  ///< ... about this long from one swing to the next
  /// Glides (docs/flight-tuning.md §2, "Glides"): while it cruises, the butterfly now and then holds
  /// its wings at the rest pose and coasts, with only this share of its preferred acceleration (it
  /// steers, it does not pull). Glides begin at this mean rate (per second of eligible flight, 0:
  /// never), from the seed ...
  double glide_rate_per_s = 0.1;
  double glide_min_s = 1.0, glide_max_s = 2.5;  ///< ... last between these ...
  double glide_min_speed_mps = 1.5;             ///< ... begin only this fast ...
  double glide_end_speed_mps = 0.8;             ///< ... and end early this slow ...
  double glide_max_drop_m = 0.3;                ///< ... or this far below the target's height
  double glide_attraction_share = 0.6;

  double max_yaw_rate_dps = 360.0;  ///< heading turns toward the horizontal velocity up to this fast
  /// ... as a first-order approach with this time constant, saturating smoothly (tanh) at the
  /// rate limit instead of pinned to it: a turn eases in and out.
  double heading_time_constant_s = 0.08;
  double heading_min_speed_mps = 0.05;     ///< below this the heading holds
  std::optional<double> ground_z_m = 0.0;  ///< a floor the butterfly cannot pass, if set

  ManeuverParams maneuver{};
  PathParams path{{Vec3(0.0, 0.0, 1.5)}, 0.5, true};
  Vec3 start_position_m{0.0, 0.0, 1.5};
  Vec3 start_velocity_mps{0.0, 0.0, 0.0};
  double start_heading_deg = 0.0;

  /// The mass actually used (the species' when mass_kg is 0).
  double mass() const;
  /// The wing area actually used.
  double wing_area() const;
};

/// Forces of the last step, world frame.
struct ForceBreakdown {
  Vec3 aero_n{0, 0, 0};          ///< Σ over the four wings
  Vec3 vortex_n{0, 0, 0};        ///< F_vor
  Vec3 preferred_mps2{0, 0, 0};  ///< a_pre
  Vec3 flock_mps2{0, 0, 0};      ///< the flock's steering (docs/model.md §7); zero alone
};

/// Where a flock lets one butterfly's step take it (docs/model.md §7, the separation guarantee).
class StepConstraint {
 public:
  /// The displacement the butterfly at `from` makes instead of `wanted` (what the step's forces,
  /// and the floor, would move it by): `wanted` itself when nothing is in the way. Allocates nothing.
  virtual Vec3 limit(const Vec3& from, const Vec3& wanted) const = 0;
  virtual ~StepConstraint() = default;
};

/// What a flock adds to one butterfly's step: its steering and its constraint, both computed from
/// the flock's previous state.
struct FlockInput {
  Vec3 steering_mps2{0, 0, 0};                 ///< separation, alignment and cohesion, added to a_pre
  const StepConstraint* constraint = nullptr;  ///< null: nothing limits the step
};

/// The butterfly's state after a step.
struct FlightState {
  double t_s = 0.0;
  std::uint64_t step = 0;
  Vec3 position_m{0, 0, 0};
  Vec3 velocity_mps{0, 0, 0};
  double heading_rad = 0.0;
  double yaw_rate_radps = 0.0;
  double altitude_hold_mps2 = 0.0;  ///< the altitude hold's integral, added to a_pre's z
  AngleSet angles{};                ///< radians, unconstrained (what the virtual butterfly does)
  AngleSet rates{};                 ///< rad/s
  bool gliding = false;             ///< wings held, coasting (FlightParams' glide_*)
  double glide_left_s = 0.0;        ///< ... for at most this much longer
  std::uint64_t glides = 0;         ///< glides begun so far
};

class FlightModel {
 public:
  /// A butterfly alone, with a vortex field of its own from params.seed.
  explicit FlightModel(const FlightParams& params);
  /// A butterfly of a flock: it flies in the flock's `vortex` field (params.seed then seeds only its
  /// restlessness) and on the flock's `wings` (built once for every butterfly that shares them; they
  /// must be params' species, triangle count and area).
  FlightModel(const FlightParams& params, std::shared_ptr<const CurlNoise> vortex, std::shared_ptr<const Wings> wings);

  /// Advances the simulation by one fixed step dt_s. Allocates nothing.
  void step();
  /// The same step for a butterfly of a flock: `flock`'s steering joins a_pre, and its constraint
  /// limits where the step may take it; the velocity becomes what the limited step moved it by.
  /// A zero steering and an unlimited step fly bit for bit as step(). Allocates nothing.
  void step(const FlockInput& flock);

  /// Overrides the speed the angles follow (s in [0, 1], the seed report's slider); nullopt returns
  /// to the flight speed. The physics keeps running either way.
  void set_manual_speed(std::optional<double> speed_norm) { manual_speed_ = speed_norm; }
  /// Multiplies every flapping frequency (1: as the model says).
  void set_tempo(double tempo) { tempo_ = tempo; }
  /// The frequency multiplier in force.
  double tempo() const { return tempo_; }
  /// Sends it to `point` before its next keypoint or back to its path, or perches it there with
  /// `hold` (Path::divert).
  void divert(const Vec3& point, bool hold) { path_.divert(point, hold); }
  /// Ends a detour or perch: on along the path.
  void clear_divert() { path_.clear_divert(); }
  /// The manual speed in force, if any.
  std::optional<double> manual_speed() const { return manual_speed_; }

  const FlightState& state() const { return state_; }
  const ForceBreakdown& forces() const { return forces_; }
  const Maneuver& maneuver() const { return maneuver_; }
  const Path& path() const { return path_; }
  const Wings& wings() const { return *wings_; }
  /// The vortex field it flies in (its own, or its flock's).
  const CurlNoise& vortex() const { return *vortex_; }
  const FlightParams& params() const { return params_; }
  /// The normalised speed the angles followed on the last step.
  double speed_input() const { return speed_input_; }

 private:
  Vec3 aerodynamic_force(const Mat3& body, const Vec3& body_omega) const;
  /// Begins or ends a glide before this step (FlightParams' glide_*).
  void update_glide(double speed);
  void advance(const FlockInput* flock);

  FlightParams params_;
  double mass_;
  // Shared, never changed after construction: a flock builds one field and one set of wings for
  // all its butterflies, so they meet the same eddies and their meshes stay in cache.
  std::shared_ptr<const Wings> wings_;
  Maneuver maneuver_;
  std::shared_ptr<const CurlNoise> vortex_;
  ImprovedNoise restlessness_;
  Path path_;
  FlightState state_;
  ForceBreakdown forces_;
  std::optional<double> manual_speed_;
  double tempo_ = 1.0;
  double speed_input_ = 0.0;
  std::uint64_t glide_rng_;  // splitmix64 state, from the seed: when glides begin, and how long
};

/// Rotation about the body x, y or z axis by the right-hand rule.
Mat3 rot_x(double a);
Mat3 rot_y(double a);
Mat3 rot_z(double a);

}  // namespace papilio::flight
