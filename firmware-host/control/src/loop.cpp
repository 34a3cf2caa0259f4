#include "papilio/control/loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace papilio::control {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// The time warp aims just under each velocity limit, leaving the guard nothing to clip.
constexpr double kWarpMargin = 0.98;
}  // namespace

namespace {
// The joints of butterfly b, in config order.
std::vector<JointSpec> joints_of(const std::vector<JointSpec>& all, int b) {
  std::vector<JointSpec> own;
  for (const JointSpec& j : all)
    if (j.butterfly == b) own.push_back(j);
  return own;
}
}  // namespace

ControlLoop::Flier::Flier(flight::FlightModel& m, const std::vector<JointSpec>& own, const LimiterParams& l,
                          std::size_t view_count, int substeps)
    : model(&m),
      limiter(own, m.params().maneuver, l),
      performer(m.params().maneuver, limiter),
      trial(performer),
      speed_inputs(static_cast<std::size_t>(substeps), 0.0),
      level_inputs(static_cast<std::size_t>(substeps), 0.0),
      views(view_count, view_model(m)) {}

ControlLoop::ControlLoop(Sculpture sculpture, LoopParams params, LimiterParams limiter)
    : s_(std::move(sculpture)),
      p_(params),
      tracking_(s_.joints.size(), params.period_s,
                {params.tracking_error_deg, params.tracking_timeout_s, params.following_ratio}) {
  if (s_.flock) s_.flight = &s_.flock->butterfly(0);
  if (!s_.flight) throw std::invalid_argument("a sculpture needs a flight model or a flock");
  if (s_.joints.size() > static_cast<std::size_t>(kMaxJoints))
    throw std::invalid_argument("more joints than a loop drives (kMaxJoints)");
  const int count = s_.flock ? s_.flock->size() : 1;
  for (const JointSpec& j : s_.joints)
    if (j.butterfly < 0 || j.butterfly >= count) throw std::invalid_argument("a joint of no butterfly");
  substeps_ = std::clamp(static_cast<int>(std::lround(p_.period_s / s_.flight->params().dt_s)), 1, 1000);
  // Each butterfly's ring holds its model's last preview ticks; before the flight begins every
  // entry is where it starts.
  preview_views_ = static_cast<std::size_t>(std::max(0L, std::lround(p_.preview_s / p_.period_s))) + 1;
  const LimiterParams sampled = sampled_limits(limiter, params.period_s);
  for (int b = 0; b < count; ++b) {
    flight::FlightModel& m = s_.flock ? s_.flock->butterfly(b) : *s_.flight;
    fliers_.push_back(std::make_unique<Flier>(m, joints_of(s_.joints, b), sampled, preview_views_, substeps_));
  }
  for (std::size_t j = 0; j < s_.joints.size(); ++j)
    fliers_[static_cast<std::size_t>(s_.joints[j].butterfly)]->joints.push_back(j);
  butterfly_views_.assign(fliers_.size(), ButterflyView{});
  sample_.butterflies = count;
  sample_.flock = butterfly_views_.data();
  const std::size_t n = s_.joints.size();
  for (std::size_t j = 0; j < n; ++j) {
    guards_.emplace_back(s_.joints[j], p_.period_s);
    guards_.back().reset(home_degrees(s_.joints[j], maneuver_of(j)));
  }
  scratch_from_.assign(n, 0.0);
  scratch_v_.assign(n, 0.0);
  scratch_to_.assign(n, 0.0);
  sourced_deg_.assign(n, 0.0);
  for (const JointSpec& j : s_.joints) gain_max_.push_back(j.gain);
  gain_wanted_ = gain_max_;
  frames_.assign(s_.buses.size(), hal::ServoFrame{});
  feedback_.assign(s_.buses.size(), hal::ServoFeedback{});
  feedback_ok_.assign(s_.buses.size(), false);
  delivery_.assign(s_.buses.size(), DeliveryWindow{});
  bus_skew_ = BusSkew(s_.buses.size(), 64);  // a tick still unsent by some bus 64 ticks on expires
  for (const JointSpec& j : s_.joints) {
    hal::ServoFrame& f = frames_.at(static_cast<std::size_t>(j.bus));
    f.count = std::max(f.count, j.channel + 1);
  }
  sample_.joints = static_cast<int>(n);
}

long ControlLoop::guard_clips() const {
  long c = pulse_clips_;
  for (const JointGuard& g : guards_) c += g.clips();
  return c;
}

