#include "papilio/app/tools/motion.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include "papilio/app/tools/reversals.hpp"
#include "papilio/app/tools/trace_csv.hpp"

namespace papilio::app {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = std::numbers::pi;

// docs/motion.md gives the reasons for each of these.
constexpr double kHysteresisShare = 0.2;   // of a joint's p5–p95 range: what makes a reversal
constexpr double kHysteresisMinDeg = 0.5;  // ... never less (a still joint has none)
constexpr double kDipShare = 0.15;         // |v| under this share of the stroke's peak: a dip
constexpr double kRiseShare = 0.05;        // ... and back up by this share: a hesitation
constexpr int kLapPoints = 200;            // a lap resampled by arc length
constexpr long kMinCycles = 3;
constexpr double kGlideRegrowS = 1.0;  // after a glide, the stroke grows back for about a stroke

const std::string kCmd = "_cmd_deg";
const std::string kFb = "_fb_deg";

bool ends_with(std::string_view s, std::string_view tail) {
  return s.size() > tail.size() && s.substr(s.size() - tail.size()) == tail;
}

/// Linear-interpolation percentile of `v` (sorted in place), q in [0, 1]; NaN when empty.
double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

Spread spread(std::vector<double> v) { return {percentile(v, 0.05), percentile(v, 0.5), percentile(v, 0.95)}; }

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const std::size_t n = std::min(a.size(), b.size());
  if (n < 2) return kNaN;
  const double ma = std::accumulate(a.begin(), a.begin() + static_cast<long>(n), 0.0) / static_cast<double>(n);
  const double mb = std::accumulate(b.begin(), b.begin() + static_cast<long>(n), 0.0) / static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  // A side that does not vary (beyond rounding) correlates with nothing.
  if (saa <= 1e-24 * std::max(1.0, ma * ma) * static_cast<double>(n) ||
      sbb <= 1e-24 * std::max(1.0, mb * mb) * static_cast<double>(n))
    return kNaN;
  return sab / std::sqrt(saa * sbb);
}

/// Ranks 1..n, ties given their mean rank.
std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<std::size_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + j) + 1.0;
    for (std::size_t k = i; k <= j; ++k) r[order[k]] = mean_rank;
    i = j + 1;
  }
  return r;
}

Correlation correlate(const std::vector<double>& a, const std::vector<double>& b) {
  return {pearson(a, b), pearson(ranks(a), ranks(b))};
}

double wrap_deg(double d) {
  d = std::fmod(d + 180.0, 360.0);
  if (d < 0) d += 360.0;
  return d - 180.0;
}

/// A run of consecutive running rows, evenly spaced: [begin, end).
struct Segment {
  std::size_t begin = 0, end = 0;
};

/// The runs of rows where `keep` holds, split where rows were dropped.
std::vector<Segment> segments_of(const MotionTrace& tr, const std::vector<char>& keep, double dt) {
  std::vector<Segment> out;
  const std::size_t n = tr.t.size();
  std::size_t i = 0;
  while (i < n) {
    if (!keep[i]) {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    // A gap (dropped rows) ends a segment as a stop does: differences across it mean nothing.
    while (j < n && keep[j] && tr.t[j] - tr.t[j - 1] < 1.5 * dt) ++j;
    out.push_back({i, j});
    i = j;
  }
  return out;
}

std::vector<Segment> running_segments(const MotionTrace& tr, double dt) { return segments_of(tr, tr.running, dt); }

/// The running rows that flap: not in a glide, nor in the kGlideRegrowS after one while the stroke
/// grows back (docs/motion.md, "Glides"). Every running row without a gliding column.
std::vector<char> flapping_rows(const MotionTrace& tr) {
  std::vector<char> keep = tr.running;
  if (tr.gliding.empty()) return keep;
  double glide_end = -1e300;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (tr.gliding[i]) glide_end = tr.t[i];
    if (tr.gliding[i] || tr.t[i] - glide_end < kGlideRegrowS) keep[i] = 0;
  }
  return keep;
}

/// The reversals of one joint, segment by segment (none spans a stop).
std::vector<Reversal> joint_reversals(const MotionTrace& tr, const std::vector<Segment>& segs,
                                      const std::vector<double>& x, double delta) {
  std::vector<Reversal> out;
  for (const auto& s : segs) {
    const std::span<const double> ts(tr.t.data() + s.begin, s.end - s.begin);
    const std::span<const double> xs(x.data() + s.begin, s.end - s.begin);
    for (Reversal r : find_reversals(ts, xs, delta)) {
      r.index += s.begin;
      out.push_back(r);
    }
  }
  return out;
}

/// Which segment holds row i (segments are sorted); -1 for none.
int segment_of(const std::vector<Segment>& segs, std::size_t i) {
  for (std::size_t k = 0; k < segs.size(); ++k)
    if (i >= segs[k].begin && i < segs[k].end) return static_cast<int>(k);
  return -1;
}

/// The p5–p95 range of x over running rows.
double running_range(const MotionTrace& tr, const std::vector<double>& x) {
  std::vector<double> v;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (tr.running[i]) v.push_back(x[i]);
  std::vector<double> w = v;
  return percentile(v, 0.95) - percentile(w, 0.05);
}

/// One cycle of the reference: top to top, inside one segment.
struct Cycle {
  std::size_t i0 = 0, i1 = 0;  // the top samples
  double t0 = 0, t1 = 0;       // the refined top times
  bool follows_previous = false;
};

/// x at time t, linear between the rows either side (held beyond the ends).
double at(const MotionTrace& tr, const std::vector<double>& x, double t) {
  const auto hi = std::upper_bound(tr.t.begin(), tr.t.end(), t);
  if (hi == tr.t.begin()) return x.front();
  if (hi == tr.t.end()) return x.back();
  const auto i = static_cast<std::size_t>(hi - tr.t.begin()) - 1;
  const double u = (t - tr.t[i]) / (tr.t[i + 1] - tr.t[i]);
  return x[i] + u * (x[i + 1] - x[i]);
}

/// The mean of x over the running rows.
double running_mean(const MotionTrace& tr, const std::vector<double>& x) {
  double sum = 0.0;
  long n = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (tr.running[i]) {
      sum += x[i];
      ++n;
    }
  return n > 0 ? sum / static_cast<double>(n) : kNaN;
}

