#pragma once
// Target attraction (docs/model.md §3): the preferred acceleration toward a point, and keypoint paths.
#include <optional>
#include <vector>

#include "papilio/flight/units.hpp"

namespace papilio::flight {

/// R(d) = 15/8 d - 10/8 d³ + 3/8 d⁵ for d in [0, 1]: 0 at the target, 1 with zero slope at d = 1.
double attraction_ramp(double d);

/// a_pre = (F_att / m) R(|r| / L) r / |r| with r = q - p, and zero beyond the sensory range L.
Vec3 preferred_acceleration(const Vec3& position, const Vec3& target, double force_n, double mass_kg, double range_m);

/// A flower (one keypoint) or a path of keypoints.
struct PathParams {
  std::vector<Vec3> keypoints;  ///< at least one
  double arrival_radius_m = 0.5;
  bool loop = true;
};

/// Follows a path: the current keypoint advances when the butterfly comes within the arrival radius.
class Path {
 public:
  explicit Path(PathParams params);

  /// The point the butterfly is flying to now: a detour's, or else the current keypoint.
  const Vec3& target() const { return detour_ ? *detour_ : params_.keypoints[index_]; }
  /// Its index in the path.
  int index() const { return index_; }
  /// Checks for arrival at `position`; advances and returns true when it arrived.
  bool update(const Vec3& position);
  /// Arrivals so far, over all keypoints and laps.
  long arrivals() const { return arrivals_; }
  /// True once the last keypoint of a non-looping path has been reached.
  bool finished() const { return finished_; }
  const PathParams& params() const { return params_; }

  /// Flies to `point` before the current keypoint (a visitor scared it away, or it perches): the
  /// detour ends on arrival, or with `hold` it stays there until clear_divert(). Reaching a detour
  /// is not a keypoint arrival.
  void divert(const Vec3& point, bool hold) {
    detour_ = point;
    hold_ = hold;
  }
  /// Drops the detour: on to the current keypoint.
  void clear_divert() { detour_.reset(); }
  /// True while a detour or perch is set.
  bool diverted() const { return detour_.has_value(); }

 private:
  PathParams params_;
  std::optional<Vec3> detour_;
  bool hold_ = false;
  int index_ = 0;
  long arrivals_ = 0;
  bool finished_ = false;
};

}  // namespace papilio::flight
