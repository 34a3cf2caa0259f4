#pragma once
// `papilio motion`: what the servos performed, measured from a trace's commands (docs/motion.md).
// The trace is read whole and checked; the analysis is pure (tests feed it synthetic traces), and
// the report is a table for people or JSON for machines. A flock's trace (one row per butterfly a
// tick) is measured butterfly by butterfly: a compact table of them and the flock's worst, or one
// butterfly's whole report (docs/motion.md, "A flock").
#include <istream>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/control/joint.hpp"
#include "papilio/flight/maneuver.hpp"

namespace papilio::app {

/// One joint's columns of a trace.
struct MotionJoint {
  std::string name;
  std::vector<double> cmd;  ///< <name>_cmd_deg, every row
  std::vector<double> fb;   ///< <name>_fb_deg, NaN where the bus gives no feedback
};

/// The columns of a trace that the motion report reads, every row.
struct MotionTrace {
  std::string path;
  std::vector<double> t, speed, x, y, z;
  std::vector<char> running;        ///< state == running (every row when the trace has no state column)
  bool has_state = false;           ///< false: every row counted as running
  std::vector<int> keypoint;        ///< empty without a keypoint column
  std::vector<double> tempo_scale;  ///< empty without limit_tempo_scale
  std::vector<double> amp_scale;    ///< empty without limit_amp_scale
  /// The performer's flap phase, unwrapped (radians); empty without flap_phase_deg. A phase is
  /// then measured in this phase, not in time, so a tempo that changes inside a cycle moves no
  /// offset.
  std::vector<double> flap_phase;
  std::vector<double> guard_clips;  ///< the loop's clips so far; empty without guard_clips
  std::vector<char> gliding;        ///< the model glides, wings held; empty without gliding
  /// every <joint>_cmd_deg of the header, in its order; of a flock's butterfly, those it has
  std::vector<MotionJoint> joints;
  std::string butterfly;  ///< whose rows these are, of a flock's trace; empty: a one-butterfly trace
  /// A flock's trace read whole: every butterfly's own trace, in the flock's order (the series
  /// above are then empty). Empty for a one-butterfly trace, and for one butterfly of a flock.
  std::vector<MotionTrace> flock;
};

/// Reads a whole trace: t_s (rising), speed_mps, pos_{x,y,z}_m and every <joint>_cmd_deg, and
/// when present state, keypoint, the limiter's scales and <joint>_fb_deg. A flock's trace gives
/// every butterfly's (MotionTrace::flock), or with `butterfly` that butterfly's alone. Throws
/// std::runtime_error naming the file, line and column (and the fix) for anything missing or bad,
/// and for a `butterfly` the trace does not have.
MotionTrace read_motion_trace(std::istream& in, const std::string& path, const std::string& butterfly = {});
/// The same, of the file at `path`.
MotionTrace read_motion_trace_file(const std::string& path, const std::string& butterfly = {});

/// The maneuvering angle a joint follows, guessed from its name when there is no config: "flap"
/// γ, "feather" ζ, "sweep" ψ, "thorax" or "pitch" β, "abdomen" φ; nullopt otherwise.
std::optional<flight::Angle> angle_by_name(std::string_view joint);

/// What a config tells the report: each joint's angle and mirror sign, and the angles' phases.
struct MotionConfig {
  std::string path;                        ///< for the report
  std::vector<control::JointSpec> joints;  ///< by name; trace joints not here are ungrouped
  flight::ManeuverParams maneuver;         ///< phase_deg and follows of every angle
};

/// Three percentiles (linear interpolation between order statistics, as numpy's default).
struct Spread {
  double p5 = 0.0, p50 = 0.0, p95 = 0.0;
};

/// Pearson's and Spearman's coefficients (NaN when either side does not vary).
struct Correlation {
  double pearson = 0.0, spearman = 0.0;
};

/// One joint's figures.
struct JointMotion {
  std::string name;
  std::string angle;            ///< "gamma", ...; empty when ungrouped
  double sign = 1.0;            ///< -1: mirrored (from the config, or measured against its group)
  double stroke_p50_deg = 0;    ///< median over the reference's cycles of max - min
  double jerk_p99_dps3 = 0;     ///< p99 of |third difference| over running samples
  double steady_jerk_dps3 = 0;  ///< (stroke_p50 / 2) (2π f_p50)^3
  double jerk_ratio = 0;        ///< jerk_p99 / steady_jerk (NaN for a still joint)
  long hesitations = 0;
  std::string phase_against;  ///< the joint it is compared with; empty: no phase figure
  double phase_expected_deg = 0;
  double phase_error_mean_deg = 0;     ///< signed mean over cycles
  double phase_error_max_abs_deg = 0;  ///< worst cycle
};

/// Laps of the path (docs/motion.md, "Laps").
struct LapMotion {
  int keypoints = 0;            ///< distinct keypoint indices in the trace
  int laps = 0;                 ///< whole laps while running
  int laps_every_keypoint = 0;  ///< of them, those that targeted every keypoint in turn
  double time_mean_s = 0, time_sd_s = 0, time_min_s = 0, time_max_s = 0;
  double deviation_p50_m = 0, deviation_mean_m = 0, deviation_min_m = 0, deviation_max_m = 0;
};

/// A figure's worst value over a flock, and whose it is.
struct FlockWorst {
  double value = std::numeric_limits<double>::quiet_NaN();  ///< NaN: no butterfly has the figure
  std::string butterfly;                                    ///< empty with NaN
};

/// The worst of a flock's butterflies, figure by figure (docs/motion.md, "A flock").
struct FlockWorstFigures {
  FlockWorst cycles;             ///< fewest
  FlockWorst stroke_p50_deg;     ///< smallest
  FlockWorst spearman;           ///< frequency against speed: the weakest
  FlockWorst period_change_p95;  ///< largest
  FlockWorst jerk_ratio;         ///< largest
  FlockWorst hesitations;        ///< most
  FlockWorst phase_error_deg;    ///< largest, flaps and other joints
  FlockWorst laps;               ///< fewest (NaN without a keypoint column)
};

/// Everything `papilio motion` prints.
struct MotionReport {
  std::string path;
  std::string grouping;  ///< "config <file>" or "joint names"
  long rows = 0;
  double duration_s = 0, running_s = 0, dt_s = 0;
  bool has_state = false;
  std::string reference;  ///< the flap joint whose cycles are the report's
  long cycles = 0;
  Spread frequency_hz, stroke_deg;
  Correlation frequency_vs_speed, stroke_vs_speed;
  double period_change_p50 = 0, period_change_p95 = 0, period_change_max = 0;  ///< fractions
  double jerk_p99_dps3 = 0, steady_jerk_dps3 = 0, jerk_ratio = 0;              ///< the reference's
  long hesitations = 0;                                                        ///< over every joint
  double hesitations_per_min = 0;
  double flap_phase_error_max_deg = 0;   ///< worst |error| among the flaps (NaN: one flap only)
  double other_phase_error_max_deg = 0;  ///< worst among the others compared (NaN: none)
  std::optional<LapMotion> laps;         ///< none without a keypoint column
  double tempo_mean = 0, tempo_min = 0, amp_mean = 0, amp_min = 0;  ///< NaN without the columns
  bool phase_in_flap_phase = false;  ///< phases measured in the trace's flap_phase_deg (else in time)
  long guard_clips_running = -1;     ///< clips on running rows (-1: no guard_clips column)
  long guard_clips_total = -1;       ///< ... and in the whole trace
  long glides = -1;                  ///< glides begun while running (-1: no gliding column)
  double glide_s = 0;                ///< ... and their running time
  std::vector<JointMotion> joints;
  std::string butterfly;  ///< whose report, of a flock's trace; empty: a one-butterfly trace's
  std::string error;      ///< a flock's butterfly that could not be measured: why (no figures)
  /// A flock's trace: each butterfly's report, in the flock's order. The figures above are then
  /// the flock's: cycles, frequency, stroke, correlations and period change over every butterfly's
  /// cycles together; jerk the worst butterfly's; hesitations and glides summed; phase errors the
  /// worst; the limiter's means averaged and minima the lowest; no laps nor joints.
  std::vector<MotionReport> flock;
  FlockWorstFigures worst;  ///< a flock's only
};

/// Measures the trace. `config`, when given, groups the joints and supplies the phases to compare
/// with; without it joints are grouped by name and compared only within their group. Throws
/// std::runtime_error (naming the file and the fix) when there is no flap joint, too few running
/// cycles of it, or too few running samples; of a flock, when no butterfly can be measured (one
/// that cannot has its MotionReport::error).
MotionReport analyse_motion(const MotionTrace& trace, const MotionConfig* config = nullptr);

/// The report as a table, like papilio run's summary; a flock's, one line per butterfly and the
/// flock's worst.
std::string motion_table(const MotionReport& report);
/// The report as one JSON object (NaN written as null).
std::string motion_json(const MotionReport& report);

}  // namespace papilio::app
