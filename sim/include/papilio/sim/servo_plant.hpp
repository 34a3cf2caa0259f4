#pragma once
// A hobby servo as a plant: it chases its commanded pulse through a first-order lag, limited in
// velocity and acceleration, ignores errors inside its deadband, stops at its end stops, and does
// not move at all without power.
namespace papilio::sim {

struct ServoPlantParams {
  double slew_us_per_s = 6000.0;  ///< top speed: about 0.1 s per 60° on a 1000 µs/90° servo
  double accel_us_per_s2 = 400000.0;
  double lag_s = 0.01;  ///< time constant of its position loop
  double deadband_us = 2.0;
  double min_us = 500.0;  ///< end stops
  double max_us = 2500.0;
};

class ServoPlant {
 public:
  explicit ServoPlant(const ServoPlantParams& params = {}, double start_us = 1500.0) : p_(params), pos_(start_us) {}

  /// Advances by dt seconds toward `target_us`; with `powered` false it holds still.
  void step(double dt, double target_us, bool powered);

  double position_us() const { return pos_; }
  double velocity_us_per_s() const { return vel_; }
  const ServoPlantParams& params() const { return p_; }

 private:
  ServoPlantParams p_;
  double pos_;
  double vel_ = 0.0;
};

}  // namespace papilio::sim
