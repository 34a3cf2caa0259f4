#pragma once
// `papilio plot`: one SVG figure of a trace CSV (docs/contracts.md, "Trace CSV").
//
// The figure has three panels, and below them the servo panels when the trace has joints:
//  - top: the five maneuvering angles over the last `cycles` complete flapping cycles (a cycle
//    starts at a maximum of gamma, the top of the stroke), drawn as smooth curves against the
//    cycle phase; or the last second, marked "no flapping", when gamma does not oscillate;
//  - bottom left: top view (x–y) of the trajectory, with the keypoints numbered in first-seen order;
//  - bottom right: side view (x–z) of the same; a path mode's curve (PlotOptions::guide, from the
//    config: the trace has only the moving target) is drawn under the flown track in both views,
//    with its anchors numbered instead of the targets;
//  - then, for each joint group (flaps; feather and sweep; thorax and abdomen; others, by the joint
//    names of the <joint>_cmd_deg columns), the servo commands (solid) and feedback (dashed) over
//    the last 4 s of running; and, with limit_tempo_scale and limit_amp_scale, the limiter's two
//    scales over the whole trace as bands from the lowest to the highest of each stretch of time.
//
// Columns are found by name; the plot needs t_s, target_{x,y,z}_m, pos_{x,y,z}_m, speed_mps and
// beta/gamma/zeta/psi/phi_deg; the servo panels read <joint>_cmd_deg, <joint>_fb_deg, state and the
// limiter's scales when present, and ignore all others. The trace is streamed (tools/trace_csv.hpp):
// memory stays bounded (a decimated trajectory, the tail of the angles and of the servos, the scales
// in at most 2000 stretches), so long traces at 1 ms are fine.
#include <array>
#include <istream>
#include <string>
#include <vector>

#include "papilio/flight/target.hpp"

namespace papilio::app {

struct PlotOptions {
  double cycles = 2.0;  ///< flapping cycles in the angle panel (> 0; may be fractional)
  int width_px = 1200;  ///< at least 600
  int height_px = 0;    ///< at least 450; 0: 900, and 230 more for each servo panel
  std::string title;    ///< empty: the CSV file's name
  /// Of a flock's trace: the butterfly whose angles and servos are drawn; empty: the first. (Every
  /// butterfly's flight is drawn in the top and side views.)
  std::string butterfly;
  /// A path drawn under the flown track in the top and side views, as a polyline (x, y, z in m);
  /// empty: none. guide_marks are its anchors, numbered in place of the trace's targets.
  std::vector<std::array<double, 3>> guide;
  std::vector<std::array<double, 3>> guide_marks;
};

/// Sets opts.guide and guide_marks to path mode's curve (sampled every 5 cm) and anchors; leaves
/// them empty for keypoints, which the trace's targets already show.
void set_plot_guide(PlotOptions& opts, const flight::PathParams& path);

/// Reads the trace at csv_path and writes the SVG to svg_path. Throws std::runtime_error with a
/// message naming the file (and line for a malformed row, the column for a missing one) on failure.
/// The SVG is written to a temporary file next to svg_path and renamed into place, so a failed plot
/// never leaves a half-written SVG (nor replaces an existing one).
void plot_trace(const std::string& csv_path, const std::string& svg_path, const PlotOptions& opts = {});

/// The SVG that plot_trace writes, of the trace read from `csv`; `csv_path` names it in messages
/// (and in the default title). Reads and writes no file. Throws as plot_trace does.
std::string plot_svg(std::istream& csv, const std::string& csv_path, const PlotOptions& opts = {});

}  // namespace papilio::app