bool ControlLoop::set_joint_gain(std::size_t j, double gain) {
  if (j >= gain_max_.size()) return false;
  const double held = std::isfinite(gain) ? std::clamp(gain, 0.0, gain_max_[j]) : gain_wanted_[j];
  gain_wanted_[j] = held;
  return held == gain;
}

void ControlLoop::ease_gains() {
  const double step = kGainPerSecond * p_.period_s;
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    double& g = s_.joints[j].gain;
    if (g != gain_wanted_[j]) g = g + std::clamp(gain_wanted_[j] - g, -step, step);
  }
}

bool ControlLoop::start(std::string& error) {
  for (hal::ServoBus* b : s_.buses) b->watch_rate(p_.bus_rate_warn_fraction, p_.bus_rate_window_s);
  if (!io_.open(p_.period_s, error)) return false;  // the buses, at this rate, with power off
  start_ns_ = s_.clock->now_ns();
  loop_ns_ = start_ns_;
  period_ns_ = static_cast<std::int64_t>(std::llround(p_.period_s * 1e9));
  deadline_ns_ = start_ns_;
  last_tick_ns_ = start_ns_;
  read_feedback();
  rejoin_.assign(s_.buses.size(), Rejoin{});
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    rejoin_[b].outputs_lost = s_.buses[b]->health().outputs_lost;
    // Planned once here so the ramp's storage exists before the first tick needs it.
    rejoin_[b].ramp.plan(s_.joints, scratch_from_, scratch_v_, scratch_from_, p_.homing_fraction, p_.homing_min_s);
  }
  rest_ramp_.plan(s_.joints, scratch_from_, scratch_v_, scratch_from_, p_.homing_fraction, p_.homing_min_s);
  supervisor_.start();
  begin_homing();
  return true;
}

const double* ControlLoop::tracked_feedback() {
  // Feedback from a bus that is failing, or that is older than a few ticks (a device that stopped
  // answering while its link still takes frames), is only the last reading repeated: judging the
  // servo by it would blame the servo for the bus. bus_timeout_s judges the bus instead.
  const auto stale_ns = std::max<std::int64_t>(100'000'000, 5 * period_ns_);
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    const auto b = static_cast<std::size_t>(s_.joints[j].bus);
    const bool fresh = feedback_ok_[b] && feedback_[b].age_ns <= stale_ns && s_.buses[b]->health().failing_for_ns == 0;
    tracked_fb_[j] = fresh ? sample_.fb_deg[j] : std::numeric_limits<double>::quiet_NaN();
  }
  return tracked_fb_.data();
}

void ControlLoop::watch_outputs_lost() {
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    const std::uint64_t lost = s_.buses[b]->health().outputs_lost;
    if (lost == rejoin_[b].outputs_lost) continue;
    rejoin_[b].outputs_lost = lost;
    // Homing, stopping and parking ramp from where they were told to; only the flight must wait.
    if (supervisor_.state() == SafetyState::running) begin_rejoin(b);
  }
}

void ControlLoop::watch_buses_out() {
  for (std::size_t b = 0; b < s_.buses.size() && b < 32; ++b) {
    if (critical(b)) continue;
    const std::uint32_t bit = 1U << b;
    const bool out = static_cast<double>(s_.buses[b]->health().failing_for_ns) * 1e-9 > p_.bus_timeout_s;
    if (out) {
      buses_out_ |= bit;
    } else if (buses_out_ & bit) {
      // Back: where its servos are is unknown after the outage, so its joints home again from
      // their feedback and blend into the flight, as after lost outputs.
      buses_out_ &= ~bit;
      if (supervisor_.state() == SafetyState::running) begin_rejoin(b);
    }
  }
}

void ControlLoop::begin_rejoin(std::size_t b) {
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    const double at = guards_[j].position();
    scratch_from_[j] = scratch_to_[j] = at;  // the other buses' joints: no move in this plan
    scratch_v_[j] = 0.0;
    if (static_cast<std::size_t>(s_.joints[j].bus) != b) continue;
    // Where the servo is, as homing at start-up does: its last command means nothing now.
    const double fb = sample_.fb_deg[j];
    guards_[j].reset(std::isfinite(fb) ? fb : at);
    tracking_.forget(j);
    scratch_from_[j] = guards_[j].position();
    scratch_to_[j] = home_degrees(s_.joints[j], maneuver_of(j));
  }
  rejoin_[b].ramp.plan(s_.joints, scratch_from_, scratch_v_, scratch_to_, p_.homing_fraction, p_.homing_min_s);
  rejoin_[b].start_ns = loop_ns_;
}

