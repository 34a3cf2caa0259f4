#include "papilio/app/tools/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <vector>

#include "papilio/app/files/atomic_file.hpp"
#include "papilio/app/tools/motion.hpp"
#include "papilio/app/tools/reversals.hpp"
#include "papilio/app/tools/trace_csv.hpp"

namespace papilio::app {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Reading the trace

enum Col : int {
  kT,
  kTargetX,
  kTargetY,
  kTargetZ,
  kPosX,
  kPosY,
  kPosZ,
  kSpeed,
  kBeta,
  kGamma,
  kZeta,
  kPsi,
  kPhi,
  kColCount
};

constexpr std::array<std::string_view, kColCount> kColNames = {
    "t_s",       "target_x_m", "target_y_m", "target_z_m", "pos_x_m", "pos_y_m", "pos_z_m",
    "speed_mps", "beta_deg",   "gamma_deg",  "zeta_deg",   "psi_deg", "phi_deg"};

constexpr int kAngleCount = 5;
struct AngleInfo {
  std::string_view symbol;  // Greek letter, shown as a subscript of θ
  std::string_view name;
  std::string_view colour;
};
// Okabe–Ito-like palette; distinct in print and for the common colour-vision deficiencies.
constexpr std::array<AngleInfo, kAngleCount> kAngles = {{
    {"β", "thorax pitch", "#0072B2"},
    {"γ", "flap", "#D55E00"},
    {"ζ", "feather", "#009E73"},
    {"ψ", "sweep", "#CC79A7"},
    {"φ", "abdomen", "#E69F00"},
}};

using P3 = std::array<double, 3>;

struct AngleSample {
  double t;
  std::array<double, kAngleCount> a;
};

constexpr std::size_t kMaxPathPoints = 4000;       // the trajectory is decimated to at most this
constexpr std::size_t kMaxTailSamples = 1 << 18;   // angle history kept for the cycle search
constexpr std::size_t kMaxKeypoints = 500;         // distinct targets marked (more is not a path)
constexpr std::size_t kMaxServoSamples = 1 << 14;  // servo rows kept for their panels (4 s at 0.25 ms)
constexpr std::size_t kMaxScaleBuckets = 2000;     // the limiter panel's resolution
constexpr double kServoWindowS = 4.0;              // the servo panels show the last this of running
constexpr double kServoPanelHeight = 230.0;        // each servo panel adds this to the figure

/// One row of the servo panels: every joint's command and feedback.
struct ServoSample {
  double t;
  bool running;
  std::vector<double> cmd, fb;  // by joint; fb NaN where the bus gives none
};

/// A stretch of rows of the limiter panel: its first time and the range of each scale in it.
struct ScaleBucket {
  double t = 0.0;
  double tempo_lo = 0.0, tempo_hi = 0.0, amp_lo = 0.0, amp_hi = 0.0;
};

/// The trace's servo side (docs/motion.md): what the plot's servo and limiter panels draw.
struct ServoTrace {
  std::vector<std::string> joints;     // from the <joint>_cmd_deg columns, in header order
  std::vector<char> present;           // by joint: has a command (a flock's butterfly may lack it)
  std::deque<ServoSample> tail;        // the last kMaxServoSamples rows
  bool has_scales = false;             // limit_tempo_scale and limit_amp_scale
  std::vector<ScaleBucket> scales;     // the whole trace, at most kMaxScaleBuckets
  std::size_t scale_stride = 1;        // rows per bucket
  std::size_t scale_rows_in_last = 0;  // rows in the last bucket so far
};

/// One butterfly's flight, decimated: its positions, first and last always included.
struct Flight {
  std::string butterfly;  // empty in a one-butterfly trace
  std::vector<P3> path;
  std::size_t stride = 1;  // keep every stride-th row
  std::size_t rows = 0;
  P3 last{};
  bool last_kept = false;
};

struct Trace {
  long rows = 0;  // of the butterfly drawn (every row of a one-butterfly trace)
  double t_first = 0.0;
  double t_last = 0.0;
  double max_speed = 0.0;
  std::vector<Flight> flights;  // one, or a flock's in its order
  std::string shown;            // a flock's: the butterfly whose angles and servos are drawn
  std::vector<P3> keypoints;    // distinct targets in first-seen order
  long target_moves = 0;        // rows whose target differs from the row before's
  std::optional<P3> last_target;
  std::deque<AngleSample> tail;  // the last kMaxTailSamples rows of angles
  ServoTrace servo;

  // A target that moves on most rows rides a path (`[target] mode = "path"`): its points are no
  // keypoints, and marking them would cover the flight in numbered circles.
  bool target_rides_a_path() const { return target_moves > std::max(50L, rows / 20); }
};

bool same_point(const P3& a, const P3& b) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(a[k] - b[k]) > 1e-6 * std::max(1.0, std::abs(a[k]))) return false;
  return true;
}

// ---------------------------------------------------------------------------------------------
// The servo side of the trace: commands, feedback and the limiter's scales (all optional columns)

struct ServoColumns {
  std::vector<int> cmd, fb;  // slots by joint; fb -1 when absent
  int state = -1, tempo = -1, amp = -1;
};

ServoColumns select_servo_columns(TraceCsvReader& rd) {
  ServoColumns c;
  constexpr std::string_view kCmd = "_cmd_deg";
  for (const auto& name : rd.names()) {
    if (name.size() <= kCmd.size() || name.compare(name.size() - kCmd.size(), kCmd.size(), kCmd) != 0) continue;
    // A flock's butterfly without the joint leaves its cells empty.
    const int slot = rd.select(name, TraceValues::finite_or_absent);
    if (std::find(c.cmd.begin(), c.cmd.end(), slot) != c.cmd.end()) continue;  // a repeated column
    c.cmd.push_back(slot);
    c.fb.push_back(rd.select(name.substr(0, name.size() - kCmd.size()) + "_fb_deg", TraceValues::finite_or_empty));
  }
  c.state = rd.select("state", TraceValues::text);
  c.tempo = rd.select("limit_tempo_scale");
  c.amp = rd.select("limit_amp_scale");
  return c;
}

