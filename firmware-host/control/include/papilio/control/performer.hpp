#pragma once
// What the servos perform (docs/flight-tuning.md, "What the servos perform"). The model flaps at
// up to 11 Hz; a sculpture's servos follow about 1. The performer runs the joints' own copy of the
// five periodic angles, retargeted into the mechanism's envelope (MotionLimiter::perform):
// - it reads the model's speed averaged over the longer of the model's last wingbeat and its own
//   last two strokes (SpeedWindow, filled by the loop), so the speed's
//   swing inside each wingbeat never reaches the stroke;
// - frequency and amplitude follow their targets through two first-order lags each, so the
//   joints' acceleration stays continuous and their jerk bounded;
// - the amplitude changes only around mid-stroke (weighted by sin² of the flap's phase), where it
//   moves no stroke end: a growing stroke never holds the wing short of its reversal;
// - each accumulator's joints share one phase, level and frequency: their coupling is exact.
#include <array>
#include <cstdint>

#include "papilio/control/limiter.hpp"
#include "papilio/flight/maneuver.hpp"

namespace papilio::control {

/// The mean of a signal over a trailing window whose length is given at each read (in samples).
/// Allocation-free after construction; its sums are rebased as it wraps, so months of samples lose
/// no precision.
class SpeedWindow {
 public:
  static constexpr int kMaxSamples = 4096;

  /// Forgets every sample.
  void reset();
  /// Appends one sample.
  void push(double v);
  /// The mean of the last `n` samples (fewer while fewer were pushed); 0 before any.
  double mean(int n) const;

 private:
  std::array<double, kMaxSamples> prefix_{};  // prefix_[i % N]: the sum of every sample up to i
  std::int64_t count_ = 0;
};

class Performer {
 public:
  /// Smoothing: each lag's time constant is this part of the performed period, within the bounds.
  static constexpr double kLagCycles = 0.15;
  static constexpr double kMinLagS = 0.04;
  static constexpr double kMaxLagS = 0.6;
  /// A wished level under this is no stroke (amplitude_scale() is then 1).
  static constexpr double kNoStrokeLevel = 0.02;
  /// A glide eases in and out over one performed stroke, at least this long.
  static constexpr double kMinGlideBlendS = 0.3;

  Performer(const flight::ManeuverParams& params, const MotionLimiter& limiter);

  /// Starts again from rest at the mean pose: level and frequency zero.
  void reset();
  /// Advances by dt seconds. `speed_norm` is the smoothed |u| / u_max (or the manual speed) in
  /// [0, 1]; `tempo` multiplies every frequency the model wants.
  void step(double dt, double speed_norm, double tempo) { step(dt, speed_norm, speed_norm, tempo); }
  /// The same, with the frequency following `freq_speed_norm` and the stroke `level_speed_norm`:
  /// a frequency may follow a shorter stretch of flight than a stroke can without jerks.
  void step(double dt, double freq_speed_norm, double level_speed_norm, double tempo);

  /// While `on` (the model glides) every stroke settles to the rest pose, around mid-stroke as any
  /// change of stroke does; the frequency keeps following the speed, so the flapping takes up at
  /// the right tempo.
  void set_gliding(bool on) { gliding_ = on; }

  /// Angles in radians after the last step.
  const flight::AngleSet& angles() const { return angles_; }
  /// The flapping accumulator's performed frequency (Hz).
  double flap_frequency_hz() const { return acc_[flap()].freq; }
  /// The flap's performed level (the share of the model's full stroke, σ scale).
  double flap_level() const { return acc_[flap()].level; }
  /// The flapping accumulator's phase in [0, 2π).
  double flap_phase() const { return acc_[flap()].phase; }
  /// How long the flap's frequency takes to follow a change of its goal: its two lags in series.
  double response_delay_s() const;
  /// Performed level over what the model wants now (flapping accumulator).
  double amplitude_scale() const;
  /// Performed frequency over what the model wants now (flapping accumulator).
  double tempo_scale() const;
  /// The steady (frequency Hz, level) the flap performs at `speed_norm` and `tempo`: the curve
  /// `papilio check` prints.
  void steady_flap(double speed_norm, double tempo, double& freq_hz, double& level) const;

 private:
  struct Accumulator {
    double phase = 0.0;
    double freq = 0.0, freq_lag = 0.0;             // Hz: the output and its first lag
    double level = 0.0, level_lag = 0.0;           // σ scale
    double wanted_freq = 0.0, wanted_level = 0.0;  // what the model wants, before the curve
  };
  /// Each lag's time constant at frequency `freq_hz`.
  static double lag_s(double freq_hz);
  int flap() const { return source_[static_cast<int>(flight::Angle::gamma)]; }

  flight::ManeuverParams params_;
  const MotionLimiter* limiter_;
  std::array<Accumulator, flight::kAngleCount> acc_{};  // indexed by the angle that owns it
  std::array<int, flight::kAngleCount> source_{};
  flight::AngleSet angles_{};
  bool gliding_ = false;
  double glide_ = 0.0;  // how far into a glide: 0 flapping, 1 held (eased by a smoothstep)
};

}  // namespace papilio::control
