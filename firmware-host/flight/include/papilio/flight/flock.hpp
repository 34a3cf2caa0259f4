#pragma once
// A flock (docs/model.md §7): N FlightModels in one room, sharing its vortex field, gravity, air
// and floor, each with its own species, wings, seed, start and target, held together and apart by
// the three rules of Reynolds (1987), "Flocks, herds, and schools: a distributed behavioral
// model": separation, alignment and cohesion, as steering that joins each butterfly's a_pre, and a
// minimum distance that no step ever breaks; and places kept on shared paths. Pure: no I/O, no clock; a step allocates
// nothing and, on a WorkerPool, gives the same bits whatever the number of threads.
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "papilio/flight/model.hpp"

namespace papilio::flight {

class WorkerPool;

/// The flock's rules (docs/model.md §7 has where each comes from). Accelerations in m/s².
struct FlockingParams {
  /// No two thoraxes are ever closer than this (centre to centre): a monarch spans about 10 cm.
  double min_separation_m = 0.2;
  /// Separation: neighbours closer than this push the butterfly away, ...
  double separation_range_m = 0.6;
  /// ... each by up to this much, rising as (1 - (d - min) / (range - min))² to it at the minimum.
  double separation_mps2 = 40.0;
  /// Alignment and cohesion look this far (Reynolds' neighbourhood; 0: neither acts).
  double neighbour_range_m = 1.0;
  /// Alignment (velocity matching): the velocity difference to the neighbours' mean, times this (1/s).
  double alignment_per_s = 1.0;
  /// Cohesion (flock centering): the offset to the neighbours' centroid, times this (1/s²).
  double cohesion_per_s2 = 0.5;
  /// Together they never ask more than this: Reynolds' prioritised allocation, separation first,
  /// then a place on a path (below), then alignment, then cohesion, each taking what the ones
  /// before left.
  double max_steering_mps2 = 60.0;
  /// A step's displacement is never more than this speed times dt_s: what keeps every neighbour
  /// that could be met within the neighbour grid's reach (never met in flight; counted).
  double max_speed_mps = 20.0;
  /// Keeping a place on a shared path (PathPlace): the arc length behind (or ahead of) the place,
  /// times this (1/s²), along the path, ...
  double place_per_s2 = 20.0;
  /// ... but never more than this.
  double place_max_mps2 = 20.0;
};

/// A place on a path shared with another butterfly: `behind_m` of arc length behind `leader`'s
/// progress (negative: ahead of it), kept by steering along the path. Both fly path mode on the
/// same curve, or on offset copies of it (offset_path).
struct PathPlace {
  int leader = -1;  ///< -1: no place to keep
  double behind_m = 0.0;
};

/// Everything a flock is made of.
struct FlockParams {
  /// The room: its seed (of the vortex field), vortex_gain_n, vortex_scale_m, vortex_scroll_per_s,
  /// gravity_mps2, wind_mps, air_density_kgpm3, ground_z_m and dt_s are every butterfly's, whatever
  /// its own params say. Its other fields are unused.
  FlightParams room;
  /// One per butterfly (1 to Flock::kMaxButterflies): species, wings, mass, seed (its
  /// restlessness), maneuver, attraction, start and path.
  std::vector<FlightParams> butterflies;
  FlockingParams rules;
  /// Empty, or one per butterfly: the place each keeps on a shared path (docs/model.md §7).
  std::vector<PathPlace> places;
};

/// Which butterflies a reaction is for.
struct Addressee {
  enum class Kind { one, nearest, all };
  Kind kind = Kind::all;
  int index = 0;        ///< one: this butterfly
  Vec3 point{0, 0, 0};  ///< nearest: to this point (a PIR, a door) ...
  int count = 1;        ///< ... the nearest this many (all, when there are fewer)

  static Addressee one_of(int i) { return {Kind::one, i, Vec3::Zero(), 1}; }
  static Addressee nearest_to(const Vec3& p, int k) { return {Kind::nearest, 0, p, k}; }
  static Addressee everyone() { return {}; }
};

/// What the addressed butterflies do, through each model's own inputs (its manual speed and detour).
struct Reaction {
  enum class Kind {
    wake,  ///< flies on: its detour or perch dropped, its wings back to the flight speed
    rest,  ///< perches where it is, its wings slowing to still (the maneuver blends the change)
    flee,  ///< flies `distance_m` away from `from`, all of them the same way (below), and wakes
  };
  Kind kind = Kind::wake;
  Vec3 from{0, 0, 0};
  double distance_m = 1.5;
};

class Flock {
 public:
  /// The most butterflies a flock holds: the bound of its neighbour search (below).
  static constexpr int kMaxButterflies = 256;

  /// Builds every butterfly, one vortex field for all and one set of wings for each distinct
  /// species, triangle count and area. Throws std::invalid_argument for no butterflies or more
  /// than kMaxButterflies, rules that are not positive and ordered (min_separation_m <
  /// separation_range_m), two starts closer than min_separation_m, or places that are not one
  /// per butterfly, each with a leader of the flock other than itself, both in path mode.
  explicit Flock(const FlockParams& params);
  ~Flock();
  Flock(const Flock&) = delete;
  Flock& operator=(const Flock&) = delete;