/// Keeps what the servo panels need of the row just read: the tail of commands and feedback,
/// and the scales folded into buckets that double in length when there are too many.
void keep_servo_row(const TraceCsvReader& rd, const ServoColumns& c, double t, ServoTrace& st) {
  if (st.joints.empty() && !c.cmd.empty()) {
    for (const auto& name : rd.names()) {
      constexpr std::string_view kCmd = "_cmd_deg";
      if (name.size() > kCmd.size() && name.compare(name.size() - kCmd.size(), kCmd.size(), kCmd) == 0 &&
          std::find(st.joints.begin(), st.joints.end(), name.substr(0, name.size() - kCmd.size())) == st.joints.end())
        st.joints.push_back(name.substr(0, name.size() - kCmd.size()));
    }
    st.present.assign(st.joints.size(), 0);
  }
  if (!c.cmd.empty()) {
    ServoSample s{t, c.state < 0 || rd.text(c.state) == "running", {}, {}};
    for (std::size_t j = 0; j < c.cmd.size(); ++j) {
      if (!std::isnan(rd.value(c.cmd[j]))) st.present[j] = 1;
      s.cmd.push_back(rd.value(c.cmd[j]));
      s.fb.push_back(c.fb[j] >= 0 ? rd.value(c.fb[j]) : std::numeric_limits<double>::quiet_NaN());
    }
    st.tail.push_back(std::move(s));
    if (st.tail.size() > kMaxServoSamples) st.tail.pop_front();
  }
  if (c.tempo < 0 || c.amp < 0) return;
  st.has_scales = true;
  const double tempo = rd.value(c.tempo), amp = rd.value(c.amp);
  if (st.scales.empty() || st.scale_rows_in_last >= st.scale_stride) {
    if (st.scales.size() >= kMaxScaleBuckets) {  // halve: merge neighbours
      std::size_t n = 0;
      for (std::size_t i = 0; i < st.scales.size(); i += 2) {
        ScaleBucket b = st.scales[i];
        if (i + 1 < st.scales.size()) {
          const ScaleBucket& o = st.scales[i + 1];
          b.tempo_lo = std::min(b.tempo_lo, o.tempo_lo);
          b.tempo_hi = std::max(b.tempo_hi, o.tempo_hi);
          b.amp_lo = std::min(b.amp_lo, o.amp_lo);
          b.amp_hi = std::max(b.amp_hi, o.amp_hi);
        }
        st.scales[n++] = b;
      }
      st.scales.resize(n);
      st.scale_stride *= 2;
    }
    if (st.scales.empty() || st.scale_rows_in_last >= st.scale_stride) {
      st.scales.push_back({t, tempo, tempo, amp, amp});
      st.scale_rows_in_last = 1;
      return;
    }
  }
  ScaleBucket& b = st.scales.back();
  b.tempo_lo = std::min(b.tempo_lo, tempo);
  b.tempo_hi = std::max(b.tempo_hi, tempo);
  b.amp_lo = std::min(b.amp_lo, amp);
  b.amp_hi = std::max(b.amp_hi, amp);
  ++st.scale_rows_in_last;
}

/// Keeps `pos` in the flight's decimated path, at most `most` points (halved when full).
void keep_position(Flight& f, const P3& pos, std::size_t most) {
  f.last = pos;
  f.last_kept = false;
  if (f.rows++ % f.stride != 0) return;
  f.path.push_back(pos);
  f.last_kept = true;
  if (f.path.size() >= most) {  // halve: keep rows at multiples of 2·stride
    std::size_t n = 0;
    for (std::size_t i = 0; i < f.path.size(); i += 2) f.path[n++] = f.path[i];
    f.path.resize(n);
    f.stride *= 2;
    f.last_kept = false;
  }
}

// `csv_path` names the trace in messages; `butterfly`, of a flock's, whose angles and servos to keep.
Trace read_trace(std::istream& in, const std::string& csv_path, const std::string& butterfly) {
  TraceCsvReader rd(in, csv_path, "plot");
  rd.require(std::vector<std::string>(kColNames.begin(), kColNames.end()));
  if (!butterfly.empty()) rd.expect_butterfly(butterfly);
  std::array<int, kColCount> slot{};
  for (int c = 0; c < kColCount; ++c) {
    // A target may be NaN ("no target now"); every other value must be a finite number.
    const bool is_target = c == kTargetX || c == kTargetY || c == kTargetZ;
    slot[c] = rd.select(kColNames[c], is_target ? TraceValues::finite_or_nan : TraceValues::finite);
  }
  ServoColumns servo_cols = select_servo_columns(rd);

  Trace tr;
  std::array<double, kColCount> v{};
  while (rd.next()) {
    for (int c = 0; c < kColCount; ++c) v[c] = rd.value(slot[c]);

    // Every butterfly's flight; a flock's share of the points, so the picture stays small.
    const auto b = static_cast<std::size_t>(rd.butterfly_index());
    if (tr.flights.size() <= b) tr.flights.resize(b + 1);
    Flight& flight = tr.flights[b];
    if (flight.rows == 0) flight.butterfly = std::string(rd.butterfly());
    const std::size_t most =
        rd.flock() ? std::max<std::size_t>(400, 2 * kMaxPathPoints / std::max<std::size_t>(1, rd.butterflies().size()))
                   : kMaxPathPoints;
    keep_position(flight, P3{v[kPosX], v[kPosY], v[kPosZ]}, most);

    const P3 target{v[kTargetX], v[kTargetY], v[kTargetZ]};
    if (!std::isnan(target[0]) && !std::isnan(target[1]) && !std::isnan(target[2]) &&
        tr.keypoints.size() < kMaxKeypoints && (tr.keypoints.empty() || !same_point(tr.keypoints.back(), target)) &&
        std::none_of(tr.keypoints.begin(), tr.keypoints.end(), [&](const P3& k) { return same_point(k, target); })) {
      tr.keypoints.push_back(target);
    }

    // The rest is the butterfly drawn's: the first, or the one named.
    if (rd.flock()) {
      if (tr.shown.empty()) tr.shown = butterfly.empty() ? std::string(rd.butterfly()) : butterfly;
      if (rd.butterfly() != tr.shown) continue;
    }
    if (tr.rows == 0) tr.t_first = v[kT];
    tr.t_last = v[kT];
    tr.max_speed = std::max(tr.max_speed, v[kSpeed]);
    if (tr.last_target && !same_point(*tr.last_target, target)) ++tr.target_moves;
    tr.last_target = target;
    tr.tail.push_back({v[kT], {v[kBeta], v[kGamma], v[kZeta], v[kPsi], v[kPhi]}});
    if (tr.tail.size() > kMaxTailSamples) tr.tail.pop_front();
    keep_servo_row(rd, servo_cols, v[kT], tr.servo);
    ++tr.rows;
  }
  if (tr.rows < 2) {
    throw std::runtime_error(fmt::format("plot: trace '{}'{} has {} data row{}; need at least 2", csv_path,
                                         tr.shown.empty() ? std::string() : fmt::format(" (butterfly {})", tr.shown),
                                         tr.rows, tr.rows == 1 ? "" : "s"));
  }
  for (Flight& f : tr.flights)
    if (!f.last_kept) f.path.push_back(f.last);
  return tr;
}

// ---------------------------------------------------------------------------------------------
// Finding the flapping cycles

struct Window {
  double t0 = 0.0;
  double t1 = 0.0;
  bool flapping = false;
  double cycles = 0.0;  // shown (when flapping)
  double frequency_hz = 0.0;
};

/// Times of the maxima of gamma (tops of the stroke), refined between samples (find_reversals),
/// with a hysteresis of a fifth of the steady swing, so neither a ramp at either end of the trace
/// nor a small wiggle is a cycle.
std::vector<double> gamma_maxima(const std::deque<AngleSample>& s) {
  const std::size_t n = s.size();
  std::vector<double> t(n), g(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = s[i].t;
    g[i] = s[i].a[1];
  }
  // The swing of the steady state: the range over the last quarter of the samples.
  const auto [lo, hi] = std::minmax_element(g.end() - static_cast<long>(std::max<std::size_t>(2, n / 4)), g.end());
  const double delta = std::max(0.5, 0.2 * (*hi - *lo));
  std::vector<double> maxima;
  for (const Reversal& r : find_reversals(t, g, delta))
    if (r.top) maxima.push_back(r.t);
  return maxima;
}