double ControlLoop::rejoining_degrees(std::size_t j, double flight_deg) {
  Rejoin& r = rejoin_[static_cast<std::size_t>(s_.joints[j].bus)];
  if (r.start_ns < 0) return flight_deg;
  const double t = static_cast<double>(loop_ns_ - r.start_ns) * 1e-9;
  if (t < r.ramp.duration()) return r.ramp.at(j, t);
  // At home, the joint blends into the flight over rejoin_blend_s(), with a smoothstep, so it
  // leaves home at rest and meets the flight at the flight's own velocity.
  const double u = (t - r.ramp.duration()) / rejoin_blend_s();
  if (u >= 1.0) return flight_deg;  // this bus is done: command_joints() clears start_ns
  const double home = home_degrees(s_.joints[j], maneuver_of(j));
  return home + u * u * (3.0 - 2.0 * u) * (flight_deg - home);
}

void ControlLoop::begin_homing() {
  // From wherever the servos are (their feedback), at rest, to the home pose.
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    const double fb = sample_.fb_deg[j];
    const double from = std::isfinite(fb) ? fb : guards_[j].position();
    guards_[j].reset(from);
    scratch_from_[j] = guards_[j].position();
    scratch_v_[j] = 0.0;
    scratch_to_[j] = home_degrees(s_.joints[j], maneuver_of(j));
  }
  ramp_.plan(s_.joints, scratch_from_, scratch_v_, scratch_to_, p_.homing_fraction, p_.homing_min_s);
  ramp_start_ns_ = loop_ns_;
}

void ControlLoop::plan_from_commands(JointRamp& ramp, double (*pose)(const JointSpec&, const flight::ManeuverParams&),
                                     double fraction, double min_s) {
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    scratch_from_[j] = guards_[j].position();
    scratch_v_[j] = guards_[j].velocity();
    scratch_to_[j] = pose(s_.joints[j], maneuver_of(j));
  }
  ramp.plan(s_.joints, scratch_from_, scratch_v_, scratch_to_, fraction, min_s);
}

void ControlLoop::begin_stopping() {
  // From the current command and its velocity, so the stop starts without a jerk in slope.
  plan_from_commands(ramp_, park_degrees, p_.stopping_fraction, p_.stopping_min_s);
  // The ramp starts from the last command, which was the previous tick's: this tick is its second.
  ramp_start_ns_ = loop_ns_ - period_ns_;
}

void ControlLoop::begin_running() {
  // The joints' own maneuver starts from rest at the home pose, so the first stroke grows from zero.
  for (auto& f : fliers_) {
    f->performer.reset();
    f->speed_window.reset();
    f->warp = 1.0;
  }
  tracking_.reset();
  for (Rejoin& r : rejoin_) r.start_ns = -1;  // the whole sculpture starts from rest at home
  // A joint source drives the joints once it has a frame; until then they rest where homing left them.
  following_ = true;  // so that poll_joint_source() plans the rest ramp, from home to home, if none
}

void ControlLoop::poll_joint_source() {
  const bool follow = s_.joint_source->poll(sourced_deg_, sample_.sourced);
  if (following_ && !follow) {
    // Nothing drives the joints now: home, from each joint's command and velocity (no kink), within
    // the homing limits, as a stop ramps to its park pose.
    plan_from_commands(rest_ramp_, home_degrees, p_.homing_fraction, p_.homing_min_s);
    rest_start_ns_ = loop_ns_ - period_ns_;  // from the last command, as the stop ramp does
  }
  following_ = follow;
}

double ControlLoop::sourced_degrees(std::size_t j) const {
  if (following_) return sourced_deg_[j];
  return rest_ramp_.at(j, static_cast<double>(loop_ns_ - rest_start_ns_) * 1e-9);
}

ControlLoop::SpeedWindows ControlLoop::speed_windows(const Flier& f, double dt) const {
  const double model_hz = f.model->maneuver().flap_frequency_hz();
  const double perf_hz = f.performer.flap_frequency_hz();
  const double longest_s = SpeedWindow::kMaxSamples * dt;
  const double model_beat_s = model_hz > 0.0 ? 1.0 / model_hz : longest_s;
  // The sculpture's own last two strokes, at least the model's wingbeat: the past that best
  // predicts the stroke to come, and the stroke's window with a preview too (a stroke that changed
  // faster would jerk).
  const double strokes_s = std::max(model_beat_s, perf_hz > 0.0 ? 2.0 / perf_hz : longest_s);
  double freq_s = strokes_s;
  if (f.views.size() > 1) {
    // With a preview of D the newest sample is D ahead of the stroke being performed. The
    // frequency's window is centred where its response lands, its two lags' delay L from now: it
    // spans now - L ± (D - L) on the performed timeline, at least one model wingbeat.
    const double preview = static_cast<double>(f.views.size() - 1) * p_.period_s;
    freq_s = std::max(model_beat_s, 2.0 * (preview - f.performer.response_delay_s()));
  }
  auto samples = [&](double s) {
    return static_cast<int>(std::lround(std::min(s / dt, double{SpeedWindow::kMaxSamples})));
  };
  return {samples(freq_s), samples(strokes_s)};
}