/// The phase (degrees, cosine convention: x = A cos(θ + p) + m gives p) of x over one cycle
/// [t0, t1], from where it crosses its mid-level m (its mean over the flight): going down at θ + p = 90°,
/// up at 270°, the two estimates averaged on the circle. θ runs from 0 to 2π over the cycle: the
/// trace's flap phase when it has one (so a tempo that changes inside the cycle moves no offset),
/// else time at the cycle's mean frequency. The crossings do not move when the stroke grows or
/// shrinks inside the cycle, which a fit of the fundamental would read as a phase shift of the
/// joints 90° from the flap (their stroke ends fall where the flap's stroke changes). NaN for a
/// joint that does not cross both ways.
double cycle_phase_deg(const MotionTrace& tr, const std::vector<double>& x, double mid, const Cycle& c) {
  const bool by_phase = !tr.flap_phase.empty();
  const double w = 2.0 * kPi / (c.t1 - c.t0);
  // The flap phase as it is (the reference's crossings are read in it too, so where the cycle's
  // top falls in it cancels out); time scaled to one turn over the cycle.
  const double phase0 = by_phase ? at(tr, tr.flap_phase, c.t0) : 0.0;
  auto theta = [&](double t) { return by_phase ? at(tr, tr.flap_phase, t) - phase0 : w * (t - c.t0); };
  std::vector<std::pair<double, double>> pts;  // (t, x)
  pts.emplace_back(c.t0, at(tr, x, c.t0));
  for (std::size_t i = c.i0 > 0 ? c.i0 - 1 : 0; i <= std::min(c.i1 + 1, tr.t.size() - 1); ++i)
    if (tr.t[i] > c.t0 && tr.t[i] < c.t1) pts.emplace_back(tr.t[i], x[i]);
  pts.emplace_back(c.t1, at(tr, x, c.t1));
  double sum_c = 0.0, sum_s = 0.0;
  int found = 0;
  bool down = false, up = false;
  for (std::size_t k = 0; k + 1 < pts.size(); ++k) {
    const double a = pts[k].second - mid, b = pts[k + 1].second - mid;
    const bool falls = a > 0.0 && b <= 0.0, rises = a < 0.0 && b >= 0.0;
    if ((!falls || down) && (!rises || up)) continue;
    const double u = a / (a - b);
    const double th = theta(pts[k].first + u * (pts[k + 1].first - pts[k].first));
    const double p = (falls ? 0.5 * kPi : 1.5 * kPi) - th;
    sum_c += std::cos(p);
    sum_s += std::sin(p);
    ++found;
    (falls ? down : up) = true;
  }
  if (!down || !up) return kNaN;
  return std::atan2(sum_s, sum_c) * 180.0 / kPi;
}

/// Hesitations of one joint (docs/motion.md): in each half-stroke between two reversals, dips of
/// |v| under kDipShare of that half-stroke's peak that come from and go back to kRiseShare above
/// their lowest.
long count_hesitations(const std::vector<Reversal>& rev, const std::vector<Segment>& segs, const std::vector<double>& x,
                       double dt) {
  long count = 0;
  for (std::size_t r = 0; r + 1 < rev.size(); ++r) {
    const std::size_t a = rev[r].index, b = rev[r + 1].index;
    if (segment_of(segs, a) != segment_of(segs, b) || b < a + 3) continue;
    std::vector<double> speed;  // |v| by central differences at a+1 .. b-1
    for (std::size_t i = a + 1; i < b; ++i) speed.push_back(std::abs(x[i + 1] - x[i - 1]) / (2.0 * dt));
    const double peak = *std::max_element(speed.begin(), speed.end());
    if (!(peak > 0.0)) continue;
    const double rise = kRiseShare * peak;
    double high = 0.0;  // fastest since the last dip
    bool in_dip = false;
    double low = 0.0;
    for (const double v : speed) {
      if (!in_dip) {
        high = std::max(high, v);
        if (v < kDipShare * peak && high - v >= rise) {
          in_dip = true;
          low = v;
        }
      } else {
        low = std::min(low, v);
        if (v >= low + rise) {  // moving again without having reversed
          ++count;
          in_dip = false;
          high = v;
        }
      }
    }
  }
  return count;
}

/// p99 of |jerk| by the third difference at the trace's rate, over running samples.
double jerk_p99(const std::vector<Segment>& segs, const std::vector<double>& x, double dt) {
  std::vector<double> j;
  const double dt3 = dt * dt * dt;
  for (const auto& s : segs)
    for (std::size_t i = s.begin + 1; i + 2 < s.end; ++i)
      j.push_back(std::abs(x[i + 2] - 3.0 * x[i + 1] + 3.0 * x[i] - x[i - 1]) / dt3);
  return percentile(j, 0.99);
}

std::optional<LapMotion> measure_laps(const MotionTrace& tr, const std::vector<Segment>& segs) {
  if (tr.keypoint.empty()) return std::nullopt;
  LapMotion m;
  m.keypoints = 1 + *std::max_element(tr.keypoint.begin(), tr.keypoint.end());
  // A lap starts when the first keypoint is reached: the target moves on from index 0.
  std::vector<std::size_t> starts;
  for (std::size_t i = 1; i < tr.keypoint.size(); ++i)
    if (tr.keypoint[i - 1] == 0 && tr.keypoint[i] != 0) starts.push_back(i);
  std::vector<std::vector<std::array<double, 3>>> laps;
  std::vector<double> times;
  for (std::size_t k = 0; k + 1 < starts.size(); ++k) {
    const std::size_t a = starts[k], b = starts[k + 1];
    const int sa = segment_of(segs, a);
    if (sa < 0 || sa != segment_of(segs, b)) continue;  // a stop inside: not a lap
    ++m.laps;
    std::vector<char> seen(static_cast<std::size_t>(m.keypoints), 0);
    for (std::size_t i = a; i < b; ++i) seen[static_cast<std::size_t>(tr.keypoint[i])] = 1;
    seen[0] = 1;  // reached at both ends
    if (std::all_of(seen.begin(), seen.end(), [](char c) { return c != 0; })) ++m.laps_every_keypoint;
    times.push_back(tr.t[b] - tr.t[a]);
    // Resample by arc length.
    std::vector<double> s{0.0};
    for (std::size_t i = a + 1; i <= b; ++i)
      s.push_back(s.back() + std::hypot(tr.x[i] - tr.x[i - 1], tr.y[i] - tr.y[i - 1], tr.z[i] - tr.z[i - 1]));
    std::vector<std::array<double, 3>> pts;
    std::size_t i = 0;
    for (int p = 0; p < kLapPoints; ++p) {
      const double want = s.back() * p / (kLapPoints - 1);
      while (i + 1 < s.size() - 1 && s[i + 1] < want) ++i;
      const double seg = s[i + 1] - s[i];
      const double u = seg > 0 ? std::clamp((want - s[i]) / seg, 0.0, 1.0) : 0.0;
      const std::size_t r = a + i;
      pts.push_back({tr.x[r] + u * (tr.x[r + 1] - tr.x[r]), tr.y[r] + u * (tr.y[r + 1] - tr.y[r]),
                     tr.z[r] + u * (tr.z[r + 1] - tr.z[r])});
    }
    laps.push_back(std::move(pts));
  }
  if (!times.empty()) {
    const double mean = std::accumulate(times.begin(), times.end(), 0.0) / static_cast<double>(times.size());
    double var = 0;
    for (const double t : times) var += (t - mean) * (t - mean);
    m.time_mean_s = mean;
    m.time_sd_s = std::sqrt(var / static_cast<double>(times.size()));
    m.time_min_s = *std::min_element(times.begin(), times.end());
    m.time_max_s = *std::max_element(times.begin(), times.end());
  } else {
    m.time_mean_s = m.time_sd_s = m.time_min_s = m.time_max_s = kNaN;
  }
  std::vector<double> dev;
  for (std::size_t k = 1; k < laps.size(); ++k) {
    double sq = 0;
    for (int p = 0; p < kLapPoints; ++p)
      for (int d = 0; d < 3; ++d) sq += std::pow(laps[k][p][d] - laps[k - 1][p][d], 2);
    dev.push_back(std::sqrt(sq / kLapPoints));
  }
  m.deviation_mean_m =
      dev.empty() ? kNaN : std::accumulate(dev.begin(), dev.end(), 0.0) / static_cast<double>(dev.size());
  m.deviation_min_m = dev.empty() ? kNaN : *std::min_element(dev.begin(), dev.end());
  m.deviation_max_m = dev.empty() ? kNaN : *std::max_element(dev.begin(), dev.end());
  m.deviation_p50_m = percentile(dev, 0.5);
  return m;
}

/// A joint as the report groups it.
struct Grouped {
  std::optional<flight::Angle> angle;
  double sign = 1.0;
  bool sign_known = false;  // from the config
};

}  // namespace