Window find_window(const Trace& tr, double cycles) {
  Window w;
  const auto maxima = gamma_maxima(tr.tail);
  if (maxima.size() >= 2) {
    const int want = static_cast<int>(std::ceil(cycles - 1e-9));
    const int have = static_cast<int>(maxima.size()) - 1;
    const int k = std::min(want, have);
    const double start = maxima[maxima.size() - 1 - k];
    const double period = (maxima.back() - start) / k;
    if (period > 0.0) {
      w.flapping = true;
      w.cycles = k < want ? k : cycles;
      w.t0 = start;
      w.t1 = start + w.cycles * period;
      w.frequency_hz = 1.0 / period;
      return w;
    }
  }
  w.t1 = tr.tail.back().t;
  w.t0 = std::max(tr.tail.front().t, w.t1 - 1.0);
  if (w.t1 <= w.t0) w.t1 = w.t0 + 1e-3;
  return w;
}

// ---------------------------------------------------------------------------------------------
// Drawing

std::string esc(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        // Control characters other than tab/newline are not allowed in XML 1.0.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n') {
          out += ' ';
        } else {
          out += c;
        }
    }
  }
  return out;
}

struct Rect {
  double x, y, w, h;
};

/// Linear map from data to pixels.
struct Scale {
  double d0, d1, p0, p1;
  double operator()(double v) const { return p0 + (v - d0) * (p1 - p0) / (d1 - d0); }
};

/// 1, 2 or 5 × 10^k, the nearest to `raw` (on a log scale).
double nice_step(double raw) {
  const double e = std::floor(std::log10(raw));
  const double base = std::pow(10.0, e);
  const double f = raw / base;
  const double m = f < 1.42 ? 1.0 : f < 3.17 ? 2.0 : f < 7.08 ? 5.0 : 10.0;  // geometric midpoints
  return m * base;
}

struct Ticks {
  double step = 1.0;
  std::vector<double> values;
};

/// The multiples of `step` in [lo, hi] (none where there would be too many to draw).
Ticks ticks_with_step(double lo, double hi, double step) {
  constexpr std::size_t kMostTicks = 1000;
  Ticks t;
  t.step = step;
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1.0) {
    // Far from zero (a trace 1e17 m out) k + 1 == k, and the loop never ended.
    if (k + 1.0 == k || t.values.size() >= kMostTicks) return Ticks{step, {}};
    t.values.push_back(k * step);
  }
  return t;
}

/// About `target_count` nice ticks in [lo, hi].
Ticks nice_ticks(double lo, double hi, double target_count) {
  return ticks_with_step(lo, hi, nice_step((hi - lo) / std::max(1.0, target_count)));
}

std::string tick_label(double v, double step) {
  const int dec = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < 1e-6 * step) v = 0.0;
  std::string s = fmt::format("{:.{}f}", std::abs(v), dec);
  return v < 0.0 ? "\u2212" + s : s;  // a typographic minus sign
}

constexpr std::string_view kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";
constexpr std::string_view kInk = "#222222";
constexpr std::string_view kGrid = "#e4e4e4";

class Svg {
 public:
  template <typename... Args>
  void add(fmt::format_string<Args...> f, Args&&... args) {
    fmt::format_to(std::back_inserter(s_), f, std::forward<Args>(args)...);
  }
  std::string& str() { return s_; }

 private:
  std::string s_;
};

struct Axis {
  Scale scale;
  std::vector<double> ticks;
  std::vector<std::string> labels;
  std::string title;
};

Axis make_axis(const Scale& s, const Ticks& t, std::string title) {
  Axis a{s, t.values, {}, std::move(title)};
  for (const double v : t.values) a.labels.push_back(tick_label(v, t.step));
  return a;
}

/// Grid, frame, ticks and labels of a plot area.
void draw_axes(Svg& svg, const Rect& r, const Axis& x, const Axis& y) {
  svg.add("<g class=\"axes\" font-size=\"12\" fill=\"{}\">\n", kInk);
  for (const double v : x.ticks) {
    const double px = x.scale(v);
    svg.add("<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"{3}\"/>\n", px, r.y, r.y + r.h,
            kGrid);
  }
  for (const double v : y.ticks) {
    const double py = y.scale(v);
    svg.add("<line x1=\"{1:.1f}\" y1=\"{0:.1f}\" x2=\"{2:.1f}\" y2=\"{0:.1f}\" stroke=\"{3}\"/>\n", py, r.x, r.x + r.w,
            kGrid);
  }
  svg.add("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"none\" stroke=\"{}\"/>\n", r.x,
          r.y, r.w, r.h, kInk);
  for (std::size_t i = 0; i < x.ticks.size(); ++i) {
    const double px = x.scale(x.ticks[i]);
    svg.add("<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"{3}\"/>\n", px, r.y + r.h,
            r.y + r.h + 5, kInk);
    svg.add("<text class=\"tick-label x\" x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{}</text>\n", px,
            r.y + r.h + 19, esc(x.labels[i]));
  }
  for (std::size_t i = 0; i < y.ticks.size(); ++i) {
    const double py = y.scale(y.ticks[i]);
    svg.add("<line x1=\"{1:.1f}\" y1=\"{0:.1f}\" x2=\"{2:.1f}\" y2=\"{0:.1f}\" stroke=\"{3}\"/>\n", py, r.x - 5, r.x,
            kInk);
    svg.add("<text class=\"tick-label y\" x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"end\">{}</text>\n", r.x - 8, py + 4,
            esc(y.labels[i]));
  }
  svg.add("<text class=\"axis-label\" x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\" "
          "font-size=\"13\">{}</text>\n",
          r.x + r.w / 2, r.y + r.h + 40, esc(x.title));
  const double ly = r.y + r.h / 2;
  const double lx = r.x - 52;
  svg.add("<text class=\"axis-label\" x=\"{0:.1f}\" y=\"{1:.1f}\" text-anchor=\"middle\" font-size=\"13\" "
          "transform=\"rotate(-90 {0:.1f} {1:.1f})\">{2}</text>\n",
          lx, ly, esc(y.title));
  svg.add("</g>\n");
}

void clip_rect(Svg& svg, std::string_view id, const Rect& r) {
  svg.add("<clipPath id=\"{}\"><rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\"/></clipPath>\n", id,
          r.x, r.y, r.w, r.h);
}

/// A smooth path through equally spaced samples: a cubic Hermite spline written as Bézier segments.
/// It is Catmull–Rom, except that the tangents come from the five-point central difference where
/// there are neighbours enough: with ~10 samples a cycle the three-point tangent of plain
/// Catmull–Rom is 6.5 % short for a sinusoid and bends visibly at every sample; this one is 0.5 %.
std::string smooth_path(const std::vector<std::array<double, 2>>& p) {
  std::string d;
  auto out = std::back_inserter(d);
  if (p.empty()) return d;
  const std::size_t n = p.size();
  auto tangent = [&](std::size_t i, int k) {  // d p / d(sample index)
    if (n < 2) return 0.0;
    if (i == 0) return p[1][k] - p[0][k];
    if (i == n - 1) return p[n - 1][k] - p[n - 2][k];
    if (i < 2 || i + 2 >= n) return 0.5 * (p[i + 1][k] - p[i - 1][k]);
    return (8.0 * (p[i + 1][k] - p[i - 1][k]) - (p[i + 2][k] - p[i - 2][k])) / 12.0;
  };
  fmt::format_to(out, "M{:.2f},{:.2f}", p[0][0], p[0][1]);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    fmt::format_to(out, " C{:.2f},{:.2f} {:.2f},{:.2f} {:.2f},{:.2f}", p[i][0] + tangent(i, 0) / 3.0,
                   p[i][1] + tangent(i, 1) / 3.0, p[i + 1][0] - tangent(i + 1, 0) / 3.0,
                   p[i + 1][1] - tangent(i + 1, 1) / 3.0, p[i + 1][0], p[i + 1][1]);
  }
  return d;
}