void ControlLoop::advance_joint_maneuver(Flier& f, double dt) {
  // The performer plans within the limits; its moves between plans could still ask for more (a
  // hair, at most). Then the joints' time runs slower this tick, for every joint at once, so phases
  // stay coupled.
  // To first order a warp k scales this tick's motion by k, so each joint bounds k linearly:
  // |k v1| <= vmax and |k v1 - v_prev| <= amax T, with v1 its velocity at full speed.
  const double tempo = f.model->tempo();
  const double T = p_.period_s;
  const auto& mp = f.model->params().maneuver;
  f.trial = f.performer;
  for (int k = 0; k < substeps_; ++k)
    f.trial.step(dt, f.speed_inputs[static_cast<std::size_t>(k)], f.level_inputs[static_cast<std::size_t>(k)], tempo);
  double lo = 0.0, hi = 1.0;
  for (const std::size_t j : f.joints) {
    const JointSpec& js = s_.joints[j];
    const double v1 = (joint_degrees(js, f.trial.angles(), mp) - guards_[j].position()) / T;
    if (std::abs(v1) < 1e-9) continue;
    hi = std::min(hi, kWarpMargin * js.max_velocity_dps / std::abs(v1));
    const double dv = kWarpMargin * js.max_accel_dps2 * T;
    const double a = (guards_[j].velocity() - dv) / v1, b = (guards_[j].velocity() + dv) / v1;
    lo = std::max(lo, std::min(a, b));
    hi = std::min(hi, std::max(a, b));
  }
  // An empty interval means no warp satisfies every joint; the slower end is the safer one.
  const double warp = std::clamp(lo <= hi ? hi : std::min(lo, hi), 0.0, 1.0);
  if (warp < 1.0) {
    f.trial = f.performer;
    for (int k = 0; k < substeps_; ++k)
      f.trial.step(dt * warp, f.speed_inputs[static_cast<std::size_t>(k)], f.level_inputs[static_cast<std::size_t>(k)],
                   tempo);
  }
  f.performer = f.trial;
  f.warp = warp;
}

void ControlLoop::command_joints() {
  const SafetyState st = supervisor_.state();
  const double t_ramp = static_cast<double>(loop_ns_ - ramp_start_ns_) * 1e-9;
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    double want;
    switch (st) {
      case SafetyState::running:
        want = rejoining_degrees(
            j, s_.joint_source
                   ? sourced_degrees(j)
                   : joint_degrees(s_.joints[j],
                                   fliers_[static_cast<std::size_t>(s_.joints[j].butterfly)]->performer.angles(),
                                   maneuver_of(j)));
        break;
      case SafetyState::homing:
      case SafetyState::stopping:
      case SafetyState::parked: want = ramp_.at(j, t_ramp); break;  // parked: the ramp's end
      default: want = guards_[j].position(); break;                 // hold
    }
    if (st == SafetyState::estop) {
      // Power is cut: the command follows the servos to where they stopped, so the frame waiting
      // when power returns holds them still, and homing starts without a jump.
      const double fb = sample_.fb_deg[j];
      if (std::isfinite(fb)) guards_[j].reset(fb);
      sample_.cmd_deg[j] = guards_[j].position();
      continue;
    }
    sample_.cmd_deg[j] = guards_[j].apply(want);
  }
  sample_.rejoining_buses = 0;
  for (std::size_t b = 0; b < rejoin_.size(); ++b) {
    Rejoin& r = rejoin_[b];
    if (r.start_ns < 0) continue;
    if (st != SafetyState::running ||
        static_cast<double>(loop_ns_ - r.start_ns) * 1e-9 >= r.ramp.duration() + rejoin_blend_s())
      r.start_ns = -1;
    else if (b < 32) sample_.rejoining_buses |= 1U << b;
  }
}