std::optional<flight::Angle> angle_by_name(std::string_view joint) {
  std::string n(joint);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  auto has = [&](std::string_view w) { return n.find(w) != std::string::npos; };
  if (has("flap")) return flight::Angle::gamma;
  if (has("feather")) return flight::Angle::zeta;
  if (has("sweep")) return flight::Angle::psi;
  if (has("thorax") || has("pitch")) return flight::Angle::beta;
  if (has("abdomen")) return flight::Angle::phi;
  return std::nullopt;
}

MotionTrace read_motion_trace(std::istream& in, const std::string& path, const std::string& butterfly) {
  TraceCsvReader rd(in, path, "motion");
  rd.require({"t_s", "speed_mps", "pos_x_m", "pos_y_m", "pos_z_m"});
  if (!butterfly.empty()) rd.only_butterfly(butterfly);
  const bool whole_flock = rd.flock() && butterfly.empty();
  const int c_t = rd.select("t_s"), c_speed = rd.select("speed_mps");
  const int c_x = rd.select("pos_x_m"), c_y = rd.select("pos_y_m"), c_z = rd.select("pos_z_m");
  const int c_state = rd.select("state", TraceValues::text);
  const int c_kp = rd.select("keypoint");
  const int c_tempo = rd.select("limit_tempo_scale"), c_amp = rd.select("limit_amp_scale");
  const int c_phase = rd.select("flap_phase_deg"), c_clips = rd.select("guard_clips");
  const int c_glide = rd.select("gliding");
  std::vector<std::string> joint_names;
  std::vector<std::pair<int, int>> joint_slots;  // cmd, fb (-1 when absent)
  for (const auto& name : rd.names()) {
    if (!ends_with(name, kCmd)) continue;
    const std::string joint = name.substr(0, name.size() - kCmd.size());
    if (std::find(joint_names.begin(), joint_names.end(), joint) != joint_names.end()) continue;
    joint_names.push_back(joint);
    // In a flock's trace a butterfly without the joint leaves its cells empty.
    joint_slots.emplace_back(rd.select(name, TraceValues::finite_or_absent),
                             rd.select(joint + kFb, TraceValues::finite_or_empty));
  }
  if (joint_names.empty())
    throw std::runtime_error(fmt::format("motion: trace '{}' has no <joint>_cmd_deg column. Fix: give a trace of "
                                         "a sculpture with joints (papilio run --trace)",
                                         path));
  std::vector<MotionTrace> traces;  // one, or a flock's
  while (rd.next()) {
    const auto b = whole_flock ? static_cast<std::size_t>(rd.butterfly_index()) : 0;
    if (traces.size() <= b) traces.resize(b + 1);
    MotionTrace& tr = traces[b];
    if (tr.path.empty()) {
      tr.path = path;
      tr.has_state = c_state >= 0;
      tr.butterfly = std::string(rd.butterfly());
      for (const auto& j : joint_names) tr.joints.push_back({j, {}, {}});
    }
    const double t = rd.value(c_t);
    if (!tr.t.empty() && !(t > tr.t.back()))
      throw std::runtime_error(fmt::format("motion: {}:{}: t_s {} does not rise past the row before's {}. Fix: "
                                           "give one run's trace, unedited",
                                           path, rd.line(), t, tr.t.back()));
    tr.t.push_back(t);
    tr.speed.push_back(rd.value(c_speed));
    tr.x.push_back(rd.value(c_x));
    tr.y.push_back(rd.value(c_y));
    tr.z.push_back(rd.value(c_z));
    tr.running.push_back(c_state < 0 || rd.text(c_state) == "running" ? 1 : 0);
    if (c_kp >= 0) {
      // The trace counts keypoints from 1; inside, they are indices from 0.
      const double k = rd.value(c_kp);
      if (k < 1 || k > 1e6 || k != std::floor(k))
        throw std::runtime_error(fmt::format("motion: {}:{}: keypoint {} is not a keypoint number (1, 2, ...). Fix: "
                                             "give the trace as papilio run wrote it",
                                             path, rd.line(), k));
      tr.keypoint.push_back(static_cast<int>(k) - 1);
    }
    if (c_tempo >= 0) tr.tempo_scale.push_back(rd.value(c_tempo));
    if (c_amp >= 0) tr.amp_scale.push_back(rd.value(c_amp));
    if (c_phase >= 0) {
      // Unwrapped to the nearest turn of the row before's.
      double p = rd.value(c_phase) * kPi / 180.0;
      if (!tr.flap_phase.empty()) p += 2.0 * kPi * std::round((tr.flap_phase.back() - p) / (2.0 * kPi));
      tr.flap_phase.push_back(p);
    }
    if (c_clips >= 0) tr.guard_clips.push_back(rd.value(c_clips));
    if (c_glide >= 0) tr.gliding.push_back(rd.value(c_glide) != 0.0 ? 1 : 0);
    for (std::size_t j = 0; j < tr.joints.size(); ++j) {
      tr.joints[j].cmd.push_back(rd.value(joint_slots[j].first));
      tr.joints[j].fb.push_back(joint_slots[j].second >= 0 ? rd.value(joint_slots[j].second) : kNaN);
    }
  }
  for (MotionTrace& tr : traces) {
    // A joint the butterfly lacks: empty in every row (the reader holds a butterfly to all or none).
    std::erase_if(tr.joints, [](const MotionJoint& j) { return !j.cmd.empty() && std::isnan(j.cmd.front()); });
    // A stroke takes at least 20 ticks, so a row every tick moves the phase by 18° at most; a trace
    // thinned so far that a row moves it by more than 150° cannot be unwrapped for sure, and its
    // phases are measured in time instead.
    for (std::size_t i = 1; i < tr.flap_phase.size(); ++i)
      if (tr.running[i] && tr.running[i - 1] &&
          std::abs(tr.flap_phase[i] - tr.flap_phase[i - 1]) > 150.0 * kPi / 180.0) {
        tr.flap_phase.clear();
        break;
      }
  }
  if (!whole_flock && !traces.empty()) return std::move(traces.front());
  MotionTrace out;  // no rows, or a flock's
  out.path = path;
  out.has_state = c_state >= 0;
  if (traces.empty())
    for (const auto& j : joint_names) out.joints.push_back({j, {}, {}});
  out.flock = std::move(traces);
  return out;
}

MotionTrace read_motion_trace_file(const std::string& path, const std::string& butterfly) {
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw std::runtime_error(fmt::format("motion: cannot read trace '{}': it is a directory. Fix: name the trace "
                                         "CSV",
                                         path));
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) {
    const int err = errno;
    throw std::runtime_error(fmt::format("motion: cannot open trace '{}': {}. Fix: name a trace written by papilio "
                                         "run --trace",
                                         path, err != 0 ? std::strerror(err) : "open failed"));
  }
  return read_motion_trace(in, path, butterfly);
}