void panel_title(Svg& svg, double x, double y, std::string_view text) {
  svg.add("<text class=\"panel-title\" x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"15\" font-weight=\"bold\" "
          "fill=\"{}\">{}</text>\n",
          x, y, kInk, esc(text));
}

void draw_angles(Svg& svg, const Trace& tr, const Window& w, const Rect& panel) {
  const Rect r{panel.x + 72, panel.y + 30, panel.w - 72 - 190, panel.h - 30 - 52};
  const auto& s = tr.tail;

  // Samples in the window and a few more on each side, so the curves run through the edges (they
  // are clipped there) with the same tangents as everywhere else.
  std::size_t i0 = 0;
  while (i0 + 1 < s.size() && s[i0 + 1].t < w.t0) ++i0;
  i0 = i0 >= 2 ? i0 - 2 : 0;
  std::size_t i1 = i0;
  while (i1 + 1 < s.size() && s[i1].t <= w.t1) ++i1;
  i1 = std::min(i1 + 2, s.size() - 1);
  const std::size_t count = i1 - i0 + 1;
  const std::size_t stride = std::max<std::size_t>(1, count / 2000);  // enough for a smooth curve

  const double span = w.t1 - w.t0;
  const double x_end = w.flapping ? w.cycles * 360.0 : span;
  auto x_of = [&](double t) { return w.flapping ? (t - w.t0) / span * 360.0 * w.cycles : t - w.t0; };

  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (std::size_t i = i0; i <= i1; ++i) {
    if (s[i].t < w.t0 - 1e-12 || s[i].t > w.t1 + 1e-12) continue;
    for (const double a : s[i].a) {
      lo = std::min(lo, a);
      hi = std::max(hi, a);
    }
  }
  if (!std::isfinite(lo)) lo = hi = s[i0].a[1];
  if (hi - lo < 2.0) {
    const double mid = 0.5 * (lo + hi);
    lo = mid - 1.0;
    hi = mid + 1.0;
  }
  const double y_step = nice_step((hi - lo) / std::max(3.0, r.h / 55.0));
  lo = std::floor(lo / y_step + 1e-9) * y_step;  // round the range out to whole ticks
  hi = std::ceil(hi / y_step - 1e-9) * y_step;
  const Ticks yt = ticks_with_step(lo, hi, y_step);

  const Scale sx{0.0, x_end, r.x, r.x + r.w};
  const Scale sy{lo, hi, r.y + r.h, r.y};

  Axis x_axis;
  if (w.flapping) {
    const double step = w.cycles <= 3.0 ? 90.0 : w.cycles <= 8.0 ? 180.0 : 360.0 * std::ceil(w.cycles / 8.0);
    std::vector<double> xt;
    for (double v = 0.0; v <= x_end + 1e-9; v += step) xt.push_back(v);
    x_axis = {sx, xt, {}, "cycle phase (°), 0° = top of the stroke (maximum of θγ)"};
    for (const double v : xt) x_axis.labels.push_back(fmt::format("{:.0f}", v));
  } else {
    x_axis = make_axis(sx, nice_ticks(0.0, x_end, r.w / 90.0), fmt::format("time since t = {:.3f} s (s)", w.t0));
  }
  const Axis y_axis = make_axis(sy, yt, "angle (°)");

  svg.add("<g id=\"angles\">\n");
  svg.add("<defs>");
  clip_rect(svg, "clip-angles", r);
  svg.add("</defs>\n");
  std::string title;
  if (w.flapping) {
    const bool whole = std::abs(w.cycles - std::round(w.cycles)) < 1e-9;
    title = fmt::format("Maneuvering angles, last {} flapping cycle{} (t = {:.3f}–{:.3f} s), {:.1f} Hz",
                        whole ? fmt::format("{:.0f}", w.cycles) : fmt::format("{:.2f}", w.cycles),
                        std::abs(w.cycles - 1.0) < 1e-9 ? "" : "s", w.t0, w.t1, w.frequency_hz);
  } else {
    title = fmt::format("Maneuvering angles, last {:.2f} s (t = {:.3f}–{:.3f} s): no flapping", span, w.t0, w.t1);
  }
  if (!tr.shown.empty()) title = fmt::format("{}: {}", tr.shown, title);
  panel_title(svg, r.x, panel.y + 16, title);
  draw_axes(svg, r, x_axis, y_axis);

  if (w.flapping) {  // cycle boundaries
    for (int c = 1; c < static_cast<int>(std::ceil(w.cycles - 1e-9)); ++c) {
      const double px = sx(360.0 * c);
      svg.add("<line class=\"cycle-boundary\" x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" "
              "stroke=\"#888\" "
              "stroke-dasharray=\"5 4\"/>\n",
              px, r.y, r.y + r.h);
    }
  }

  svg.add("<g clip-path=\"url(#clip-angles)\" fill=\"none\" stroke-width=\"2\" stroke-linejoin=\"round\">\n");
  for (int a = 0; a < kAngleCount; ++a) {
    std::vector<std::array<double, 2>> pts;
    for (std::size_t i = i0; i <= i1; i += stride) pts.push_back({sx(x_of(s[i].t)), sy(s[i].a[a])});
    if ((i1 - i0) % stride != 0) pts.push_back({sx(x_of(s[i1].t)), sy(s[i1].a[a])});
    svg.add("<path class=\"angle-curve\" data-angle=\"{}\" stroke=\"{}\" d=\"{}\"/>\n", kColNames[kBeta + a],
            kAngles[a].colour, smooth_path(pts));
  }
  svg.add("</g>\n");

  // Legend, to the right of the plot.
  const double lx = r.x + r.w + 22;
  double ly = r.y + 14;
  svg.add("<g id=\"legend\" font-size=\"14\" fill=\"{}\">\n", kInk);
  for (int a = 0; a < kAngleCount; ++a) {
    svg.add("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" "
            "stroke-width=\"2.5\"/>\n",
            lx, ly - 4, lx + 26, ly - 4, kAngles[a].colour);
    svg.add("<text class=\"legend-entry\" x=\"{:.1f}\" y=\"{:.1f}\">θ<tspan font-size=\"10\" dy=\"4\">{}</tspan>"
            "<tspan dy=\"-4\" dx=\"5\">{}</tspan></text>\n",
            lx + 34, ly, kAngles[a].symbol, esc(kAngles[a].name));
    ly += 24;
  }
  svg.add("</g>\n</g>\n");
}

enum class View { kTop, kSide };

// An SVG path's d for points seen in one view: x across, coordinate `vk` (1: y, top view; 2: z,
// side view) up.
template <class Points>
std::string view_polyline(const Points& pts, const Scale& sx, const Scale& sy, int vk) {
  std::string d;
  auto out = std::back_inserter(d);
  for (std::size_t i = 0; i < pts.size(); ++i)
    fmt::format_to(out, "{}{:.1f},{:.1f}", i == 0 ? "M" : " L", sx(pts[i][0]), sy(pts[i][vk]));
  return d;
}