void ControlLoop::write_buses() {
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    const JointSpec& js = s_.joints[j];
    double& out = frames_[static_cast<std::size_t>(js.bus)].pulse_us[static_cast<std::size_t>(js.channel)];
    const double us = to_pulse_us(js, s_.calibration[j], sample_.cmd_deg[j]);
    // The last line of defence: a loaded calibration and the guard already keep every pulse inside
    // the servo envelope, so a clip here means a bug upstream. It is counted with the guard's clips;
    // a pulse that is not a number keeps the channel's previous one.
    if (us >= kMinPulseUs && us <= kMaxPulseUs) {
      out = us;
      continue;
    }
    ++pulse_clips_;
    if (std::isfinite(us)) out = std::clamp(us, kMinPulseUs, kMaxPulseUs);
    else if (!(out >= kMinPulseUs && out <= kMaxPulseUs)) out = s_.calibration[j].center_us;
  }
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    frames_[b].tick = sample_.tick;  // so each bus can say when this tick's frame reached the wire
    s_.buses[b]->write(frames_[b]);
  }
}

void ControlLoop::read_feedback() {
  for (std::size_t b = 0; b < s_.buses.size(); ++b)
    feedback_ok_[b] = s_.buses[b]->read(feedback_[b]) == hal::Status::ok;
  for (std::size_t j = 0; j < s_.joints.size(); ++j) {
    const JointSpec& js = s_.joints[j];
    const auto b = static_cast<std::size_t>(js.bus);
    const auto c = static_cast<std::size_t>(js.channel);
    const bool ok = feedback_ok_[b] && js.channel < feedback_[b].count && feedback_[b].valid[c];
    sample_.fb_deg[j] = ok ? to_degrees(js, s_.calibration[j], feedback_[b].pulse_us[c]) : kNaN;
  }
}

ControlLoop::ModelView ControlLoop::view_model(const flight::FlightModel& f) {
  const flight::FlightState& fs = f.state();
  ModelView v;
  v.target = f.path().target();
  v.position = fs.position_m;
  v.velocity = fs.velocity_mps;
  for (int a = 0; a < flight::kAngleCount; ++a)
    v.angles_deg[static_cast<std::size_t>(a)] = flight::rad2deg(fs.angles.v[static_cast<std::size_t>(a)]);
  v.keypoint = f.path().index();
  v.heading_deg = flight::rad2deg(fs.heading_rad);
  v.flap_hz = f.maneuver().flap_frequency_hz();
  v.flap_pp_deg = f.maneuver().flap_amplitude_pp_deg();
  v.gliding = fs.gliding;
  return v;
}

void ControlLoop::record_model_views() {
  for (auto& f : fliers_) {
    if (f->views.size() == 1) continue;
    f->view_head = (f->view_head + 1) % f->views.size();
    f->views[f->view_head] = view_model(*f->model);
  }
}

void ControlLoop::fill_sample() {
  sample_.t_s = static_cast<double>(loop_ns_ - start_ns_) * 1e-9;
  sample_.state = supervisor_.state();
  sample_.estops = supervisor_.estops();
  sample_.refused_resets = supervisor_.refused_resets();
  sample_.power = io_.power();
  // Without a preview the model as it is now, cues between flights included; with one, the model
  // as it was preview_s of flight ago (the oldest entry of the ring), which is what the servos
  // perform now.
  const bool running = sample_.state == SafetyState::running;
  sample_.flying = 0;
  for (std::size_t b = 0; b < fliers_.size(); ++b) {
    const Flier& f = *fliers_[b];
    const ModelView v = f.views.size() == 1 ? view_model(*f.model) : f.views[(f.view_head + 1) % f.views.size()];
    ButterflyView& out = butterfly_views_[b];
    out.target = v.target;
    out.position = v.position;
    out.velocity = v.velocity;
    out.angles_deg = v.angles_deg;
    out.keypoint = v.keypoint;
    out.heading_deg = v.heading_deg;
    out.flap_hz = v.flap_hz;
    out.flap_pp_deg = v.flap_pp_deg;
    out.gliding = v.gliding;
    out.amp_scale = f.performer.amplitude_scale();
    out.tempo_scale = f.performer.tempo_scale() * f.warp;
    out.flap_phase_deg = flight::rad2deg(f.performer.flap_phase());
    out.flying = running && (v.gliding || f.performer.flap_level() > Performer::kNoStrokeLevel);
    sample_.flying += out.flying ? 1 : 0;
  }
  const ButterflyView& v = butterfly_views_.front();
  sample_.target = v.target;
  sample_.position = v.position;
  sample_.velocity = v.velocity;
  sample_.angles_deg = v.angles_deg;
  sample_.keypoint = v.keypoint;
  sample_.heading_deg = v.heading_deg;
  sample_.flap_hz = v.flap_hz;
  sample_.flap_pp_deg = v.flap_pp_deg;
  sample_.gliding = v.gliding;
  sample_.amp_scale = v.amp_scale;
  sample_.tempo_scale = v.tempo_scale;
  sample_.flap_phase_deg = v.flap_phase_deg;
  sample_.guard_clips = guard_clips();
  sample_.buses_out = buses_out_;
}