namespace {

/// Every cycle's figures of a flock's butterflies together: the flock's spreads.
struct CyclePool {
  std::vector<double> freq, stroke, speed, change;
};

/// "trace 'f.csv'", or of a flock's butterfly "trace 'f.csv' (butterfly b01)": for messages.
std::string trace_name(const MotionTrace& tr) {
  return tr.butterfly.empty() ? fmt::format("trace '{}'", tr.path)
                              : fmt::format("trace '{}' (butterfly {})", tr.path, tr.butterfly);
}

/// Whether the config's joint `spec` is the trace's joint `joint` (of butterfly `butterfly`, when
/// a flock's: the config calls it "<butterfly>.<joint>").
bool is_joint(const control::JointSpec& spec, const std::string& butterfly, const std::string& joint) {
  if (butterfly.empty()) return spec.name == joint;
  return spec.short_name() == joint && spec.name.size() == butterfly.size() + 1 + joint.size() &&
         spec.name.compare(0, butterfly.size(), butterfly) == 0 && spec.name[butterfly.size()] == '.';
}

/// One butterfly's report; its cycles' figures are added to `pool` when given.
MotionReport analyse_one(const MotionTrace& tr, const MotionConfig* config, CyclePool* pool) {
  MotionReport rep;
  rep.path = tr.path;
  rep.butterfly = tr.butterfly;
  rep.rows = static_cast<long>(tr.t.size());
  rep.has_state = tr.has_state;
  rep.grouping = config ? fmt::format("the angles of config {}", config->path) : "joint names";
  if (tr.t.size() < 8)
    throw std::runtime_error(fmt::format("motion: {} has {} rows; need a flight of several cycles. Fix: "
                                         "fly longer (papilio run --duration)",
                                         trace_name(tr), tr.t.size()));
  rep.duration_s = tr.t.back() - tr.t.front();

  // The trace's period: the median spacing of running rows.
  std::vector<double> steps;
  for (std::size_t i = 1; i < tr.t.size(); ++i)
    if (tr.running[i] && tr.running[i - 1]) steps.push_back(tr.t[i] - tr.t[i - 1]);
  if (steps.size() < 8)
    throw std::runtime_error(fmt::format("motion: {} has {} running rows; need a flight of several cycles. "
                                         "Fix: fly longer, and check the run reached the running state",
                                         trace_name(tr), steps.size()));
  const double dt = percentile(steps, 0.5);
  rep.dt_s = dt;
  const auto segs = running_segments(tr, dt);
  for (const auto& s : segs) rep.running_s += static_cast<double>(s.end - s.begin) * dt;
  // The strokes' figures come from the rows that flap: a glide holds the wings still, and its
  // cycles, their hesitations and their phases would be the glide's, not the flapping's.
  const auto fsegs = segments_of(tr, flapping_rows(tr), dt);
  if (!tr.gliding.empty()) {
    rep.glides = 0;
    double glide_rows = 0;
    for (std::size_t i = 0; i < tr.gliding.size(); ++i) {
      if (!tr.running[i] || !tr.gliding[i]) continue;
      ++glide_rows;
      if (i == 0 || !tr.gliding[i - 1] || !tr.running[i - 1]) ++rep.glides;
    }
    rep.glide_s = glide_rows * dt;
  }

  // Group the joints.
  std::vector<Grouped> grp(tr.joints.size());
  for (std::size_t j = 0; j < tr.joints.size(); ++j) {
    if (config) {
      for (const auto& spec : config->joints) {
        if (!is_joint(spec, tr.butterfly, tr.joints[j].name)) continue;
        grp[j] = {spec.source, spec.sign, true};
      }
    } else {
      grp[j].angle = angle_by_name(tr.joints[j].name);
    }
  }
  std::size_t ref = tr.joints.size();
  for (std::size_t j = 0; j < tr.joints.size() && ref == tr.joints.size(); ++j)
    if (grp[j].angle == flight::Angle::gamma) ref = j;
  if (ref == tr.joints.size())
    throw std::runtime_error(
        fmt::format("motion: {} has no flap joint ({}). Fix: name the config whose [[joint]] tables have angle = "
                    "\"gamma\" (--config), or name flap joints with \"flap\"",
                    trace_name(tr),
                    config ? fmt::format("no joint of {} with angle = \"gamma\" is in it", config->path)
                           : std::string("no <joint>_cmd_deg column has \"flap\" in its name")));
  rep.reference = tr.joints[ref].name;
  const auto& xr = tr.joints[ref].cmd;
  const double ref_sign = grp[ref].sign;

  // The reference's cycles: top to top of its stroke as the angle sees it (a mirrored joint's
  // top is its lowest command).
  std::vector<double> xs(xr.size());
  for (std::size_t i = 0; i < xr.size(); ++i) xs[i] = ref_sign * xr[i];
  const double ref_delta = std::max(kHysteresisMinDeg, kHysteresisShare * running_range(tr, xs));
  const auto rev = joint_reversals(tr, fsegs, xs, ref_delta);
  std::vector<Cycle> cycles;
  const Reversal* last_top = nullptr;
  for (const auto& r : rev) {
    if (!r.top) continue;
    if (last_top && segment_of(fsegs, last_top->index) == segment_of(fsegs, r.index)) {
      const bool follows = !cycles.empty() && cycles.back().i1 == last_top->index;
      cycles.push_back({last_top->index, r.index, last_top->t, r.t, follows});
    }
    last_top = &r;
  }
  rep.cycles = static_cast<long>(cycles.size());
  if (rep.cycles < kMinCycles)
    throw std::runtime_error(fmt::format("motion: {}: the flap {} makes {} whole cycle{} while running; need "
                                         "at least {}. Fix: fly longer (papilio run --duration), with the flap "
                                         "moving (a stroke over {:.1f}°)",
                                         trace_name(tr), rep.reference, rep.cycles, rep.cycles == 1 ? "" : "s",
                                         kMinCycles, ref_delta));

  std::vector<double> freq, stroke, speed, change;
  for (std::size_t k = 0; k < cycles.size(); ++k) {
    const auto& c = cycles[k];
    const double period = c.t1 - c.t0;
    freq.push_back(1.0 / period);
    const auto [lo, hi] =
        std::minmax_element(xr.begin() + static_cast<long>(c.i0), xr.begin() + static_cast<long>(c.i1) + 1);
    stroke.push_back(*hi - *lo);
    speed.push_back(std::accumulate(tr.speed.begin() + static_cast<long>(c.i0),
                                    tr.speed.begin() + static_cast<long>(c.i1), 0.0) /
                    static_cast<double>(c.i1 - c.i0));
    if (c.follows_previous) {
      const double before = cycles[k - 1].t1 - cycles[k - 1].t0;
      change.push_back(std::abs(period - before) / before);
    }
  }
  if (pool) {
    pool->freq.insert(pool->freq.end(), freq.begin(), freq.end());
    pool->stroke.insert(pool->stroke.end(), stroke.begin(), stroke.end());
    pool->speed.insert(pool->speed.end(), speed.begin(), speed.end());
    pool->change.insert(pool->change.end(), change.begin(), change.end());
  }
  rep.frequency_hz = spread(freq);
  rep.stroke_deg = spread(stroke);
  rep.frequency_vs_speed = correlate(freq, speed);
  rep.stroke_vs_speed = correlate(stroke, speed);
  {
    std::vector<double> c = change;
    rep.period_change_p50 = percentile(c, 0.5);
    rep.period_change_p95 = percentile(c, 0.95);
    rep.period_change_max = c.empty() ? kNaN : c.back();
  }
  const double f50 = rep.frequency_hz.p50;
  const double w3 = std::pow(2.0 * kPi * f50, 3);

  // The phases of the reference, cycle by cycle.
  std::vector<double> ref_phase;
  for (const auto& c : cycles) ref_phase.push_back(cycle_phase_deg(tr, xs, running_mean(tr, xs), c));

  // Within a group without a config, the first joint of the group is the one compared with.
  std::vector<std::size_t> group_first(flight::kAngleCount, tr.joints.size());
  for (std::size_t j = 0; j < tr.joints.size(); ++j)
    if (grp[j].angle && group_first[static_cast<int>(*grp[j].angle)] == tr.joints.size())
      group_first[static_cast<int>(*grp[j].angle)] = j;

  rep.flap_phase_error_max_deg = kNaN;
  rep.other_phase_error_max_deg = kNaN;
  for (std::size_t j = 0; j < tr.joints.size(); ++j) {
    const auto& x = tr.joints[j].cmd;
    JointMotion jm;
    jm.name = tr.joints[j].name;
    if (grp[j].angle) jm.angle = std::string(flight::kAngleNames[static_cast<int>(*grp[j].angle)]);
    std::vector<double> st;
    for (const auto& c : cycles) {
      const auto [lo, hi] =
          std::minmax_element(x.begin() + static_cast<long>(c.i0), x.begin() + static_cast<long>(c.i1) + 1);
      st.push_back(*hi - *lo);
    }
    jm.stroke_p50_deg = percentile(st, 0.5);
    jm.jerk_p99_dps3 = jerk_p99(segs, x, dt);
    jm.steady_jerk_dps3 = 0.5 * jm.stroke_p50_deg * w3;
    jm.jerk_ratio = jm.steady_jerk_dps3 > 0 ? jm.jerk_p99_dps3 / jm.steady_jerk_dps3 : kNaN;
    const double delta = std::max(kHysteresisMinDeg, kHysteresisShare * running_range(tr, x));
    jm.hesitations = count_hesitations(joint_reversals(tr, fsegs, x, delta), fsegs, x, dt);
    rep.hesitations += jm.hesitations;

    // The phase comparison: against the reference flap with a config (the configured offset of
    // the angle, when it follows the flap's accumulator); else within the group, expected in phase.
    std::optional<std::size_t> against;
    double expected = 0.0;
    double sign = grp[j].sign;
    if (config && grp[j].angle && j != ref) {
      const auto& m = config->maneuver;
      const auto own = *grp[j].angle;
      if (m.angle[static_cast<int>(own)].follows == m.angle[static_cast<int>(flight::Angle::gamma)].follows) {
        against = ref;
        expected = m.angle[static_cast<int>(own)].phase_deg - m.angle[static_cast<int>(flight::Angle::gamma)].phase_deg;
      }
    } else if (!config && grp[j].angle) {
      const std::size_t first = group_first[static_cast<int>(*grp[j].angle)];
      if (first != j) {
        against = first;
        // Mirrored or not: the sign of the correlation with the group's first joint.
        sign = pearson(x, tr.joints[first].cmd) < 0 ? -1.0 : 1.0;
      }
    }
    jm.sign = sign;
    if (against) {
      const std::size_t a = *against;
      const double a_sign = a == ref ? ref_sign : 1.0;
      std::vector<double> xj(x.size()), xa(x.size());
      for (std::size_t i = 0; i < x.size(); ++i) {
        xj[i] = sign * x[i];
        xa[i] = a_sign * tr.joints[a].cmd[i];
      }
      // A joint's mid-level is its mean over the flight: the level it oscillates about, which the
      // middle of one cycle's extremes is not while the stroke changes.
      const double mid_j = running_mean(tr, xj), mid_a = running_mean(tr, xa);
      double sum = 0, worst = 0;
      long compared = 0;  // cycles in which both crossed their mid-level both ways
      for (std::size_t k = 0; k < cycles.size(); ++k) {
        const double pa = a == ref ? ref_phase[k] : cycle_phase_deg(tr, xa, mid_a, cycles[k]);
        const double pj = cycle_phase_deg(tr, xj, mid_j, cycles[k]);
        if (std::isnan(pa) || std::isnan(pj)) continue;
        const double e = wrap_deg(pj - pa - expected);
        sum += e;
        worst = std::max(worst, std::abs(e));
        ++compared;
      }
      jm.phase_against = tr.joints[a].name;
      jm.phase_expected_deg = wrap_deg(expected);
      jm.phase_error_mean_deg = compared > 0 ? sum / static_cast<double>(compared) : kNaN;
      jm.phase_error_max_abs_deg = compared > 0 ? worst : kNaN;
      double& slot =
          grp[j].angle == flight::Angle::gamma ? rep.flap_phase_error_max_deg : rep.other_phase_error_max_deg;
      if (compared > 0) slot = std::isnan(slot) ? worst : std::max(slot, worst);
    } else {
      jm.phase_expected_deg = jm.phase_error_mean_deg = jm.phase_error_max_abs_deg = kNaN;
    }
    rep.joints.push_back(std::move(jm));
  }
  const JointMotion& r = rep.joints[ref];
  rep.jerk_p99_dps3 = r.jerk_p99_dps3;
  rep.steady_jerk_dps3 = r.steady_jerk_dps3;
  rep.jerk_ratio = r.jerk_ratio;
  rep.hesitations_per_min = rep.running_s > 0 ? static_cast<double>(rep.hesitations) / (rep.running_s / 60.0) : kNaN;
  rep.laps = measure_laps(tr, segs);

  auto mean_min = [&](const std::vector<double>& v, double& mean, double& lo) {
    mean = lo = kNaN;
    if (v.empty()) return;
    double sum = 0;
    long n = 0;
    lo = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!tr.running[i]) continue;
      sum += v[i];
      lo = std::min(lo, v[i]);
      ++n;
    }
    if (n > 0) mean = sum / static_cast<double>(n);
    else lo = kNaN;
  };
  mean_min(tr.tempo_scale, rep.tempo_mean, rep.tempo_min);
  rep.phase_in_flap_phase = !tr.flap_phase.empty();
  if (!tr.guard_clips.empty()) {
    // The column counts clips so far: each row's rise is that tick's (a rise on a row that is not
    // running belongs to homing or the stop).
    rep.guard_clips_running = rep.guard_clips_total = 0;
    for (std::size_t i = 1; i < tr.guard_clips.size(); ++i) {
      const auto rise = static_cast<long>(std::max(0.0, tr.guard_clips[i] - tr.guard_clips[i - 1]));
      rep.guard_clips_total += rise;
      if (tr.running[i]) rep.guard_clips_running += rise;
    }
    rep.guard_clips_total += static_cast<long>(std::max(0.0, tr.guard_clips.front()));
  }
  mean_min(tr.amp_scale, rep.amp_mean, rep.amp_min);
  return rep;
}

