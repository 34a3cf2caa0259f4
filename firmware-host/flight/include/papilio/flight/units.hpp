#pragma once
// Small shared vocabulary of the flight model: vector type and unit conversions.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <numbers>

namespace papilio::flight {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// Degrees to radians; config and traces speak degrees, the model radians.
constexpr double deg2rad(double deg) { return deg * (kPi / 180.0); }
/// Radians to degrees.
constexpr double rad2deg(double rad) { return rad * (180.0 / kPi); }

}  // namespace papilio::flight
