#pragma once
// The joint map (one maneuvering angle onto one servo channel) and calibration (degrees to pulse).
#include <optional>
#include <string>
#include <vector>

#include "papilio/flight/maneuver.hpp"

namespace papilio::control {

/// One joint of the sculpture, as [[joint]] in the config describes it.
struct JointSpec {
  /// Unique in the config. In a flock, "<butterfly>.<local_name>" ("b01.left_fore_flap").
  std::string name;
  std::string local_name;  ///< in a flock, its name within its butterfly; empty otherwise
  int butterfly = 0;       ///< in a flock, the butterfly it moves (its index); 0 otherwise
  /// Its name within its butterfly: what the trace's columns are called.
  const std::string& short_name() const { return local_name.empty() ? name : local_name; }
  flight::Angle source = flight::Angle::gamma;  ///< the maneuvering angle it follows
  double sign = 1.0;                            ///< -1 mirrors it (the right side of a bilateral pair)
  std::string side = "center";                  ///< "left", "right" or "center", as configured (sign follows it)
  double offset_deg = 0.0;                      ///< added after the sign
  /// How much of its angle's motion about the mean it performs (an artist's gain: 2 shows a small
  /// joint twice as large); the limits still hold.
  double gain = 1.0;
  int bus = 0;             ///< index into the buses
  int channel = 0;         ///< channel on that bus
  double min_deg = -90.0;  ///< mechanical (soft) limits
  double max_deg = 90.0;
  double max_velocity_dps = 300.0;
  double max_accel_dps2 = 6000.0;
  std::optional<double> park_deg;  ///< where a controlled stop leaves it; the home pose if unset
};

/// The widest pulse papilio ever sends (µs): what a standard hobby servo takes; past it many servos
/// drive into their end stops. The calibration file, every bench move (even with --force) and every
/// frame of `papilio run` are held inside it (docs/contracts.md, "Safety").
inline constexpr double kMinPulseUs = 500.0;
inline constexpr double kMaxPulseUs = 2500.0;

/// Degrees to pulse for one joint: min_us at min_deg, center_us at 0°, max_us at max_deg,
/// linear in between; reversed turns the direction round.
struct Calibration {
  double min_us = 1000.0;
  double center_us = 1500.0;
  double max_us = 2000.0;
  bool reversed = false;
  bool nominal = true;  ///< not measured on the bench yet: a standard 180° servo
};

/// The joint's angle in degrees for the angles (radians): its gain applies about the angle's mean.
double joint_degrees(const JointSpec& joint, const flight::AngleSet& angles_rad,
                     const flight::ManeuverParams& maneuver);
/// The joint's rest position: its angle at the maneuver's mean pose.
double home_degrees(const JointSpec& joint, const flight::ManeuverParams& maneuver);
/// Where a controlled stop leaves the joint.
double park_degrees(const JointSpec& joint, const flight::ManeuverParams& maneuver);

/// A standard servo's map (1500 µs at 0°, 1000/90 µs per degree), for a joint not yet calibrated;
/// a joint wider than ±90° has its ends held at kMinPulseUs / kMaxPulseUs.
Calibration nominal_calibration(const JointSpec& joint);
/// Degrees to pulse (µs).
double to_pulse_us(const JointSpec& joint, const Calibration& cal, double deg);
/// Pulse (µs) to degrees: the inverse of to_pulse_us.
double to_degrees(const JointSpec& joint, const Calibration& cal, double pulse_us);

}  // namespace papilio::control