/// Keeps the worse of `w` and (v, who): the larger when `larger`, else the smaller; NaN never wins.
void keep_worst(FlockWorst& w, double v, const std::string& who, bool larger) {
  if (std::isnan(v)) return;
  if (w.butterfly.empty() || (larger ? v > w.value : v < w.value)) w = {v, who};
}

/// The larger of two figures where NaN is "none".
double max_of(double a, double b) { return std::isnan(a) ? b : std::isnan(b) ? a : std::max(a, b); }

/// A flock's report: each butterfly's, and the flock's figures (MotionReport::flock).
MotionReport analyse_flock(const MotionTrace& tr, const MotionConfig* config) {
  MotionReport rep;
  rep.path = tr.path;
  rep.has_state = tr.has_state;
  rep.grouping = config ? fmt::format("the angles of config {}", config->path) : "joint names";
  CyclePool pool;
  std::string first_error;
  const MotionReport* first = nullptr;
  double tempo_sum = 0, amp_sum = 0;
  long tempo_n = 0, amp_n = 0;
  for (const MotionTrace& b : tr.flock) {
    rep.rows += static_cast<long>(b.t.size());
    try {
      rep.flock.push_back(analyse_one(b, config, &pool));
    } catch (const std::runtime_error& e) {
      MotionReport failed;
      failed.path = b.path;
      failed.butterfly = b.butterfly;
      failed.error = e.what();
      if (first_error.empty()) first_error = failed.error;
      rep.flock.push_back(std::move(failed));
    }
  }
  rep.flap_phase_error_max_deg = rep.other_phase_error_max_deg = kNaN;
  rep.jerk_p99_dps3 = rep.steady_jerk_dps3 = rep.jerk_ratio = kNaN;
  rep.tempo_min = rep.amp_min = kNaN;
  rep.phase_in_flap_phase = true;
  for (const MotionReport& r : rep.flock) {
    if (!r.error.empty()) continue;
    if (!first) first = &r;
    const std::string& who = r.butterfly;
    rep.duration_s = std::max(rep.duration_s, r.duration_s);
    rep.running_s = std::max(rep.running_s, r.running_s);
    if (r.reference != first->reference) rep.reference = "each butterfly's flap";
    if (std::isnan(rep.jerk_ratio) || r.jerk_ratio > rep.jerk_ratio) {
      rep.jerk_p99_dps3 = r.jerk_p99_dps3;
      rep.steady_jerk_dps3 = r.steady_jerk_dps3;
      rep.jerk_ratio = r.jerk_ratio;
    }
    rep.hesitations += r.hesitations;
    rep.flap_phase_error_max_deg = max_of(rep.flap_phase_error_max_deg, r.flap_phase_error_max_deg);
    rep.other_phase_error_max_deg = max_of(rep.other_phase_error_max_deg, r.other_phase_error_max_deg);
    rep.phase_in_flap_phase = rep.phase_in_flap_phase && r.phase_in_flap_phase;
    if (!std::isnan(r.tempo_mean)) {
      tempo_sum += r.tempo_mean;
      ++tempo_n;
    }
    if (!std::isnan(r.amp_mean)) {
      amp_sum += r.amp_mean;
      ++amp_n;
    }
    rep.tempo_min = std::isnan(rep.tempo_min) ? r.tempo_min : std::min(rep.tempo_min, r.tempo_min);
    rep.amp_min = std::isnan(rep.amp_min) ? r.amp_min : std::min(rep.amp_min, r.amp_min);
    if (r.glides >= 0) {
      rep.glides = std::max(0L, rep.glides) + r.glides;
      rep.glide_s += r.glide_s;
    }
    auto& w = rep.worst;
    keep_worst(w.cycles, static_cast<double>(r.cycles), who, false);
    keep_worst(w.stroke_p50_deg, r.stroke_deg.p50, who, false);
    keep_worst(w.spearman, r.frequency_vs_speed.spearman, who, false);
    keep_worst(w.period_change_p95, r.period_change_p95, who, true);
    keep_worst(w.jerk_ratio, r.jerk_ratio, who, true);
    keep_worst(w.hesitations, static_cast<double>(r.hesitations), who, true);
    keep_worst(w.phase_error_deg, max_of(r.flap_phase_error_max_deg, r.other_phase_error_max_deg), who, true);
    if (r.laps) keep_worst(w.laps, r.laps->laps, who, false);
  }
  if (!first) throw std::runtime_error(first_error);  // no butterfly measured: the first one's reason
  if (rep.worst.hesitations.value == 0.0) rep.worst.hesitations.butterfly.clear();  // none hesitates: no worst
  if (rep.reference.empty()) rep.reference = first->reference;
  rep.dt_s = first->dt_s;
  // The loop's own counts, the same in every butterfly's rows.
  rep.guard_clips_running = first->guard_clips_running;
  rep.guard_clips_total = first->guard_clips_total;
  rep.cycles = static_cast<long>(pool.freq.size());
  rep.frequency_hz = spread(pool.freq);
  rep.stroke_deg = spread(pool.stroke);
  rep.frequency_vs_speed = correlate(pool.freq, pool.speed);
  rep.stroke_vs_speed = correlate(pool.stroke, pool.speed);
  std::vector<double> c = pool.change;
  rep.period_change_p50 = percentile(c, 0.5);
  rep.period_change_p95 = percentile(c, 0.95);
  rep.period_change_max = c.empty() ? kNaN : c.back();
  rep.hesitations_per_min = rep.running_s > 0 ? static_cast<double>(rep.hesitations) / (rep.running_s / 60.0) : kNaN;
  rep.tempo_mean = tempo_n > 0 ? tempo_sum / static_cast<double>(tempo_n) : kNaN;
  rep.amp_mean = amp_n > 0 ? amp_sum / static_cast<double>(amp_n) : kNaN;
  return rep;
}

}  // namespace

