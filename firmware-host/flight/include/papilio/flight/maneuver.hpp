#pragma once
// The five periodic maneuvering angles of docs/model.md §2: phase accumulators, logistic frequency and
// amplitude of speed, the per-cycle update with its sliding window, and the continuity blend.
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace papilio::flight {

/// The five maneuvering angles, in the paper's order.
enum class Angle : int { beta = 0, gamma = 1, zeta = 2, psi = 3, phi = 4 };
inline constexpr int kAngleCount = 5;
inline constexpr std::array<std::string_view, kAngleCount> kAngleNames{"beta", "gamma", "zeta", "psi", "phi"};

/// One value per angle, indexed by Angle.
struct AngleSet {
  std::array<double, kAngleCount> v{};
  double& operator[](Angle a) { return v[static_cast<int>(a)]; }
  double operator[](Angle a) const { return v[static_cast<int>(a)]; }
};

/// Table 3 of the paper, one row, as docs/model.md reads it (degrees and Hz as in config).
struct AngleParams {
  double freq_max_hz = 0.0;      ///< R_f: upper end of the frequency range (own accumulator only)
  double amp_pp_deg = 0.0;       ///< R_A: peak-to-peak range; the cosine amplitude is R_A / 2
  double phase_deg = 0.0;        ///< p
  double mean_deg = 0.0;         ///< m
  Angle follows = Angle::gamma;  ///< whose accumulator drives it; itself means its own
};

/// Everything that shapes the angles; defaults are docs/model.md's.
struct ManeuverParams {
  std::array<AngleParams, kAngleCount> angle{{
      // β follows the flap with its mean at -A (docs/flight-tuning.md): the body is level at
      // mid-downstroke and pitched nose-up at mid-upstroke, which is what makes net lift.
      // The table's own reading is {3.0, 30.0, -90.0, 0.0, Angle::beta}.
      {3.0, 30.0, -90.0, -15.0, Angle::gamma},
      {11.0, 150.0, 0.0, 10.0, Angle::gamma},
      {0.0, 10.0, -90.0, 0.0, Angle::gamma},
      {0.0, 20.0, 0.0, 0.0, Angle::gamma},
      {0.0, 35.0, -180.0, -10.0, Angle::gamma},
  }};
  double u_max_mps = 3.0;              ///< speed at which the logistic curve saturates
  double sigma_steepness = 16.0;       ///< σ(s) = 1 / (1 + exp(-k (s - s0)))
  double sigma_midpoint = 0.5;         ///< s0
  int window_cycles = 10;              ///< k of the sliding window
  double blend_cycle_fraction = 0.25;  ///< a parameter change is blended over this part of a cycle
  double blend_max_s = 0.25;           ///< ... but never longer than this, so a near-still wing responds
  double max_update_interval_s = 0.5;  ///< re-evaluate mid-cycle when a cycle lasts longer than this
};

/// The logistic curve σ of docs/model.md §2, of the normalised speed s (clamped to [0, 1]).
double logistic(double s, double steepness = 16.0, double midpoint = 0.5);

/// A value that moves from `from` to `to` along a C1 smoothstep, so value and slope stay continuous
/// (geometrically between two positive values, linearly from or to zero).
struct Blended {
  double from = 0.0;
  double to = 0.0;
  double progress = 1.0;     ///< 0 at the start of the blend, 1 when done
  double start_slope = 0.0;  ///< d(value)/d(progress) carried over from an unfinished blend

  /// The current value.
  double value() const;
  /// d(value)/d(progress), for analytic rates.
  double slope() const;
  /// Starts a new blend from wherever the value is now, keeping its current slope (a cubic Hermite
  /// start), so a retarget in the middle of a blend does not kink the curve.
  void retarget(double target);
};

/// The angle whose phase accumulator drives `a`: its `follows` chain resolved (a follows b follows
/// c: c's), or `a` itself when it follows itself.
int accumulator_of(const ManeuverParams& params, Angle a);

/// Generates the five angles. Pure: advanced only by step(), no clock of its own.
class Maneuver {
 public:
  static constexpr int kMaxWindow = 64;

  explicit Maneuver(const ManeuverParams& params = {});

  /// Advances by dt seconds. `speed_norm` is |u| / u_max (or the manual speed), clamped to [0, 1];
  /// `tempo` multiplies every frequency.
  void step(double dt, double speed_norm, double tempo = 1.0);

  /// Angles in radians after the last step.
  const AngleSet& angles() const { return angles_; }
  /// Angle rates in rad/s after the last step (analytic, including the blend).
  const AngleSet& rates() const { return rates_; }

  /// The flapping accumulator's current frequency (Hz), as blended.
  double flap_frequency_hz() const;
  /// The flap's current peak-to-peak stroke (degrees), as blended.
  double flap_amplitude_pp_deg() const;
  /// The flapping accumulator's phase in [0, 2π).
  double flap_phase() const;
  /// Completed flapping cycles since construction.
  std::uint64_t flap_cycles() const;

  /// Holds the wings toward the rest pose (level 0) while `on`, at once and not only at the next
  /// cycle; the frequency keeps following the speed. Off, the level follows σ again.
  void set_gliding(bool on);
  bool gliding() const { return gliding_; }

  /// Angles at the rest (mean) pose, radians.
  AngleSet mean_pose() const;

  /// The accumulator index that drives each angle.
  int source_of(Angle a) const { return source_[static_cast<int>(a)]; }
  const ManeuverParams& params() const { return params_; }

 private:
  // One phase accumulator and the (frequency, amplitude level) it applies.
  // What every step reads first, together (two cache lines), then the window's history, which
  // only a cycle's update reads.
  struct Accumulator {
    double phase = 0.0;
    double freq_max_hz = 0.0;
    Blended freq;   // Hz, tempo included
    Blended level;  // σ: amplitude as a fraction of R_A / 2
    double since_update_s = 0.0;
    std::uint64_t cycles = 0;
    int hist_count = 0;
    int hist_next = 0;
    std::array<double, kMaxWindow> hist_freq{};
    std::array<double, kMaxWindow> hist_level{};
  };

  void update_parameters(Accumulator& acc, double speed_norm, double tempo) const;
  /// How fast a blend runs (progress per second) at the accumulator's blended frequency now.
  double blend_rate(double freq_hz) const;

  // One angle's constants, in radians, from its AngleParams once: its cosine's half amplitude,
  // phase offset and mean, and the angle whose cosine and sine it shares (itself, or the first
  // with the same accumulator and offset).
  struct Shape {
    double half_amp_rad = 0.0;
    double phase_rad = 0.0;
    double mean_rad = 0.0;
    int trig_from = 0;
  };

  ManeuverParams params_;
  std::array<Accumulator, kAngleCount> acc_{};  // indexed by the angle that owns it
  std::array<int, kAngleCount> source_{};       // accumulator index per angle
  std::array<Shape, kAngleCount> shape_{};
  std::array<bool, kAngleCount> drives_{};  // per accumulator: some angle follows it
  AngleSet angles_{};
  AngleSet rates_{};
  bool gliding_ = false;
};

/// Parses an angle name ("beta", …); nullopt when unknown.
std::optional<Angle> angle_from_name(std::string_view name);

}  // namespace papilio::flight