  /// One step of dt_s for every butterfly, on the calling thread. Allocates nothing.
  void step();
  /// The same step, the butterflies shared out over `pool`'s threads in fixed shares: every
  /// butterfly's steering and constraint are computed from the state before the step (a double
  /// buffer), so the result is bit for bit step()'s whatever the thread count. Allocates nothing
  /// and takes no lock.
  void step(WorkerPool& pool);

  /// How many butterflies.
  int size() const { return static_cast<int>(models_.size()); }
  /// Butterfly i, to read, or to steer through its inputs (manual speed, tempo, detour).
  const FlightModel& butterfly(int i) const { return models_[static_cast<std::size_t>(i)]; }
  FlightModel& butterfly(int i) { return models_[static_cast<std::size_t>(i)]; }
  const FlockingParams& rules() const { return rules_; }
  /// Steps taken.
  std::uint64_t steps() const { return steps_; }
  /// Butterfly-steps whose displacement was cut to max_speed_mps (0 in any flight a butterfly flies).
  std::uint64_t speed_cuts() const;
  /// Butterfly-steps held back at the minimum distance from a neighbour.
  std::uint64_t contacts() const;
  /// The smallest distance between two butterflies now (infinity alone). O(N²): for tests and
  /// the summary, not the step.
  double closest_pair_m() const;

  /// The butterflies `who` names: one (an index out of range names none), the nearest `count` to a
  /// point (nearest first, ties by index), or all (by index). Allocates nothing; the span is valid
  /// until the next call.
  std::span<const int> select(const Addressee& who);
  /// Makes the addressed butterflies react (Reaction). A flock flees as one: every one of them
  /// flies `distance_m` horizontally along the same direction, from `from` to the centroid of
  /// those addressed, its height kept, so the group keeps its shape instead of scattering.
  /// Allocates nothing.
  void react(const Addressee& who, const Reaction& what);

 private:
  struct Scratch;
  class Constraint;

  void build_grid();
  void step_part(int part, int parts);
  void step_one(int i, Scratch& scratch);
  /// The steering that keeps butterfly i at its place on its leader's path.
  Vec3 place_steering(int i, const PathPlace& place) const;

  FlockingParams rules_;
  std::vector<FlightModel> models_;
  // The double buffer: positions and velocities before the step (read) and after it (written,
  // each butterfly its own slot). cur_ says which is "before".
  struct alignas(64) Kinematics {
    Vec3 position{0, 0, 0};
    Vec3 velocity{0, 0, 0};
    double progress_m = 0.0;  // along its path (path mode)
  };
  std::vector<PathPlace> places_;  // one per butterfly
  std::array<std::vector<Kinematics>, 2> kin_;
  int cur_ = 0;
  std::uint64_t steps_ = 0;

  // The neighbour grid: a spatial hash of cells cell_m wide (Teschner et al. 2003), built once a
  // step from the "before" buffer by a stable counting sort, so a butterfly's neighbours come in
  // the same order on every run. bucket_start_ has buckets + 1 entries; grid_x_, _y_, _z_ and
  // _index_ the butterflies by bucket, their positions and velocities (grid_vx_, _vy_, _vz_)
  // beside them (a query reads them in order); cell_ and bucket_ each butterfly's.
  using Cell = std::array<std::int64_t, 3>;
  double cell_m_ = 1.0;
  double reach_m_ = 0.0;  // the most a step may move a butterfly
  double close_m_ = 0.0;  // within this, a neighbour's direction is kept: separation and the constraint
  std::uint32_t bucket_mask_ = 0;
  std::vector<int> bucket_start_;
  std::vector<double> grid_x_, grid_y_, grid_z_, grid_vx_, grid_vy_, grid_vz_;
  std::vector<int> grid_index_;
  std::vector<Cell> cell_;
  std::vector<std::uint32_t> bucket_;
  // Per butterfly, each written only by its own step: speed cuts and contacts.
  std::vector<std::uint64_t> cuts_;
  std::vector<std::uint64_t> contacts_;

  std::vector<std::unique_ptr<Scratch>> scratch_;  // one per part of a run, up to WorkerPool::kMaxThreads
  std::vector<int> selected_;
  std::vector<std::pair<double, int>> by_distance_;
};

/// The same path moved by `offset` (a lane beside it): its keypoints, or its curve's points.
PathParams offset_path(PathParams path, const Vec3& offset);
/// Where a butterfly starts `arc_m` along a path-mode path (wrapped on a loop, clamped on an open
/// one), so butterflies on one curve fly it apart: Path::start() puts its progress there. Builds the
/// curve: call it before the loop.
Vec3 point_along(const PathParams& path, double arc_m);

}  // namespace papilio::flight
