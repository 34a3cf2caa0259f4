#include "papilio/flight/target.hpp"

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

Path::Path(PathParams params) : params_(std::move(params)) {
  if (params_.keypoints.empty()) throw std::invalid_argument("a path needs at least one keypoint");
}

bool Path::update(const Vec3& position) {
  if (detour_) {
    if (!hold_ && (*detour_ - position).norm() <= params_.arrival_radius_m) detour_.reset();
    return false;
  }
  if (finished_) return false;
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
  return true;
}

}  // namespace papilio::flight
