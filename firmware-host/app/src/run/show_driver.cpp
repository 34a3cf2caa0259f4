#include "papilio/app/run/show_driver.hpp"

#include "papilio/hal/clock.hpp"

namespace papilio::app {

namespace {
// A flee cue sends the butterfly this far from the sculpture's origin (no sensor says where the
// threat is: the console is the threat).
constexpr double kFleeDistanceM = 1.5;
}  // namespace

ShowDriver::ShowDriver(show::ShowReceiver& receiver, control::ControlLoop& loop, control::Visitors& visitors,
                       const Settings& settings, std::optional<double> base_speed, double base_tempo)
    : ShowDriver([&receiver](show::ShowSnapshot& out) { return receiver.take(out); }, loop, visitors, settings,
                 base_speed, base_tempo) {}

ShowDriver::ShowDriver(TakeSnapshot take, control::ControlLoop& loop, control::Visitors& visitors,
                       const Settings& settings, std::optional<double> base_speed, double base_tempo)
    : take_(std::move(take)),
      loop_(loop),
      behaviour_(visitors),
      settings_(settings),
      base_speed_(base_speed),
      base_tempo_(base_tempo),
      speed_applied_(base_speed),
      tempo_applied_(base_tempo) {}

void ShowDriver::apply_cue(const show::ShowState& s, double t_s) {
  switch (s.cue) {
    case show::Cue::wake: behaviour_.cue_wake(t_s); break;
    case show::Cue::rest: behaviour_.cue_rest(t_s); break;
    case show::Cue::flee: behaviour_.cue_flee(flight::Vec3::Zero(), kFleeDistanceM, t_s); break;
    case show::Cue::path: {
      const auto& kp = settings_.flight.path.keypoints;
      // Keypoint mode only: a spline path has no keypoints to go to.
      if (settings_.flight.path.mode != flight::TargetMode::keypoints || s.cue_arg >= kp.size()) {
        ++dropped_;
        return;
      }
      behaviour_.cue_point(kp[s.cue_arg], t_s);
      break;
    }
    case show::Cue::stop: loop_.request_stop(); break;
    case show::Cue::none: return;
  }
  ++applied_;
}

void ShowDriver::apply_faders(const show::ShowState& s) {
  const show::ControlLevels& c = s.levels;
  // The intensity is a master on the speed: on the fader's speed, else the run's, else full.
  std::optional<double> speed = c.speed ? c.speed : base_speed_;
  if (c.intensity) speed = speed.value_or(1.0) * *c.intensity;
  if (speed != speed_applied_) {
    behaviour_.set_base_speed(speed);
    speed_applied_ = speed;
  }
  const double tempo = c.tempo.value_or(base_tempo_);
  if (tempo != tempo_applied_) {
    behaviour_.set_tempo(tempo);
    tempo_applied_ = tempo;
  }
}

void ShowDriver::on_tick(const control::TickSample& sample) {
  if (take_(next_)) {
    last_ = next_;
    faders_dirty_ = true;
    if (last_.accepted_ns != accepted_seen_ns_ && last_.accepted_ns != 0) {
      accepted_seen_ns_ = last_.accepted_ns;
      latency_.record(hal::monotonic_ns() - last_.accepted_ns);
    }
  }
  const show::ShowState& s = last_.state;
  // The software e-stop: asked while a live source holds its slot high, it latches in the
  // supervisor as the hardware one does; its reset is local only. A source that is lost stops
  // asking, so a console gone for good cannot keep the sculpture from a local reset.
  const bool ask = s.held && s.levels.estop;
  if (ask) {
    if (!estop_asked_) ++estops_;
    loop_.request_estop();
  }
  estop_asked_ = ask;
  // OSC's /papilio/estop is one message: it latches once, the same way.
  if (s.estop_serial != estop_seen_) {
    estop_seen_ = s.estop_serial;
    ++estops_;
    loop_.request_estop();
  }
  const bool running = sample.state == control::SafetyState::running;
  if (s.loss_serial != loss_seen_) {
    loss_seen_ = s.loss_serial;
    if (s.on_loss == show::OnLoss::rest && running && behaviour_.begun()) behaviour_.cue_rest(sample.t_s);
  }
  if (s.cue_serial != cue_seen_) {
    cue_seen_ = s.cue_serial;
    // A stop is taken in any state; the others steer a flight, so only while it flies.
    if (s.cue == show::Cue::stop || (running && behaviour_.begun())) apply_cue(s, sample.t_s);
    else ++dropped_;
  }
  // OSC faders change the levels without a source holding a universe.
  if (faders_dirty_ && running && behaviour_.begun()) {
    apply_faders(s);
    faders_dirty_ = false;
  }
}

}  // namespace papilio::app
