#include "papilio/control/performer.hpp"

#include <algorithm>
#include <cmath>

#include "papilio/flight/units.hpp"

namespace papilio::control {

void SpeedWindow::reset() { count_ = 0; }

void SpeedWindow::push(double v) {
  const double before = count_ > 0 ? prefix_[static_cast<std::size_t>((count_ - 1) % kMaxSamples)] : 0.0;
  prefix_[static_cast<std::size_t>(count_ % kMaxSamples)] = before + v;
  ++count_;
  // Once a lap of the ring, every sum is made relative to the oldest one kept: the differences
  // mean() takes stay differences of numbers of the window's own size, however long it runs.
  if (count_ % kMaxSamples == 0) {
    const double oldest = prefix_[0];
    for (double& p : prefix_) p -= oldest;
  }
}

double SpeedWindow::mean(int n) const {
  if (count_ == 0) return 0.0;
  const std::int64_t k = std::clamp<std::int64_t>(n, 1, std::min<std::int64_t>(count_, kMaxSamples - 1));
  const double last = prefix_[static_cast<std::size_t>((count_ - 1) % kMaxSamples)];
  const double first = count_ > k ? prefix_[static_cast<std::size_t>((count_ - 1 - k) % kMaxSamples)] : 0.0;
  // The sum before sample 0 is 0; by the first rebase count_ > k, so it is never needed after.
  return (last - first) / static_cast<double>(k);
}

Performer::Performer(const flight::ManeuverParams& params, const MotionLimiter& limiter)
    : params_(params), limiter_(&limiter) {
  for (int i = 0; i < flight::kAngleCount; ++i)
    source_[i] = flight::accumulator_of(params_, static_cast<flight::Angle>(i));
  reset();
}

void Performer::reset() {
  acc_ = {};
  gliding_ = false;
  glide_ = 0.0;
  for (int i = 0; i < flight::kAngleCount; ++i) angles_.v[i] = flight::deg2rad(params_.angle[i].mean_deg);
}

void Performer::steady_flap(double speed_norm, double tempo, double& freq_hz, double& level) const {
  const double sigma = flight::logistic(speed_norm, params_.sigma_steepness, params_.sigma_midpoint);
  freq_hz = params_.angle[flap()].freq_max_hz * sigma * tempo;
  level = sigma;
  limiter_->perform(flap(), freq_hz, level);
}

void Performer::step(double dt, double freq_speed_norm, double level_speed_norm, double tempo) {
  const double sigma_f = flight::logistic(freq_speed_norm, params_.sigma_steepness, params_.sigma_midpoint);
  const double sigma_l = flight::logistic(level_speed_norm, params_.sigma_steepness, params_.sigma_midpoint);
  // A glide eases in and out over one performed stroke (at least kMinGlideBlendS), so the stroke
  // it takes away, or gives back, moves the level as smoothly as a change of speed does.
  const double stroke_s = std::max(kMinGlideBlendS, 1.0 / std::max(acc_[flap()].freq, 1e-6));
  glide_ = std::clamp(glide_ + (gliding_ ? dt : -dt) / stroke_s, 0.0, 1.0);
  const double held = glide_ * glide_ * (3.0 - 2.0 * glide_);  // smoothstep
  for (int o = 0; o < flight::kAngleCount; ++o) {
    if (source_[o] != o) continue;
    Accumulator& a = acc_[o];
    a.wanted_freq = params_.angle[o].freq_max_hz * sigma_f * tempo;
    a.wanted_level = sigma_l * (1.0 - held);
    // The curve is read at the flapping stroke, and the glide then takes the stroke away: the
    // frequency stays the one the flapping will take up at, not the faster one a small stroke
    // would allow.
    double f_goal = a.wanted_freq, l_goal = sigma_l;
    limiter_->perform(o, f_goal, l_goal);
    l_goal *= 1.0 - held;
    // Each heads for its goal only as far as the envelope allows at the other's present value, so
    // the pair stays inside it while they move at their different paces.
    f_goal = std::min(f_goal, limiter_->envelope_hz(o, a.level));
    l_goal = std::min(l_goal, limiter_->envelope_level(o, a.freq));
    const double lag = lag_s(a.freq);
    const double k = std::min(1.0, dt / lag);
    const double f_before = a.freq;
    a.freq_lag += k * (f_goal - a.freq_lag);
    a.freq += k * (a.freq_lag - a.freq);
    // The level moves around mid-stroke only: sin² of the owner's own phase, 1/2 on average (hence
    // the 2), zero at both stroke ends.
    const double s = std::sin(a.phase + flight::deg2rad(params_.angle[o].phase_deg));
    a.level_lag += k * (l_goal - a.level_lag);
    // Into a glide the wings settle wherever they are in the stroke: a stroke end held short is
    // the glide's pose coming, not a hesitation.
    a.level += (held > 0.0 && gliding_ ? k : std::min(1.0, 2.0 * s * s * k)) * (a.level_lag - a.level);
    // Trapezoidal phase increment: exact for a linearly changing frequency.
    a.phase += flight::kTwoPi * 0.5 * (f_before + a.freq) * dt;
    if (a.phase >= flight::kTwoPi) a.phase = std::fmod(a.phase, flight::kTwoPi);
  }
  for (int i = 0; i < flight::kAngleCount; ++i) {
    const Accumulator& a = acc_[source_[i]];
    const flight::AngleParams& p = params_.angle[i];
    angles_.v[i] = flight::deg2rad(p.amp_pp_deg * 0.5) * a.level * std::cos(a.phase + flight::deg2rad(p.phase_deg)) +
                   flight::deg2rad(p.mean_deg);
  }
}

double Performer::lag_s(double freq_hz) { return std::clamp(kLagCycles / std::max(freq_hz, 1e-6), kMinLagS, kMaxLagS); }

double Performer::response_delay_s() const { return 2.0 * lag_s(acc_[flap()].freq); }

double Performer::amplitude_scale() const {
  const Accumulator& a = acc_[flap()];
  // In a glide (or from rest) the wish is no stroke at all: there is nothing the limiter holds back.
  return a.wanted_level > kNoStrokeLevel ? a.level / a.wanted_level : 1.0;
}

double Performer::tempo_scale() const {
  const Accumulator& a = acc_[flap()];
  return a.wanted_freq > 0.0 ? a.freq / a.wanted_freq : 1.0;
}

}  // namespace papilio::control