bool ControlLoop::tick(std::int64_t lateness_ns) {
  const std::int64_t now = s_.clock->now_ns();
  // The work is timed on the real clock: under --fast the loop's virtual clock stands still within
  // a tick, and the summary would say every tick took no time at all.
  const std::int64_t work_start = hal::monotonic_ns();
  // Inside the loop time is the tick's nominal time, so a real-time run and a lockstep run compute
  // exactly the same commands whatever the wake-up jitter.
  loop_ns_ = start_ns_ + sample_.tick * period_ns_;
  sample_.lateness_ns = std::max<std::int64_t>(0, lateness_ns);
  lateness_.record(sample_.lateness_ns);
  if (static_cast<double>(sample_.lateness_ns) * 1e-9 > p_.stall_s) stalled_ = true;

  SupervisorInputs in;
  io_.sample(in);  // the e-stop and the reset, read in the tick
  in.stop_requested = stop_requested_.load();
  if (const int b = io_.failing_bus(p_.bus_timeout_s); b >= 0) {
    in.bus_lost = true;
    note_bus_stop(b, BusStopCause::failing, s_.buses[static_cast<std::size_t>(b)]->health());
  }
  check_bus_delivery(in, now);
  in.loop_stalled = stalled_;
  // A servo that stops following (stalled, unplugged, frozen feedback) is a fault while moving:
  // far off its command on average, or its feedback still while the command moves.
  if (supervisor_.state() == SafetyState::running && tracking_.update(sample_.cmd_deg.data(), tracked_feedback())) {
    in.tracking_lost = true;
    if (tracking_loss_.joint < 0) tracking_loss_ = tracking_.loss();
  }
  // A servo that does not follow because its bus delivers too few frames: the bus is the cause.
  if (in.tracking_lost && tracking_loss_.joint >= 0)
    blame_slow_bus(in, s_.joints[static_cast<std::size_t>(tracking_loss_.joint)].bus, now);
  watch_outputs_lost();  // after the tracking check, which a rejoin then restarts for its joints
  watch_buses_out();
  in.overruns = consecutive_overruns_ >= p_.max_consecutive_overruns;
  const SafetyState before = supervisor_.state();
  in.motion_done = (before == SafetyState::homing || before == SafetyState::stopping) &&
                   static_cast<double>(loop_ns_ - ramp_start_ns_) * 1e-9 >= ramp_.duration() - 1e-9;

  SafetyState st = supervisor_.update(in);
  if (supervisor_.changed()) {
    if (st == SafetyState::estop) io_.set_power(false);  // at once, before anything else this tick
    if (st == SafetyState::idle && p_.restart_after_reset && !in.stop_requested) {
      supervisor_.start();
      st = supervisor_.state();
      begin_homing();
    } else if (st == SafetyState::running) {
      begin_running();
    } else if (st == SafetyState::stopping) {
      begin_stopping();
    }
  }
  io_.set_power(supervisor_.power_allowed());

  if (st == SafetyState::running) {
    step_flight();
    record_model_views();
    ease_gains();  // before the time warp reads them, so both see this tick's gains
    const double dt = s_.flight->params().dt_s;
    for (auto& f : fliers_) {
      // The newest model state, as the speed: with a preview the wings ease into a glide as the
      // flight they perform reaches it, and out of it as it ends.
      f->performer.set_gliding(f->model->state().gliding);
      advance_joint_maneuver(*f, dt);
    }
  }
  sample_.sourced = SourcedFrame{};
  if (st == SafetyState::running && s_.joint_source) poll_joint_source();
  command_joints();
  write_buses();
  sample_.write_ns = hal::monotonic_ns();
  read_feedback();
  // A bus that is out (not critical, failing) puts nothing on the wire: its ticks are not the
  // others' skew.
  bus_skew_.observe(sample_.tick, [this](std::size_t b, std::int64_t t) {
    return b < 32 && (buses_out_ & (1U << b)) != 0 ? hal::WireTime{} : s_.buses[b]->wire_time(t);
  });
  fill_sample();
  io_.show(sample_.state, supervisor_.reason(), sample_.t_s);
  ++sample_.tick;
  sample_.work_ns = hal::monotonic_ns() - work_start;
  work_.record(sample_.work_ns);
  last_tick_ns_ = now;
  return !(st == SafetyState::parked || (st == SafetyState::estop && in.stop_requested));
}