MotionReport analyse_motion(const MotionTrace& tr, const MotionConfig* config) {
  return tr.flock.empty() ? analyse_one(tr, config, nullptr) : analyse_flock(tr, config);
}

namespace {

/// A figure for the table: "n/a" for NaN.
std::string num(double v, int decimals) {
  if (std::isnan(v)) return "n/a";
  return fmt::format("{:.{}f}", v, decimals);
}
std::string signed_num(double v, int decimals) {
  if (std::isnan(v)) return "n/a";
  return fmt::format("{:+.{}f}", v, decimals);
}

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<int>(static_cast<unsigned char>(c)));
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  return fmt::format("{:.6g}", v);
}

std::string json_spread(const Spread& s) {
  return fmt::format("{{\"p5\": {}, \"p50\": {}, \"p95\": {}}}", json_number(s.p5), json_number(s.p50),
                     json_number(s.p95));
}

std::string json_corr(const Correlation& c) {
  return fmt::format("{{\"pearson\": {}, \"spearman\": {}}}", json_number(c.pearson), json_number(c.spearman));
}

}  // namespace

namespace {

/// A flock's report: one line per butterfly with the figures of a butterfly's report that matter
/// most, then the flock's worst and its figures over every cycle.
std::string flock_table(const MotionReport& r) {
  std::string o;
  auto out = std::back_inserter(o);
  fmt::format_to(out,
                 "motion: {}, a flock of {} butterflies, {} rows, {:.1f} s ({:.1f} s running{}), every {:.3g} ms; "
                 "joints grouped by {}\n",
                 r.path, r.flock.size(), r.rows, r.duration_s, r.running_s,
                 r.has_state ? "" : ": no state column, every row counted", r.dt_s * 1e3, r.grouping);
  std::size_t w = 9;  // the name column: "butterfly", or the longest name
  for (const auto& b : r.flock) w = std::max(w, b.butterfly.size());
  fmt::format_to(out, "  {:<{}} {:>6} {:>17} {:>7} {:>9} {:>8} {:>7} {:>6} {:>8} {:>5}\n", "butterfly", w, "cycles",
                 "flap Hz p5/50/95", "stroke", "f~speed", "period", "jerk", "hesit", "phase", "laps");
  fmt::format_to(out, "  {:<{}} {:>6} {:>17} {:>7} {:>9} {:>8} {:>7} {:>6} {:>8} {:>5}\n", "", w, "", "", "p50 (°)",
                 "Spearman", "Δ p95", "ratio", "", "worst°", "");
  auto line = [&](std::string_view name, const std::string& cycles, const std::string& freq, double stroke,
                  double spearman, double change, double jerk, const std::string& hesitations, double phase,
                  const std::string& laps) {
    fmt::format_to(out, "  {:<{}} {:>6} {:>17} {:>7} {:>9} {:>7}% {:>7} {:>6} {:>8} {:>5}\n", name, w, cycles, freq,
                   num(stroke, 1), signed_num(spearman, 3), num(100 * change, 2),
                   std::isnan(jerk) ? "n/a" : fmt::format("x{:.2f}", jerk), hesitations, num(phase, 3), laps);
  };
  for (const auto& b : r.flock) {
    if (!b.error.empty()) {
      std::string why = b.error;
      if (why.rfind("motion: ", 0) == 0) why.erase(0, 8);
      fmt::format_to(out, "  {:<{}} n/a: {}\n", b.butterfly, w, why);
      continue;
    }
    line(b.butterfly, std::to_string(b.cycles),
         fmt::format("{}/{}/{}", num(b.frequency_hz.p5, 2), num(b.frequency_hz.p50, 2), num(b.frequency_hz.p95, 2)),
         b.stroke_deg.p50, b.frequency_vs_speed.spearman, b.period_change_p95, b.jerk_ratio,
         std::to_string(b.hesitations), max_of(b.flap_phase_error_max_deg, b.other_phase_error_max_deg),
         b.laps ? std::to_string(b.laps->laps) : "n/a");
  }
  const auto& k = r.worst;
  line("worst", num(k.cycles.value, 0), "", k.stroke_p50_deg.value, k.spearman.value, k.period_change_p95.value,
       k.jerk_ratio.value, num(k.hesitations.value, 0), k.phase_error_deg.value, num(k.laps.value, 0));
  line("flock", std::to_string(r.cycles),
       fmt::format("{}/{}/{}", num(r.frequency_hz.p5, 2), num(r.frequency_hz.p50, 2), num(r.frequency_hz.p95, 2)),
       r.stroke_deg.p50, r.frequency_vs_speed.spearman, r.period_change_p95, r.jerk_ratio,
       std::to_string(r.hesitations), max_of(r.flap_phase_error_max_deg, r.other_phase_error_max_deg), "");
  auto who = [](const FlockWorst& f) { return f.butterfly.empty() ? std::string("-") : f.butterfly; };
  fmt::format_to(out,
                 "  worst of     fewest cycles {}, smallest stroke {}, weakest f~speed {}, period {}, jerk {}, "
                 "hesitations {}, phase {}, fewest laps {}\n",
                 who(k.cycles), who(k.stroke_p50_deg), who(k.spearman), who(k.period_change_p95), who(k.jerk_ratio),
                 who(k.hesitations), who(k.phase_error_deg), who(k.laps));
  fmt::format_to(out, "  flock        its figures over every butterfly's cycles together; jerk the worst's\n");
  if (r.guard_clips_total >= 0)
    fmt::format_to(out, "  guard        {} clips while running, {} in all (the loop's, every butterfly's)\n",
                   r.guard_clips_running, r.guard_clips_total);
  fmt::format_to(out, "  limiter      tempo x{} (min x{}), amplitude x{} (min x{}) while running, over the flock\n",
                 num(r.tempo_mean, 3), num(r.tempo_min, 3), num(r.amp_mean, 3), num(r.amp_min, 3));
  fmt::format_to(out, "  one butterfly's whole report: papilio motion {} --butterfly {}\n", r.path,
                 r.flock.empty() ? std::string("NAME") : r.flock.front().butterfly);
  // The columns' padding leaves blanks at the ends of some lines: none is wanted.
  std::string trimmed;
  for (std::size_t at = 0; at < o.size();) {
    const std::size_t eol = o.find('\n', at);
    std::string_view l(o.data() + at, eol - at);
    while (!l.empty() && l.back() == ' ') l.remove_suffix(1);
    trimmed.append(l);
    trimmed += '\n';
    at = eol + 1;
  }
  return trimmed;
}

}  // namespace

