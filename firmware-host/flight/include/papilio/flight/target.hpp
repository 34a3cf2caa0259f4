#pragma once
// Target attraction (docs/model.md §3): the preferred acceleration toward a point, and what the
// butterfly flies to: keypoints one after the other, or a point riding a user's spline path.
#include <optional>
#include <vector>

#include "papilio/flight/spline.hpp"
#include "papilio/flight/units.hpp"

namespace papilio::flight {

/// R(d) = 15/8 d - 10/8 d³ + 3/8 d⁵ for d in [0, 1]: 0 at the target, 1 with zero slope at d = 1.
double attraction_ramp(double d);

/// a_pre = (F_att / m) R(|r| / L) r / |r| with r = q - p, and zero beyond the sensory range L.
Vec3 preferred_acceleration(const Vec3& position, const Vec3& target, double force_n, double mass_kg, double range_m);

/// How the target is chosen.
enum class TargetMode {
  keypoints,  ///< one keypoint after another, each on arrival
  path,       ///< the point `lookahead_m` along a spline ahead of the closest point to the butterfly
};

/// A flower (one keypoint), a path of keypoints, or a spline path.
struct PathParams {
  std::vector<Vec3> keypoints;  ///< at least one (keypoint mode)
  double arrival_radius_m = 0.5;
  bool loop = true;  ///< keypoint mode's; path mode loops as spline.loop says
  TargetMode mode = TargetMode::keypoints;
  SplineSpec spline{};       ///< path mode: the curve
  double lookahead_m = 1.0;  ///< path mode: how far along the curve the target leads the closest point
  /// Keypoint mode: the keypoint flown to first (0 .. keypoints - 1), so butterflies of a flock can
  /// fly one loop a few keypoints apart (docs/model.md §7).
  int first_keypoint = 0;
};

/// How many stops the index counts: keypoints, or a spline's anchors (docs/config.md, `keypoint`).
int stop_count(const PathParams& params);

/// What the butterfly flies to. Keypoints: the current keypoint advances when the butterfly comes
/// within the arrival radius. Path: the target is lookahead_m along the curve past the closest
/// point, which is looked for only up to lookahead_m ahead of the last one, so progress never goes
/// back nor jumps to another branch that passes near (a figure-eight's crossing).
class Path {
 public:
  explicit Path(PathParams params);

  /// Path mode: puts the progress at the point of the whole curve closest to `position` (the start),
  /// so the first target is right. Keypoint mode: nothing.
  void start(const Vec3& position);
  /// The point the butterfly is flying to now: a detour's, or else the current keypoint or path target.
  const Vec3& target() const { return detour_ ? *detour_ : target_; }
  /// Keypoints: the current keypoint's index. Path: the anchor last passed (0 .. stop_count - 1).
  int index() const { return index_; }
  /// Checks for arrival at `position` (keypoints) or moves the progress on (path); returns true when
  /// it arrived at a keypoint or passed an anchor. Allocates nothing.
  bool update(const Vec3& position);
  /// Arrivals so far, over all keypoints (or anchors passed) and laps.
  long arrivals() const { return arrivals_; }
  /// True once the last keypoint of a non-looping path has been reached, or an open spline's end
  /// (the target there and the butterfly within the arrival radius of it).
  bool finished() const { return finished_; }
  const PathParams& params() const { return params_; }
  /// Path mode's curve, or null.
  const SampledSpline* spline() const { return spline_ ? &*spline_ : nullptr; }
  /// Path mode: arc length of the closest point, unwrapped (a loop's laps add its length each); 0 otherwise.
  double progress_m() const { return progress_; }
  /// Path mode: whole laps of a looped curve completed.
  long laps() const { return laps_; }

  /// Flies to `point` before the current keypoint, or before going on along the path, whose progress
  /// waits meanwhile (a visitor scared it away, or it perches): the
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
  /// Path mode: the target and index for the progress now.
  void place_on_path();

  PathParams params_;
  std::optional<SampledSpline> spline_;
  Vec3 target_{0, 0, 0};
  double progress_ = 0.0;
  long laps_ = 0;
  std::optional<Vec3> detour_;
  bool hold_ = false;
  int index_ = 0;
  long arrivals_ = 0;
  bool finished_ = false;
};

}  // namespace papilio::flight