void ControlLoop::step_flight() {
  const double dt = s_.flight->params().dt_s;
  for (int k = 0; k < substeps_; ++k) {
    if (!s_.flock) s_.flight->step();
    else if (s_.pool) s_.flock->step(*s_.pool);
    else s_.flock->step();
    // The speed over the model's last wingbeat, or the sculpture's own last two strokes when
    // that is longer: a whole period of the model's swing averages out, and so do the surges of
    // its stroke's slow updates and the turns at each keypoint, which a stroke of the sculpture
    // could not show anyway. The joints see how fast the butterfly flies, not where it is in its
    // stroke.
    for (auto& f : fliers_) {
      f->speed_window.push(f->model->speed_input());
      const SpeedWindows w = speed_windows(*f, dt);
      f->speed_inputs[static_cast<std::size_t>(k)] = f->speed_window.mean(w.freq_samples);
      f->level_inputs[static_cast<std::size_t>(k)] = f->speed_window.mean(w.level_samples);
    }
  }
}

bool ControlLoop::run(std::int64_t max_ticks, TickObserver* observer) {
  // Sleep first, then tick: successive run() calls keep to the same fixed period, because the
  // deadline carries over from one call to the next.
  std::int64_t n = 0;
  if (!deadline_set_) {
    deadline_ns_ = s_.clock->now_ns();
    deadline_set_ = true;
  }
  for (;;) {
    s_.clock->sleep_until(deadline_ns_);
    const bool more = tick(s_.clock->now_ns() - deadline_ns_);
    if (observer) observer->on_tick(sample_);
    if (!more) return false;
    deadline_ns_ += period_ns_;
    const std::int64_t now = s_.clock->now_ns();
    if (now > deadline_ns_) {
      ++overruns_;
      ++consecutive_overruns_;
      if (now - deadline_ns_ > period_ns_) deadline_ns_ = now;  // fell behind: skip, do not burst
    } else {
      consecutive_overruns_ = 0;
    }
    if (max_ticks > 0 && ++n >= max_ticks) return true;
  }
}

// ---- The buses' health beyond failing (docs/contracts.md, "One tick", step 2) ----

namespace {
constexpr std::int64_t kFewestFrames = 10;  // a window of fewer ticks says nothing about a rate
}  // namespace

void ControlLoop::note_bus_stop(int bus, BusStopCause cause, const hal::BusHealth& h) {
  if (lost_bus_ >= 0) return;  // the first bus, and its first cause
  lost_bus_ = bus;
  bus_stop_.bus = bus;
  bus_stop_.cause = cause;
  bus_stop_.frames_ok = h.frames_ok;
}

void ControlLoop::measure(const DeliveryWindow& w, const hal::BusHealth& h, std::int64_t now, BusStop& out) const {
  out.window_s = static_cast<double>(now - w.start_ns - w.forgiven.ns) * 1e-9;
  out.sent = static_cast<std::uint64_t>(sample_.tick - w.tick - w.forgiven.ticks);  // one frame a tick
  out.delivered = h.frames_ok - w.frames_ok;
  out.replaced = h.dropped_frames - w.dropped - w.forgiven.dropped;
  out.sent_hz = out.window_s > 0.0 ? static_cast<double>(out.sent) / out.window_s : 0.0;
  out.delivered_hz = out.window_s > 0.0 ? static_cast<double>(out.delivered) / out.window_s : 0.0;
}

namespace {
double share(const BusStop& m) { return static_cast<double>(m.delivered) / static_cast<double>(m.sent); }
}  // namespace

