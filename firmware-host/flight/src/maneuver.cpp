#include "papilio/flight/maneuver.hpp"

#include <algorithm>
#include <cmath>

#include "papilio/flight/units.hpp"

namespace papilio::flight {

double logistic(double s, double steepness, double midpoint) {
  s = std::clamp(s, 0.0, 1.0);
  return 1.0 / (1.0 + std::exp(-steepness * (s - midpoint)));
}

namespace {
// C1 smoothstep: zero slope at both ends, so a blended amplitude or frequency never kinks the angle.
double smoothstep(double x) { return x * x * (3.0 - 2.0 * x); }
double smoothstep_slope(double x) { return 6.0 * x * (1.0 - x); }
// The Hermite basis that carries a start slope: 0 at both ends, slope 1 at 0 and 0 at 1.
double carry(double x) { return x * (1.0 - x) * (1.0 - x); }
double carry_slope(double x) { return (1.0 - x) * (1.0 - 3.0 * x); }
}  // namespace

// Between two positive values the blend is geometric (in log space): then the product of two
// blended parameters (amplitude × frequency, a joint's peak velocity) never overshoots both ends,
// which a linear blend of one rising and one falling parameter does. From or to (nearly) zero, or
// with a start slope steep against its start, it is linear: in log space the start slope is divided
// by the start value, and from a small value that grows without bound (a glide's end, when the level
// leaves zero while it still falls).
namespace {
constexpr double kGeometricMin = 1e-3;
constexpr double kMaxLogSlope = 4.0;  // |slope| / from: the carry term then scales by e^±0.6 at most
bool geometric(const Blended& b) {
  return b.from >= kGeometricMin && b.to >= kGeometricMin && std::abs(b.start_slope) <= kMaxLogSlope * b.from;
}
}  // namespace

double Blended::value() const {
  const double h = progress;
  if (h >= 1.0) return to;
  if (geometric(*this)) return from * std::exp(std::log(to / from) * smoothstep(h) + (start_slope / from) * carry(h));
  return from + (to - from) * smoothstep(h) + start_slope * carry(h);
}
double Blended::slope() const {
  const double h = progress;
  if (h >= 1.0) return 0.0;
  if (geometric(*this))
    return value() * (std::log(to / from) * smoothstep_slope(h) + (start_slope / from) * carry_slope(h));
  return (to - from) * smoothstep_slope(h) + start_slope * carry_slope(h);
}
void Blended::retarget(double target) {
  const double v = value();
  const double m = slope();
  from = v;
  to = target;
  progress = 0.0;
  start_slope = m;
}

int accumulator_of(const ManeuverParams& params, Angle a) {
  int src = static_cast<int>(a);
  for (int hops = 0; hops < kAngleCount; ++hops) {
    const int next = static_cast<int>(params.angle[src].follows);
    if (next == src) break;
    src = next;
  }
  return src;
}

std::optional<Angle> angle_from_name(std::string_view name) {
  for (int i = 0; i < kAngleCount; ++i)
    if (kAngleNames[i] == name) return static_cast<Angle>(i);
  return std::nullopt;
}

Maneuver::Maneuver(const ManeuverParams& params) : params_(params) {
  params_.window_cycles = std::clamp(params_.window_cycles, 1, kMaxWindow);
  for (int i = 0; i < kAngleCount; ++i) source_[i] = accumulator_of(params_, static_cast<Angle>(i));
  for (int i = 0; i < kAngleCount; ++i) drives_[source_[i]] = true;
  for (int i = 0; i < kAngleCount; ++i) {
    const AngleParams& p = params_.angle[i];
    shape_[i] = {deg2rad(p.amp_pp_deg * 0.5), deg2rad(p.phase_deg), deg2rad(p.mean_deg), i};
    // Angles on one accumulator with the same phase offset have the same argument, bit for bit:
    // the first of them computes its cosine and sine for all (the default pose has five angles
    // on one accumulator and three distinct offsets).
    for (int j = 0; j < i; ++j)
      if (source_[j] == source_[i] && shape_[j].phase_rad == shape_[i].phase_rad) {
        shape_[i].trig_from = j;
        break;
      }
  }
  for (int i = 0; i < kAngleCount; ++i) {
    acc_[i].freq_max_hz = params_.angle[i].freq_max_hz;
    // The first step re-evaluates at once, so start-up ramps from rest without waiting a cycle.
    acc_[i].since_update_s = params_.max_update_interval_s;
  }
  angles_ = mean_pose();
}

AngleSet Maneuver::mean_pose() const {
  AngleSet pose;
  for (int i = 0; i < kAngleCount; ++i) pose.v[i] = deg2rad(params_.angle[i].mean_deg);
  return pose;
}

void Maneuver::set_gliding(bool on) {
  if (on == gliding_) return;
  gliding_ = on;
  // Re-evaluated at the next step, not at the next cycle's start.
  for (Accumulator& acc : acc_) acc.since_update_s = params_.max_update_interval_s;
}

double Maneuver::blend_rate(double freq_hz) const {
  const double by_cycle = freq_hz / std::max(params_.blend_cycle_fraction, 1e-6);
  const double by_time = 1.0 / std::max(params_.blend_max_s, 1e-6);
  return std::max(by_cycle, by_time);
}

void Maneuver::update_parameters(Accumulator& acc, double speed_norm, double tempo) const {
  const double sigma = logistic(speed_norm, params_.sigma_steepness, params_.sigma_midpoint);
  const double f_now = acc.freq_max_hz * sigma * tempo;
  const double l_now = sigma;
  double f_next = f_now;
  double l_next = l_now;
  if (acc.hist_count > 0) {
    double f_sum = 0.0;
    double l_sum = 0.0;
    for (int k = 0; k < acc.hist_count; ++k) {
      f_sum += acc.hist_freq[k];
      l_sum += acc.hist_level[k];
    }
    f_next = 0.5 * (f_sum / acc.hist_count) + 0.5 * f_now;
    l_next = 0.5 * (l_sum / acc.hist_count) + 0.5 * l_now;
  }
  // A glide holds the wings (level 0) at once; its zeros stay out of the history, so the flapping
  // after it takes up where it was.
  if (gliding_) {
    acc.freq.retarget(f_next);
    acc.level.retarget(0.0);
    acc.since_update_s = 0.0;
    return;
  }
  acc.hist_freq[acc.hist_next] = f_next;
  acc.hist_level[acc.hist_next] = l_next;
  acc.hist_next = (acc.hist_next + 1) % params_.window_cycles;
  acc.hist_count = std::min(acc.hist_count + 1, params_.window_cycles);
  acc.freq.retarget(f_next);
  acc.level.retarget(l_next);
  acc.since_update_s = 0.0;
}

void Maneuver::step(double dt, double speed_norm, double tempo) {
  std::array<double, kAngleCount> level_rate{};
  for (int i = 0; i < kAngleCount; ++i) {
    if (source_[i] != i) continue;
    Accumulator& acc = acc_[i];
    acc.since_update_s += dt;
    if (acc.since_update_s >= params_.max_update_interval_s) update_parameters(acc, speed_norm, tempo);

    const double f0 = acc.freq.value();
    const double rate = blend_rate(f0);
    const double dprog = rate * dt;
    const bool blending = acc.freq.progress < 1.0 || acc.level.progress < 1.0;
    acc.freq.progress = std::min(1.0, acc.freq.progress + dprog);
    acc.level.progress = std::min(1.0, acc.level.progress + dprog);
    level_rate[i] = blending ? acc.level.slope() * rate : 0.0;

    // Trapezoidal phase increment keeps Φ exact for a linearly changing f.
    acc.phase += kTwoPi * 0.5 * (f0 + acc.freq.value()) * dt;
    if (acc.phase >= kTwoPi) {
      // A cycle starts at the top of the stroke (Φ = 0): the paper's moment for new parameters.
      acc.phase = std::fmod(acc.phase, kTwoPi);
      ++acc.cycles;
      update_parameters(acc, speed_norm, tempo);
    }
  }
  // Per accumulator, what its angles read: the blended level and frequency, each evaluated once
  // (a blend's value is an exp and a log).
  std::array<double, kAngleCount> level{}, freq{};
  for (int i = 0; i < kAngleCount; ++i) {
    if (!drives_[i]) continue;  // no angle reads it: its memory stays untouched
    level[i] = acc_[i].level.value();
    freq[i] = acc_[i].freq.value();
  }
  std::array<double, kAngleCount> cosine{}, sine{};
  for (int i = 0; i < kAngleCount; ++i) {
    const int src = source_[i];
    const Shape& sh = shape_[i];
    if (sh.trig_from == i) {
      const double arg = acc_[src].phase + sh.phase_rad;
      cosine[i] = std::cos(arg);
      sine[i] = std::sin(arg);
    } else {
      cosine[i] = cosine[sh.trig_from];
      sine[i] = sine[sh.trig_from];
    }
    angles_.v[i] = sh.half_amp_rad * level[src] * cosine[i] + sh.mean_rad;
    rates_.v[i] = sh.half_amp_rad * (level_rate[src] * cosine[i] - level[src] * sine[i] * kTwoPi * freq[src]);
  }
}

double Maneuver::flap_frequency_hz() const { return acc_[source_[1]].freq.value(); }
double Maneuver::flap_amplitude_pp_deg() const { return params_.angle[1].amp_pp_deg * acc_[source_[1]].level.value(); }
double Maneuver::flap_phase() const { return acc_[source_[1]].phase; }
std::uint64_t Maneuver::flap_cycles() const { return acc_[source_[1]].cycles; }

}  // namespace papilio::flight