std::string motion_table(const MotionReport& r) {
  if (!r.flock.empty()) return flock_table(r);
  std::string o;
  auto out = std::back_inserter(o);
  fmt::format_to(out, "motion: {}, {} rows, {:.1f} s ({:.1f} s running{}), every {:.3g} ms; joints grouped by {}\n",
                 r.butterfly.empty() ? r.path : fmt::format("{}, butterfly {}", r.path, r.butterfly), r.rows,
                 r.duration_s, r.running_s, r.has_state ? "" : ": no state column, every row counted", r.dt_s * 1e3,
                 r.grouping);
  fmt::format_to(out, "  flap        {} cycles of {} (top to top of its command)\n", r.cycles, r.reference);
  fmt::format_to(out, "  frequency   p5 / p50 / p95  {} / {} / {} Hz\n", num(r.frequency_hz.p5, 2),
                 num(r.frequency_hz.p50, 2), num(r.frequency_hz.p95, 2));
  fmt::format_to(out, "  stroke      p5 / p50 / p95  {} / {} / {}° peak to peak\n", num(r.stroke_deg.p5, 1),
                 num(r.stroke_deg.p50, 1), num(r.stroke_deg.p95, 1));
  fmt::format_to(out, "  vs speed    per cycle: frequency Pearson {} Spearman {}; stroke Pearson {} Spearman {}\n",
                 signed_num(r.frequency_vs_speed.pearson, 3), signed_num(r.frequency_vs_speed.spearman, 3),
                 signed_num(r.stroke_vs_speed.pearson, 3), signed_num(r.stroke_vs_speed.spearman, 3));
  fmt::format_to(out, "  period      change cycle to cycle p50 {}%, p95 {}%, max {}%\n",
                 num(100 * r.period_change_p50, 2), num(100 * r.period_change_p95, 2),
                 num(100 * r.period_change_max, 2));
  fmt::format_to(out, "  jerk        p99 {} °/s³, steady sinusoid at p50 frequency and stroke {} °/s³, ratio x{}\n",
                 num(r.jerk_p99_dps3, 0), num(r.steady_jerk_dps3, 0), num(r.jerk_ratio, 2));
  fmt::format_to(out, "  hesitations {} over all joints, {} per minute of running\n", r.hesitations,
                 num(r.hesitations_per_min, 2));
  fmt::format_to(out, "  phase       worst |error| over cycles: flaps {}°, other joints {}° (in {})\n",
                 num(r.flap_phase_error_max_deg, 3), num(r.other_phase_error_max_deg, 3),
                 r.phase_in_flap_phase ? "the performer's flap phase" : "time, at each cycle's mean frequency");
  if (r.glides >= 0)
    fmt::format_to(out,
                   "  glides      {} while running, {:.1f} s ({:.1f}% of running); their strokes, and {:g} s after "
                   "each, are left out above\n",
                   r.glides, r.glide_s, r.running_s > 0 ? 100.0 * r.glide_s / r.running_s : 0.0, kGlideRegrowS);
  if (r.guard_clips_total >= 0)
    fmt::format_to(out, "  guard       {} clips while running, {} in all\n", r.guard_clips_running,
                   r.guard_clips_total);
  else fmt::format_to(out, "  guard       n/a (no guard_clips column)\n");
  if (r.laps) {
    const auto& l = *r.laps;
    fmt::format_to(out,
                   "  laps        {} whole laps while running, {} through every one of {} keypoints; time {} s ± {} "
                   "(min {}, max {})\n",
                   l.laps, l.laps_every_keypoint, l.keypoints, num(l.time_mean_s, 2), num(l.time_sd_s, 2),
                   num(l.time_min_s, 2), num(l.time_max_s, 2));
    fmt::format_to(out, "  path        lap to lap deviation rms p50 {} m, mean {} m (min {}, max {})\n",
                   num(l.deviation_p50_m, 3), num(l.deviation_mean_m, 3), num(l.deviation_min_m, 3),
                   num(l.deviation_max_m, 3));
  } else {
    fmt::format_to(out, "  laps        n/a (no keypoint column)\n");
  }
  fmt::format_to(out, "  limiter     tempo x{} (min x{}), amplitude x{} (min x{}) while running\n",
                 num(r.tempo_mean, 3), num(r.tempo_min, 3), num(r.amp_mean, 3), num(r.amp_min, 3));
  fmt::format_to(out, "  joints      stroke p50 (°), jerk p99 / steady sinusoid (°/s³), hesitations, phase "
                      "against, expected, error mean / worst (°):\n");
  for (const auto& j : r.joints) {
    fmt::format_to(out, "    {:<18} {:<6} {:>7} {:>10} / {:>10} x{:<6} {:>3}", j.name, j.angle.empty() ? "-" : j.angle,
                   num(j.stroke_p50_deg, 1), num(j.jerk_p99_dps3, 0), num(j.steady_jerk_dps3, 0), num(j.jerk_ratio, 2),
                   j.hesitations);
    if (!j.phase_against.empty())
      fmt::format_to(out, "  vs {:<18} {:>7} {:>8} / {:>7}", j.phase_against, signed_num(j.phase_expected_deg, 1),
                     signed_num(j.phase_error_mean_deg, 3), num(j.phase_error_max_abs_deg, 3));
    o += '\n';
  }
  return o;
}