/// A colour for each of n butterflies, told apart however many they are: hues a golden angle
/// apart (so neighbours in the flock's order are far apart on the wheel), at three lightnesses
/// in turn, of equal chroma in OKLCH (a perceptual space: no hue stands out or fades), dark enough
/// to read on white.
std::vector<std::string> flock_palette(std::size_t n) {
  constexpr std::array<double, 3> kLightness = {0.52, 0.66, 0.40};
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n; ++i) {
    const double h = (35.0 + 137.50776405 * static_cast<double>(i)) * std::numbers::pi / 180.0;
    const double L = kLightness[i % kLightness.size()];
    std::array<double, 3> rgb{};
    for (double c = 0.15;; c -= 0.01) {  // the most chroma in the sRGB gamut
      const double a = c * std::cos(h), b = c * std::sin(h);
      const double l = std::pow(L + 0.3963377774 * a + 0.2158037573 * b, 3);
      const double m = std::pow(L - 0.1055613458 * a - 0.0638541728 * b, 3);
      const double s = std::pow(L - 0.0894841775 * a - 1.2914855480 * b, 3);
      rgb = {4.0767416621 * l - 3.3077115913 * m + 0.2309699292 * s,
             -1.2684380046 * l + 2.6097574011 * m - 0.3413193965 * s,
             -0.0041960863 * l - 0.7034186147 * m + 1.7076147010 * s};
      if (c <= 0.0 || std::all_of(rgb.begin(), rgb.end(), [](double x) { return x >= 0.0 && x <= 1.0; })) break;
    }
    std::array<int, 3> byte{};
    for (int k = 0; k < 3; ++k) {
      const double x = std::clamp(rgb[k], 0.0, 1.0);
      const double g = x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1.0 / 2.4) - 0.055;  // sRGB's curve
      byte[k] = static_cast<int>(std::lround(255.0 * g));
    }
    std::string hex = fmt::format("#{:02X}{:02X}{:02X}", byte[0], byte[1], byte[2]);
    // Rounding to bytes could make two of a large flock the same: nudge the later one.
    while (std::find(out.begin(), out.end(), hex) != out.end()) {
      byte[2] = (byte[2] + 7) % 256;
      hex = fmt::format("#{:02X}{:02X}{:02X}", byte[0], byte[1], byte[2]);
    }
    out.push_back(std::move(hex));
  }
  return out;
}

// The path the butterfly was told to follow, under its track: a wide pale band (about the distance
// that counts as on the path) with the curve's centre line, and its anchors numbered.
void draw_guide(Svg& svg, const PlotOptions& o, const Scale& sx, const Scale& sy, int vk) {
  if (o.guide.empty()) return;
  const std::string d = view_polyline(o.guide, sx, sy, vk);
  svg.add("<g class=\"guide-path\"><path fill=\"none\" stroke=\"#f2c14e\" stroke-width=\"9\" stroke-opacity=\"0.35\" "
          "stroke-linejoin=\"round\" stroke-linecap=\"round\" d=\"{0}\"/><path fill=\"none\" stroke=\"#b8860b\" "
          "stroke-width=\"1.2\" stroke-dasharray=\"6 3\" d=\"{0}\"/></g>\n",
          d);
  for (std::size_t k = 0; k < o.guide_marks.size(); ++k) {
    const double px = sx(o.guide_marks[k][0]), py = sy(o.guide_marks[k][vk]);
    svg.add("<g class=\"path-anchor\"><circle cx=\"{0:.1f}\" cy=\"{1:.1f}\" r=\"8\" fill=\"white\" "
            "fill-opacity=\"0.9\" stroke=\"#b8860b\" stroke-width=\"1.3\"/><text x=\"{0:.1f}\" y=\"{2:.1f}\" "
            "font-size=\"10\" text-anchor=\"middle\" fill=\"#7a5a00\">{3}</text></g>\n",
            px, py, py + 3.5, k + 1);
  }
}