void ControlLoop::check_bus_delivery(SupervisorInputs& in, std::int64_t now) {
  const SafetyState st = supervisor_.state();
  // Only while the servos move on purpose: a frame rate matters for a motion.
  const bool moving = st == SafetyState::homing || st == SafetyState::running || st == SafetyState::stopping;
  // The worst bus for the status line: a rank (out, failing, faults) and its faults.
  int worst = -1;
  std::uint64_t worst_rank = 0;
  sample_.worst_bus_faults = 0;
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    const hal::BusHealth h = s_.buses[b]->health();
    const std::uint64_t faults = h.timeouts + h.io_errors + h.protocol_errors + h.reconnects;
    const bool out = b < 32 && (buses_out_ & (1U << b)) != 0;
    const std::uint64_t rank = faults + (h.failing_for_ns > 0 ? 1ULL << 40 : 0) + (out ? 1ULL << 41 : 0);
    if (rank > worst_rank) {
      worst = static_cast<int>(b);
      worst_rank = rank;
      sample_.worst_bus_faults = faults;
    }
    if (h.stop_faults > 0) {
      in.bus_lost = true;
      note_bus_stop(static_cast<int>(b), BusStopCause::fault, h);
    }
    DeliveryWindow& w = delivery_[b];
    auto restart = [&] {
      w.start_ns = now;
      w.tick = sample_.tick;
      w.frames_ok = h.frames_ok;
      w.dropped = h.dropped_frames;
      w.forgiven = w.current = Outage{};
    };
    if (!moving || w.start_ns == 0) {
      restart();
      continue;
    }
    // A failing bus is bus_timeout_s's to judge: a window is never judged during an outage, and
    // leaves out up to bus_timeout_s of them (such as a reconnect).
    if (h.failing_for_ns > 0 || h.consecutive_failures > 0) {
      if (w.current.start_ns == 0) w.current = Outage{now, 0, sample_.tick, 0, h.dropped_frames, 0};
      continue;
    }
    if (w.current.start_ns != 0) {
      const std::int64_t ns = now - w.current.start_ns;
      if (static_cast<double>(w.forgiven.ns + ns) * 1e-9 <= p_.bus_timeout_s) {
        w.forgiven.ns += ns;
        w.forgiven.ticks += sample_.tick - w.current.tick;
        w.forgiven.dropped += h.dropped_frames - w.current.dropped_at;
      }
      w.current = Outage{};
    }
    if (static_cast<double>(now - w.start_ns - w.forgiven.ns) * 1e-9 < p_.bus_rate_window_s) continue;
    BusStop m;
    measure(w, h, now, m);
    restart();
    if (m.sent < kFewestFrames) continue;
    w.last = m;
    if (p_.bus_rate_stop_fraction > 0.0 && share(m) < p_.bus_rate_stop_fraction && critical(b)) {
      in.bus_lost = true;
      if (lost_bus_ >= 0) continue;
      note_bus_stop(static_cast<int>(b), BusStopCause::slow, h);
      m.bus = bus_stop_.bus;
      m.cause = bus_stop_.cause;
      m.frames_ok = bus_stop_.frames_ok;
      bus_stop_ = m;
    }
  }
  sample_.worst_bus = worst;
}

void ControlLoop::blame_slow_bus(SupervisorInputs& in, int bus, std::int64_t now) {
  if (bus < 0 || static_cast<std::size_t>(bus) >= s_.buses.size() || lost_bus_ >= 0 ||
      !critical(static_cast<std::size_t>(bus)))
    return;
  const DeliveryWindow& w = delivery_[static_cast<std::size_t>(bus)];
  const hal::BusHealth h = s_.buses[static_cast<std::size_t>(bus)]->health();
  // The window so far, or the last whole one when this one has hardly begun.
  BusStop m;
  if (w.start_ns != 0) measure(w, h, now, m);
  if (m.sent < kFewestFrames) m = w.last;
  if (m.sent < kFewestFrames) {
    // No window got through yet (failures restart them): the run so far.
    m = BusStop{};
    m.window_s = static_cast<double>(loop_ns_ - start_ns_) * 1e-9;
    m.sent = static_cast<std::uint64_t>(sample_.tick);
    m.delivered = h.frames_ok;
    m.replaced = h.dropped_frames;
    m.sent_hz = m.window_s > 0.0 ? static_cast<double>(m.sent) / m.window_s : 0.0;
    m.delivered_hz = m.window_s > 0.0 ? static_cast<double>(m.delivered) / m.window_s : 0.0;
  }
  if (m.sent < kFewestFrames || share(m) >= p_.bus_rate_warn_fraction) return;
  in.bus_lost = true;
  note_bus_stop(bus, BusStopCause::slow, h);
  m.bus = bus_stop_.bus;
  m.cause = bus_stop_.cause;
  m.frames_ok = bus_stop_.frames_ok;
  m.joint = tracking_loss_.joint;
  bus_stop_ = m;
}

}  // namespace papilio::control