namespace {

/// The report's fields as JSON, without the braces round them.
std::string json_fields(const MotionReport& r) {
  std::string o;
  auto out = std::back_inserter(o);
  if (!r.butterfly.empty()) fmt::format_to(out, "\"butterfly\": {}, ", json_string(r.butterfly));
  fmt::format_to(out, "\"trace\": {}, \"grouping\": {}, \"rows\": {}, \"duration_s\": {}, \"running_s\": {}, ",
                 json_string(r.path), json_string(r.grouping), r.rows, json_number(r.duration_s),
                 json_number(r.running_s));
  fmt::format_to(out, "\"dt_s\": {}, \"has_state\": {}, \"reference\": {}, \"cycles\": {}, ", json_number(r.dt_s),
                 r.has_state ? "true" : "false", json_string(r.reference), r.cycles);
  fmt::format_to(out, "\"frequency_hz\": {}, \"stroke_deg\": {}, \"frequency_vs_speed\": {}, \"stroke_vs_speed\": {}, ",
                 json_spread(r.frequency_hz), json_spread(r.stroke_deg), json_corr(r.frequency_vs_speed),
                 json_corr(r.stroke_vs_speed));
  fmt::format_to(out, "\"period_change\": {{\"p50\": {}, \"p95\": {}, \"max\": {}}}, ",
                 json_number(r.period_change_p50), json_number(r.period_change_p95), json_number(r.period_change_max));
  fmt::format_to(out, "\"jerk\": {{\"p99_dps3\": {}, \"steady_dps3\": {}, \"ratio\": {}}}, ",
                 json_number(r.jerk_p99_dps3), json_number(r.steady_jerk_dps3), json_number(r.jerk_ratio));
  fmt::format_to(out, "\"hesitations\": {{\"count\": {}, \"per_minute\": {}}}, ", r.hesitations,
                 json_number(r.hesitations_per_min));
  fmt::format_to(out, "\"phase_error_max_deg\": {{\"flaps\": {}, \"others\": {}}}, \"phase_in\": {}, ",
                 json_number(r.flap_phase_error_max_deg), json_number(r.other_phase_error_max_deg),
                 json_string(r.phase_in_flap_phase ? "flap_phase" : "time"));
  if (r.glides >= 0)
    fmt::format_to(out, "\"glides\": {{\"count\": {}, \"seconds\": {}}}, ", r.glides, json_number(r.glide_s));
  else o += "\"glides\": null, ";
  if (r.guard_clips_total >= 0)
    fmt::format_to(out, "\"guard_clips\": {{\"running\": {}, \"total\": {}}}, ", r.guard_clips_running,
                   r.guard_clips_total);
  else o += "\"guard_clips\": null, ";
  if (r.laps) {
    const auto& l = *r.laps;
    fmt::format_to(out,
                   "\"laps\": {{\"keypoints\": {}, \"count\": {}, \"every_keypoint\": {}, \"time_s\": {{\"mean\": {}, "
                   "\"sd\": {}, \"min\": {}, \"max\": {}}}, \"deviation_m\": {{\"p50\": {}, \"mean\": {}, \"min\": {}, "
                   "\"max\": {}}}}}, ",
                   l.keypoints, l.laps, l.laps_every_keypoint, json_number(l.time_mean_s), json_number(l.time_sd_s),
                   json_number(l.time_min_s), json_number(l.time_max_s), json_number(l.deviation_p50_m),
                   json_number(l.deviation_mean_m), json_number(l.deviation_min_m), json_number(l.deviation_max_m));
  } else {
    o += "\"laps\": null, ";
  }
  fmt::format_to(out, "\"limiter\": {{\"tempo_mean\": {}, \"tempo_min\": {}, \"amp_mean\": {}, \"amp_min\": {}}}, ",
                 json_number(r.tempo_mean), json_number(r.tempo_min), json_number(r.amp_mean), json_number(r.amp_min));
  o += "\"joints\": [";
  for (std::size_t i = 0; i < r.joints.size(); ++i) {
    const auto& j = r.joints[i];
    fmt::format_to(out,
                   "{}{{\"name\": {}, \"angle\": {}, \"sign\": {}, \"stroke_p50_deg\": {}, \"jerk_p99_dps3\": {}, "
                   "\"steady_jerk_dps3\": {}, \"jerk_ratio\": {}, \"hesitations\": {}, \"phase\": ",
                   i ? ", " : "", json_string(j.name), j.angle.empty() ? "null" : json_string(j.angle),
                   json_number(j.sign), json_number(j.stroke_p50_deg), json_number(j.jerk_p99_dps3),
                   json_number(j.steady_jerk_dps3), json_number(j.jerk_ratio), j.hesitations);
    if (j.phase_against.empty()) {
      o += "null}";
    } else {
      fmt::format_to(out,
                     "{{\"against\": {}, \"expected_deg\": {}, \"error_mean_deg\": {}, \"error_max_abs_deg\": {}}}}}",
                     json_string(j.phase_against), json_number(j.phase_expected_deg),
                     json_number(j.phase_error_mean_deg), json_number(j.phase_error_max_abs_deg));
    }
  }
  o += "]";
  return o;
}

std::string json_worst(const FlockWorst& w) {
  return fmt::format("{{\"value\": {}, \"butterfly\": {}}}", json_number(w.value),
                     w.butterfly.empty() ? "null" : json_string(w.butterfly));
}

}  // namespace

std::string motion_json(const MotionReport& r) {
  std::string o = fmt::format("{{{}", json_fields(r));
  if (!r.flock.empty()) {
    auto out = std::back_inserter(o);
    const auto& k = r.worst;
    fmt::format_to(out,
                   ", \"worst\": {{\"cycles\": {}, \"stroke_p50_deg\": {}, \"frequency_vs_speed_spearman\": {}, "
                   "\"period_change_p95\": {}, \"jerk_ratio\": {}, \"hesitations\": {}, \"phase_error_deg\": {}, "
                   "\"laps\": {}}}",
                   json_worst(k.cycles), json_worst(k.stroke_p50_deg), json_worst(k.spearman),
                   json_worst(k.period_change_p95), json_worst(k.jerk_ratio), json_worst(k.hesitations),
                   json_worst(k.phase_error_deg), json_worst(k.laps));
    o += ", \"flock\": [";
    for (std::size_t i = 0; i < r.flock.size(); ++i) {
      const auto& b = r.flock[i];
      if (i) o += ", ";
      if (b.error.empty()) fmt::format_to(out, "{{{}}}", json_fields(b));
      else fmt::format_to(out, "{{\"butterfly\": {}, \"error\": {}}}", json_string(b.butterfly), json_string(b.error));
    }
    o += "]";
  }
  o += "}\n";
  return o;
}

}  // namespace papilio::app