void draw_view(Svg& svg, const Trace& tr, View view, const Rect& panel, const PlotOptions& o) {
  const Rect r{panel.x + 72, panel.y + 30, panel.w - 72 - 16, panel.h - 30 - 52};
  const int vk = view == View::kTop ? 1 : 2;  // vertical data axis: y or z
  const std::string_view id = view == View::kTop ? "top-view" : "side-view";
  const bool flock = !tr.shown.empty();

  // Data bounds over the trajectory and the keypoints, padded; then equal aspect in the plot area.
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  auto grow = [&](const P3& p) {
    x0 = std::min(x0, p[0]);
    x1 = std::max(x1, p[0]);
    y0 = std::min(y0, p[vk]);
    y1 = std::max(y1, p[vk]);
  };
  for (const Flight& f : tr.flights)
    for (const auto& p : f.path) grow(p);
  for (const auto& p : tr.keypoints) grow(p);
  for (const auto& p : o.guide) grow(p);
  const double extent = std::max({x1 - x0, y1 - y0, 0.2});
  const double pad = 0.06 * extent;
  double dx = std::max(x1 - x0, 1e-9) + 2 * pad;
  double dy = std::max(y1 - y0, 1e-9) + 2 * pad;
  const double scale = std::min(r.w / dx, r.h / dy);  // px per metre, same on both axes
  dx = r.w / scale;
  dy = r.h / scale;
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  const Scale sx{cx - dx / 2, cx + dx / 2, r.x, r.x + r.w};
  const Scale sy{cy - dy / 2, cy + dy / 2, r.y + r.h, r.y};
  // One tick step for both axes, so the grid is square.
  const double step = nice_step(std::max(dx / std::max(2.0, r.w / 75.0), dy / std::max(2.0, r.h / 55.0)));
  const Axis x_axis = make_axis(sx, ticks_with_step(sx.d0, sx.d1, step), "x (m)");
  const Axis y_axis =
      make_axis(sy, ticks_with_step(sy.d0, sy.d1, step), view == View::kTop ? "y (m)" : "altitude z (m)");

  svg.add("<g id=\"{}\">\n<defs>", id);
  clip_rect(svg, fmt::format("clip-{}", id), r);
  svg.add("</defs>\n");
  panel_title(svg, r.x, panel.y + 16,
              fmt::format("{}{}", view == View::kTop ? "Top view (x–y)" : "Side view (x–z)",
                          flock ? fmt::format(", {} butterflies", tr.flights.size()) : std::string()));

  // Marker legend, right-aligned on the title line.
  {
    const double ty = panel.y + 16;
    double lx = r.x + r.w - 215;
    svg.add("<g class=\"marker-legend\" font-size=\"12\" fill=\"{}\">\n", kInk);
    // A flock's markers are in each butterfly's colour: the legend's in grey.
    svg.add("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"5\" fill=\"{}\" stroke=\"white\"/>\n", lx, ty - 4,
            flock ? "#888888" : "#2ca02c");
    svg.add("<text x=\"{:.1f}\" y=\"{:.1f}\">start</text>\n", lx + 9, ty);
    lx += 55;
    svg.add("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"10\" height=\"10\" fill=\"{}\" stroke=\"white\"/>\n", lx - 5,
            ty - 9, flock ? "#888888" : "#d62728");
    svg.add("<text x=\"{:.1f}\" y=\"{:.1f}\">end</text>\n", lx + 9, ty);
    lx += 48;
    svg.add("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"7\" fill=\"white\" stroke=\"{}\" stroke-width=\"1.2\"/>\n", lx,
            ty - 4, kInk);
    svg.add("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"9\" text-anchor=\"middle\">n</text>\n", lx, ty - 1);
    svg.add("<text x=\"{:.1f}\" y=\"{:.1f}\">{} n</text>\n", lx + 11, ty, o.guide.empty() ? "keypoint" : "path point");
    svg.add("</g>\n");
  }

  draw_axes(svg, r, x_axis, y_axis);

  svg.add("<g clip-path=\"url(#clip-{})\">\n", id);
  if (view == View::kSide && sy.d0 < 0.0 && sy.d1 > 0.0) {  // the ground
    svg.add("<line class=\"ground\" x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" "
            "stroke=\"#8c6d46\" "
            "stroke-width=\"1.5\" stroke-dasharray=\"8 4\"/>\n",
            r.x, sy(0.0), r.x + r.w);
    svg.add("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"11\" fill=\"#8c6d46\">ground z = 0</text>\n", r.x + 6,
            sy(0.0) - 5);
  }
  draw_guide(svg, o, sx, sy, vk);
  const auto colours = flock_palette(tr.flights.size());
  for (std::size_t i = 0; i < tr.flights.size(); ++i) {
    const std::string d = view_polyline(tr.flights[i].path, sx, sy, vk);
    if (!flock) {
      svg.add("<path class=\"trajectory\" fill=\"none\" stroke=\"#3b6ea8\" stroke-width=\"1.4\" "
              "stroke-linejoin=\"round\" "
              "stroke-linecap=\"round\" stroke-opacity=\"0.9\" d=\"{}\"/>\n",
              d);
      continue;
    }
    // One colour a butterfly; the one whose angles and servos are drawn a little bolder.
    const bool shown = tr.flights[i].butterfly == tr.shown;
    svg.add("<path class=\"trajectory flock-path\" data-butterfly=\"{}\" fill=\"none\" stroke=\"{}\" "
            "stroke-width=\"{}\" stroke-linejoin=\"round\" stroke-linecap=\"round\" stroke-opacity=\"0.9\" "
            "d=\"{}\"/>\n",
            esc(tr.flights[i].butterfly), colours[i], shown ? "2.2" : "1.2", d);
  }
  // With a guide the targets ride its curve: its anchors are numbered instead.
  for (std::size_t k = 0; o.guide.empty() && !tr.target_rides_a_path() && k < tr.keypoints.size(); ++k) {
    const double px = sx(tr.keypoints[k][0]), py = sy(tr.keypoints[k][vk]);
    svg.add("<g class=\"keypoint\"><circle cx=\"{0:.1f}\" cy=\"{1:.1f}\" r=\"10\" fill=\"white\" "
            "fill-opacity=\"0.9\" "
            "stroke=\"{3}\" stroke-width=\"1.5\"/><text x=\"{0:.1f}\" y=\"{2:.1f}\" font-size=\"11\" "
            "font-weight=\"bold\" "
            "text-anchor=\"middle\" fill=\"{3}\">{4}</text></g>\n",
            px, py, py + 4, kInk, k + 1);
  }
  for (std::size_t i = 0; i < tr.flights.size(); ++i) {
    // A flock's starts and ends in each butterfly's colour, smaller: 24 of them must not hide the paths.
    const P3& a = tr.flights[i].path.front();
    const P3& b = tr.flights[i].path.back();
    const std::string_view start_fill = flock ? std::string_view(colours[i]) : "#2ca02c";
    const std::string_view end_fill = flock ? std::string_view(colours[i]) : "#d62728";
    const double rs = flock ? 4.0 : 6.0, re = flock ? 7.0 : 11.0;
    svg.add("<circle class=\"start\" cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{}\" fill=\"{}\" stroke=\"white\" "
            "stroke-width=\"1.5\"/>\n",
            sx(a[0]), sy(a[vk]), rs, start_fill);
    svg.add("<rect class=\"end\" x=\"{:.1f}\" y=\"{:.1f}\" width=\"{}\" height=\"{}\" fill=\"{}\" "
            "stroke=\"white\" "
            "stroke-width=\"1.5\"/>\n",
            sx(b[0]) - re / 2, sy(b[vk]) - re / 2, re, re, end_fill);
  }
  svg.add("</g>\n</g>\n");
}

// ---------------------------------------------------------------------------------------------
// The servo panels: what the servos were sent and did, and the limiter's scales

/// The joint groups the servo panels draw, by the angle a joint's name says it follows.
struct ServoGroup {
  std::string_view id;
  std::string_view title;
  std::vector<std::size_t> joints;
};

std::vector<ServoGroup> servo_groups(const ServoTrace& st) {
  std::vector<ServoGroup> g = {{"servo-flaps", "Flaps", {}},
                               {"servo-feather-sweep", "Feather and sweep", {}},
                               {"servo-thorax-abdomen", "Thorax and abdomen", {}},
                               {"servo-other", "Other joints", {}}};
  for (std::size_t j = 0; j < st.joints.size(); ++j) {
    if (j < st.present.size() && !st.present[j]) continue;  // a joint the butterfly drawn lacks
    const auto a = angle_by_name(st.joints[j]);
    const std::size_t k = !a                                                        ? 3
                          : *a == flight::Angle::gamma                              ? 0
                          : (*a == flight::Angle::zeta || *a == flight::Angle::psi) ? 1
                                                                                    : 2;
    g[k].joints.push_back(j);
  }
  std::erase_if(g, [](const ServoGroup& x) { return x.joints.empty(); });
  return g;
}

/// How many panels the servo side adds below the views.
int servo_panel_count(const ServoTrace& st) {
  return static_cast<int>(servo_groups(st).size()) + (st.has_scales ? 1 : 0);
}

constexpr std::array<std::string_view, 6> kJointColours = {"#0072B2", "#D55E00", "#009E73",
                                                           "#CC79A7", "#E69F00", "#56B4E9"};

/// The last kServoWindowS of running (of the trace's end when it never runs in the tail).
std::pair<double, double> servo_window(const ServoTrace& st) {
  double end = st.tail.back().t;
  for (auto it = st.tail.rbegin(); it != st.tail.rend(); ++it) {
    if (it->running) {
      end = it->t;
      break;
    }
  }
  const double start = std::max(st.tail.front().t, end - kServoWindowS);
  return {start, end > start ? end : start + 1e-3};
}

