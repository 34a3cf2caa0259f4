#include "papilio/flight/target.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace papilio::flight {

double attraction_ramp(double d) {
  const double d2 = d * d;
  return d * (15.0 / 8.0 - d2 * (10.0 / 8.0 - d2 * (3.0 / 8.0)));
}

Vec3 preferred_acceleration(const Vec3& position, const Vec3& target, double force_n, double mass_kg, double range_m) {
  const Vec3 r = target - position;  // q - p: toward the target (the paper's p - q points away)
  const double dist = r.norm();
  // Beyond the sensory range there is no pull at all (the paper's prose, not its clamp).
  if (dist == 0.0 || dist > range_m) return Vec3::Zero();
  return (force_n / mass_kg) * attraction_ramp(dist / range_m) * (r / dist);
}

int stop_count(const PathParams& params) {
  if (params.mode == TargetMode::path) return static_cast<int>(spline_anchors(params.spline).size());
  return static_cast<int>(params.keypoints.size());
}

Path::Path(PathParams params) : params_(std::move(params)) {
  if (params_.mode == TargetMode::keypoints) {
    if (params_.keypoints.empty()) throw std::invalid_argument("a path needs at least one keypoint");
    if (params_.first_keypoint < 0 || params_.first_keypoint >= static_cast<int>(params_.keypoints.size()))
      throw std::invalid_argument("a path's first keypoint must be one of its keypoints");
    index_ = params_.first_keypoint;
    target_ = params_.keypoints[static_cast<std::size_t>(index_)];
    return;
  }
  if (!(params_.lookahead_m > 0.0) || !std::isfinite(params_.lookahead_m))
    throw std::invalid_argument("a path's look-ahead must be a positive distance");
  spline_.emplace(params_.spline);
  place_on_path();
}

void Path::start(const Vec3& position) {
  if (!spline_) return;
  progress_ = spline_->closest(position).s;
  laps_ = 0;
  place_on_path();
  arrivals_ = index_;  // anchors behind the start count as passed, so the first anchor ahead is an arrival
}

void Path::place_on_path() {
  const SampledSpline& c = *spline_;
  const double len = c.length();
  if (c.loop()) {
    laps_ = static_cast<long>(std::floor(progress_ / len));
    target_ = c.point_at(progress_ + params_.lookahead_m);
  } else {
    progress_ = std::min(progress_, len);
    target_ = c.point_at(std::min(progress_ + params_.lookahead_m, len));
  }
  // An open path's last anchor is its end: the index reaches it only when the path is finished, not
  // when the closest point does (a butterfly past the end, still out of the arrival radius).
  index_ = finished_  ? c.anchors() - 1
           : c.loop() ? c.segment_at(progress_)
                      : std::min(c.segment_at(progress_), c.anchors() - 2);
}

bool Path::update(const Vec3& position) {
  if (detour_) {
    if (!hold_ && (*detour_ - position).norm() <= params_.arrival_radius_m) detour_.reset();
    return false;
  }
  if (finished_) return false;
  if (spline_) {
    // Only up to the look-ahead past the last closest point: the target itself is always in reach of
    // the search, so flying to it moves the progress on, and a branch farther along is never taken.
    progress_ = std::max(progress_, spline_->closest_ahead(position, progress_, params_.lookahead_m).s);
    const double len = spline_->length();
    if (!spline_->loop() && progress_ + params_.lookahead_m >= len &&
        (spline_->point_at(len) - position).norm() <= params_.arrival_radius_m)
      finished_ = true;  // the end of an open path: stay on it
    place_on_path();
    const long passed = laps_ * spline_->anchors() + index_;
    if (passed == arrivals_) return false;
    arrivals_ = passed;
    return true;
  }
  if ((target() - position).norm() > params_.arrival_radius_m) return false;
  ++arrivals_;
  const int n = static_cast<int>(params_.keypoints.size());
  if (index_ + 1 < n) {
    ++index_;
  } else if (params_.loop && n > 1) {
    index_ = 0;
  } else {
    finished_ = true;  // a single flower, or the end of an open path: stay on it
  }
  target_ = params_.keypoints[static_cast<std::size_t>(index_)];
  return true;
}

}  // namespace papilio::flight