void draw_servo_group(Svg& svg, const ServoTrace& st, const ServoGroup& g, const Rect& panel, std::string_view who) {
  const Rect r{panel.x + 72, panel.y + 30, panel.w - 72 - 190, panel.h - 30 - 52};
  const auto [t0, t1] = servo_window(st);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& s : st.tail) {
    if (s.t < t0 || s.t > t1) continue;
    for (const std::size_t j : g.joints) {
      for (const double v : {s.cmd[j], s.fb[j]}) {
        if (std::isnan(v)) continue;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  }
  if (!std::isfinite(lo)) lo = hi = 0.0;
  if (hi - lo < 2.0) {
    const double mid = 0.5 * (lo + hi);
    lo = mid - 1.0;
    hi = mid + 1.0;
  }
  const double y_step = nice_step((hi - lo) / std::max(3.0, r.h / 40.0));
  lo = std::floor(lo / y_step + 1e-9) * y_step;
  hi = std::ceil(hi / y_step - 1e-9) * y_step;
  const Scale sx{0.0, t1 - t0, r.x, r.x + r.w};
  const Scale sy{lo, hi, r.y + r.h, r.y};
  svg.add("<g id=\"{}\">\n<defs>", g.id);
  clip_rect(svg, fmt::format("clip-{}", g.id), r);
  svg.add("</defs>\n");
  panel_title(svg, r.x, panel.y + 16,
              fmt::format("{}{}: servo command (solid) and feedback (dashed), t = {:.2f}–{:.2f} s", who, g.title, t0,
                          t1));
  draw_axes(svg, r, make_axis(sx, nice_ticks(0.0, t1 - t0, r.w / 90.0), fmt::format("time since t = {:.3f} s (s)", t0)),
            make_axis(sy, ticks_with_step(lo, hi, y_step), "joint (°)"));
  svg.add("<g clip-path=\"url(#clip-{})\" fill=\"none\" stroke-linejoin=\"round\">\n", g.id);
  for (std::size_t k = 0; k < g.joints.size(); ++k) {
    const std::size_t j = g.joints[k];
    for (const bool fb : {false, true}) {
      std::string d;
      auto out = std::back_inserter(d);
      bool pen_down = false;
      for (const auto& s : st.tail) {
        if (s.t < t0 || s.t > t1) continue;
        const double v = fb ? s.fb[j] : s.cmd[j];
        if (std::isnan(v)) {
          pen_down = false;
          continue;
        }
        fmt::format_to(out, "{}{:.1f},{:.1f}", pen_down ? " L" : (d.empty() ? "M" : " M"), sx(s.t - t0), sy(v));
        pen_down = true;
      }
      if (d.empty()) continue;
      svg.add("<path class=\"servo-{}\" data-joint=\"{}\" stroke=\"{}\" stroke-width=\"{}\"{} d=\"{}\"/>\n",
              fb ? "fb" : "cmd", esc(st.joints[j]), kJointColours[k % kJointColours.size()], fb ? "1.3" : "1.8",
              fb ? " stroke-dasharray=\"5 3\"" : "", d);
    }
  }
  svg.add("</g>\n");
  const double lx = r.x + r.w + 22;
  double ly = r.y + 14;
  svg.add("<g class=\"servo-legend\" font-size=\"13\" fill=\"{}\">\n", kInk);
  for (std::size_t k = 0; k < g.joints.size(); ++k) {
    svg.add("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"2.5\"/>\n", lx,
            ly - 4, lx + 22, ly - 4, kJointColours[k % kJointColours.size()]);
    svg.add("<text class=\"legend-entry\" x=\"{:.1f}\" y=\"{:.1f}\">{}</text>\n", lx + 28, ly,
            esc(st.joints[g.joints[k]]));
    ly += 20;
  }
  svg.add("</g>\n</g>\n");
}

void draw_limiter(Svg& svg, const ServoTrace& st, const Rect& panel, std::string_view who) {
  const Rect r{panel.x + 72, panel.y + 30, panel.w - 72 - 190, panel.h - 30 - 52};
  const double t0 = st.scales.front().t;
  const double t1 = std::max(st.scales.back().t, t0 + 1e-3);
  double hi = 1.0;
  for (const auto& b : st.scales) hi = std::max({hi, b.tempo_hi, b.amp_hi});
  hi = std::ceil(hi * 10.0 - 1e-9) / 10.0;
  const Scale sx{t0, t1, r.x, r.x + r.w};
  const Scale sy{0.0, hi, r.y + r.h, r.y};
  svg.add("<g id=\"limiter\">\n<defs>");
  clip_rect(svg, "clip-limiter", r);
  svg.add("</defs>\n");
  panel_title(svg, r.x, panel.y + 16,
              fmt::format("{}Motion limiter: tempo and amplitude scales (range per stretch of time)", who));
  draw_axes(svg, r, make_axis(sx, nice_ticks(t0, t1, r.w / 90.0), "time (s)"),
            make_axis(sy, nice_ticks(0.0, hi, std::max(3.0, r.h / 40.0)), "scale"));
  svg.add("<g clip-path=\"url(#clip-limiter)\">\n");
  const std::array<std::pair<std::string_view, std::string_view>, 2> series = {
      {{"tempo", "#0072B2"}, {"amplitude", "#D55E00"}}};
  for (int k = 0; k < 2; ++k) {
    // The band from each bucket's lowest to its highest: a dip to zero in one tick shows.
    std::string d;
    auto out = std::back_inserter(d);
    for (std::size_t i = 0; i < st.scales.size(); ++i) {
      const auto& b = st.scales[i];
      fmt::format_to(out, "{}{:.1f},{:.1f}", i == 0 ? "M" : " L", sx(b.t), sy(k == 0 ? b.tempo_hi : b.amp_hi));
    }
    for (std::size_t i = st.scales.size(); i-- > 0;) {
      const auto& b = st.scales[i];
      fmt::format_to(out, " L{:.1f},{:.1f}", sx(b.t), sy(k == 0 ? b.tempo_lo : b.amp_lo));
    }
    svg.add("<path class=\"limiter-scale\" data-scale=\"{}\" fill=\"{}\" fill-opacity=\"0.35\" stroke=\"{}\" "
            "stroke-width=\"1\" d=\"{} Z\"/>\n",
            series[k].first, series[k].second, series[k].second, d);
  }
  svg.add("</g>\n");
  const double lx = r.x + r.w + 22;
  double ly = r.y + 14;
  svg.add("<g class=\"limiter-legend\" font-size=\"13\" fill=\"{}\">\n", kInk);
  for (const auto& [name, colour] : series) {
    svg.add("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"22\" height=\"10\" fill=\"{}\" fill-opacity=\"0.6\"/>\n", lx,
            ly - 9, colour);
    svg.add("<text class=\"legend-entry\" x=\"{:.1f}\" y=\"{:.1f}\">{}</text>\n", lx + 28, ly, name);
    ly += 20;
  }
  svg.add("</g>\n</g>\n");
}

/// The servo panels, one above the other in `area`.
void draw_servo_panels(Svg& svg, const ServoTrace& st, const Rect& area, std::string_view who) {
  const int n = servo_panel_count(st);
  if (n == 0) return;
  const double h = area.h / n;
  double y = area.y;
  if (!st.tail.empty()) {
    for (const auto& g : servo_groups(st)) {
      draw_servo_group(svg, st, g, Rect{area.x, y, area.w, h}, who);
      y += h;
    }
  }
  if (st.has_scales) draw_limiter(svg, st, Rect{area.x, y, area.w, h}, who);
}

constexpr double kFlockEntryW = 110.0, kFlockRowH = 20.0;

/// The height of the flock's legend at width W (0 without a flock).
double flock_legend_height(const Trace& tr, double W) {
  if (tr.shown.empty()) return 0.0;
  const auto per_row = std::max<std::size_t>(1, static_cast<std::size_t>((W - 144.0) / kFlockEntryW));
  const std::size_t rows = (tr.flights.size() + per_row - 1) / per_row;
  return 34.0 + kFlockRowH * static_cast<double>(rows);
}

/// The flock's legend, below the views: each butterfly's colour and name, in the flock's order.
void draw_flock_legend(Svg& svg, const Trace& tr, const Rect& area) {
  if (tr.shown.empty()) return;
  const auto colours = flock_palette(tr.flights.size());
  const double x0 = area.x + 72;
  const auto per_row = std::max<std::size_t>(1, static_cast<std::size_t>((area.w - 144.0) / kFlockEntryW));
  svg.add("<g id=\"flock-legend\" font-size=\"12\" fill=\"{}\">\n", kInk);
  panel_title(svg, x0, area.y + 16,
              fmt::format("The flock: {} butterflies, one colour each (the bold one, {}, is drawn above and below)",
                          tr.flights.size(), tr.shown));
  for (std::size_t i = 0; i < tr.flights.size(); ++i) {
    const std::size_t row = i / per_row, column = i % per_row;  // the legend's grid, row by row
    const double x = x0 + kFlockEntryW * static_cast<double>(column);
    const double y = area.y + 34 + kFlockRowH * static_cast<double>(row);
    svg.add("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"{}\"/>\n", x,
            y - 4, x + 22, y - 4, colours[i], tr.flights[i].butterfly == tr.shown ? "4" : "2.5");
    svg.add("<text class=\"flock-entry\" data-butterfly=\"{0}\" x=\"{1:.1f}\" y=\"{2:.1f}\">{0}</text>\n",
            esc(tr.flights[i].butterfly), x + 28, y);
  }
  svg.add("</g>\n");
}

std::string render(const Trace& tr, const Window& w, const std::string& title, const PlotOptions& o) {
  // The layout is drawn in user units at least 1200 × 900 (the default size) and the viewBox scales
  // it to the requested pixels, so a smaller picture is the same figure, only smaller.
  const int servo_panels = servo_panel_count(tr.servo);
  const double legend_base_h = flock_legend_height(tr, std::max(1200.0, static_cast<double>(o.width_px)));
  const double base_h = 900.0 + kServoPanelHeight * servo_panels + legend_base_h;
  const int height_px = o.height_px > 0 ? o.height_px : static_cast<int>(base_h);
  const double zoom = std::min(o.width_px / 1200.0, height_px / base_h);
  const double W = std::round(o.width_px / zoom), H = std::round(height_px / zoom);
  Svg svg;
  svg.add("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
  svg.add("<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} "
          "{}\" "
          "font-family=\"{}\">\n",
          o.width_px, height_px, W, H, kFont);
  svg.add("<title>{}</title>\n", esc(title));
  svg.add("<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
  svg.add("<text class=\"title\" x=\"{:.1f}\" y=\"30\" font-size=\"20\" font-weight=\"bold\" "
          "text-anchor=\"middle\" "
          "fill=\"{}\">{}</text>\n",
          W / 2, kInk, esc(title));
  const double duration = tr.t_last - tr.t_first;
  const double dt_ms = 1e3 * duration / static_cast<double>(tr.rows - 1);
  svg.add("<text class=\"subtitle\" x=\"{:.1f}\" y=\"52\" font-size=\"13\" text-anchor=\"middle\" fill=\"#555\">"
          "{}{} rows, {:.2f} s at Δt = {:.3g} ms; max speed {:.2f} m/s; {}</text>\n",
          W / 2,
          tr.shown.empty()
              ? std::string()
              : fmt::format("a flock of {} butterflies; angles and servos of {}: ", tr.flights.size(), tr.shown),
          tr.rows, duration, dt_ms, tr.max_speed,
          !o.guide.empty() ? fmt::format("a path through {} points", o.guide_marks.size())
          : tr.target_rides_a_path()
              ? std::string("a target riding a path (--config draws it)")
              : fmt::format("{} keypoint{}", tr.keypoints.size(), tr.keypoints.size() == 1 ? "" : "s"));

  const double top = 64;
  const double servo_h = H * (kServoPanelHeight * servo_panels) / base_h;
  const double legend_h = H * legend_base_h / base_h;
  const double avail = H - top - servo_h - legend_h;
  const double top_h = std::round(0.44 * avail);
  draw_angles(svg, tr, w, Rect{0, top, W, top_h});
  draw_view(svg, tr, View::kTop, Rect{0, top + top_h, W / 2, avail - top_h}, o);
  draw_view(svg, tr, View::kSide, Rect{W / 2, top + top_h, W / 2, avail - top_h}, o);
  draw_flock_legend(svg, tr, Rect{0, top + avail, W, legend_h});
  draw_servo_panels(svg, tr.servo, Rect{0, top + avail + legend_h, W, servo_h},
                    tr.shown.empty() ? std::string() : tr.shown + ": ");
  svg.add("</svg>\n");
  return std::move(svg.str());
}

}  // namespace

namespace {
void check_options(const PlotOptions& opts) {
  if (!(opts.cycles > 0.0) || opts.cycles > 1000.0)
    throw std::runtime_error(fmt::format("plot: cycles must be in (0, 1000], got {}", opts.cycles));
  if (opts.width_px < 600 || (opts.height_px != 0 && opts.height_px < 450) || opts.width_px > 20000 ||
      opts.height_px > 20000) {
    throw std::runtime_error(fmt::format("plot: image size {}×{} px is out of range (600×450 to 20000×20000)",
                                         opts.width_px, opts.height_px));
  }
}
}  // namespace

std::string plot_svg(std::istream& csv, const std::string& csv_path, const PlotOptions& opts) {
  check_options(opts);
  const Trace tr = read_trace(csv, csv_path, opts.butterfly);
  const Window w = find_window(tr, opts.cycles);
  const std::string title = opts.title.empty() ? fs::path(csv_path).filename().string() : opts.title;
  return render(tr, w, title, opts);
}

void set_plot_guide(PlotOptions& opts, const flight::PathParams& path) {
  opts.guide.clear();
  opts.guide_marks.clear();
  if (path.mode != flight::TargetMode::path) return;
  const flight::SampledSpline curve(path.spline, 0.05);
  for (const flight::Vec3& p : curve.samples()) opts.guide.push_back({p.x(), p.y(), p.z()});
  for (const flight::Vec3& p : flight::spline_anchors(path.spline)) opts.guide_marks.push_back({p.x(), p.y(), p.z()});
}

void plot_trace(const std::string& csv_path, const std::string& svg_path, const PlotOptions& opts) {
  check_options(opts);  // before the trace is opened: a bad option is the error to report
  std::error_code ec;
  if (fs::is_directory(csv_path, ec))
    throw std::runtime_error(fmt::format("plot: cannot read trace '{}': it is a directory", csv_path));
  std::ifstream in(csv_path, std::ios::binary);
  if (!in.is_open()) {
    const int err = errno;
    throw std::runtime_error(fmt::format("plot: cannot open trace '{}': {}", csv_path,
                                         err != 0 ? std::strerror(err) : "open failed"));
  }
  const std::string svg = plot_svg(in, csv_path, opts);
  // The SVG replaces its target by a rename: never over a device (--plot /dev/full replaced the
  // device node), a FIFO or a folder.
  const auto status = fs::status(svg_path, ec);
  if (fs::exists(status) && !fs::is_regular_file(status))
    throw std::runtime_error(fmt::format("plot: cannot write '{}': it exists and is not a regular file. Fix: name a "
                                         "new or an SVG file",
                                         svg_path));
  try {
    // A picture is made again from its trace: no .bak of the previous one.
    write_file_atomically(svg_path, svg, AtomicWriteOptions{.keep_backup = false});
  } catch (const AtomicWriteError& e) {
    throw std::runtime_error(fmt::format("plot: {}", e.what()));
  }
}

}  // namespace papilio::app
