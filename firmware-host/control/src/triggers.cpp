#include "papilio/control/triggers.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace papilio::control {

flight::Vec3 flee_point(const flight::Vec3& position, const flight::Vec3& sensor, double distance,
                        const std::array<double, 2>& band_m) {
  flight::Vec3 away = position - sensor;
  away.z() = 0.0;
  // Right above or below the sensor there is no "away": it leaves along x.
  if (away.norm() < 1e-6) away = flight::Vec3::UnitX();
  flight::Vec3 p = position + away.normalized() * distance;
  p.z() = std::clamp(p.z(), band_m[0], band_m[1]);
  return p;
}

VisitorBehaviour::VisitorBehaviour(std::vector<TriggerSpec> triggers, RestParams rest, std::array<double, 2> band_m,
                                   std::optional<double> base_speed)
    : triggers_(std::move(triggers)), rest_(rest), band_(band_m), base_(base_speed) {
  last_fired_.assign(triggers_.size(), -std::numeric_limits<double>::infinity());
}

void VisitorBehaviour::rest_at(flight::FlightModel& f, const flight::Vec3& perch, double t_s) {
  f.divert(perch, true);
  settle_from_ = f.speed_input();
  // The ramp down starts from the speed the wings have now, even when it came from the model.
  f.set_manual_speed(settle_from_);
  mode_ = Mode::settling;
  mode_since_ = t_s;
}

void VisitorBehaviour::wake(flight::FlightModel& f, double t_s) {
  f.clear_divert();  // on to the keypoint after the one it rested at
  mode_ = Mode::waking;
  mode_since_ = t_s;
  ++wakes_;
}

void VisitorBehaviour::begin(flight::FlightModel& f, double t_s) {
  begun_ = true;
  last_visit_ = t_s;
  arrivals_seen_ = f.path().arrivals();
  heading_to_ = f.path().target();
  if (rest_.start_at_rest) {
    f.divert(f.state().position_m, true);
    f.set_manual_speed(0.0);
    mode_ = Mode::resting;
    mode_since_ = t_s;
  }
}

bool VisitorBehaviour::fire(std::size_t index, flight::FlightModel& f, double t_s) {
  if (!begun_ || index >= triggers_.size()) return false;
  const TriggerSpec& t = triggers_[index];
  if (t_s - last_fired_[index] < t.cooldown_s) {
    ++ignored_;
    return false;
  }
  last_fired_[index] = t_s;
  last_visit_ = t_s;
  const bool asleep = mode_ == Mode::resting || mode_ == Mode::settling;
  if (t.action == TriggerAction::flee) {
    if (asleep) wake(f, t_s);
    f.divert(flee_point(f.state().position_m, t.sensor_m, t.flee_distance_m, band_), false);
    ++flees_;
  } else if (asleep) {
    wake(f, t_s);
  }
  return true;
}

bool VisitorBehaviour::cue_wake(flight::FlightModel& f, double t_s) {
  if (!begun_) return false;
  last_visit_ = t_s;
  if (mode_ != Mode::resting && mode_ != Mode::settling) return false;
  wake(f, t_s);
  return true;
}

void VisitorBehaviour::cue_rest(flight::FlightModel& f, double t_s) {
  if (!begun_ || mode_ == Mode::resting || mode_ == Mode::settling) return;
  rest_at(f, f.state().position_m, t_s);
}

void VisitorBehaviour::cue_flee(flight::FlightModel& f, const flight::Vec3& from, double distance, double t_s) {
  if (!begun_) return;
  last_visit_ = t_s;
  if (mode_ == Mode::resting || mode_ == Mode::settling) wake(f, t_s);
  f.divert(flee_point(f.state().position_m, from, distance, band_), false);
  ++flees_;
}

void VisitorBehaviour::set_base_speed(flight::FlightModel& f, std::optional<double> speed) {
  base_ = speed;
  if (mode_ == Mode::flying) f.set_manual_speed(base_);
}

void VisitorBehaviour::update(flight::FlightModel& f, double t_s) {
  if (!begun_) return;
  const double ramp = std::max(rest_.ramp_s, 1e-9);
  const double since = t_s - mode_since_;
  const long arrivals = f.path().arrivals();
  const bool arrived = arrivals != arrivals_seen_;
  arrivals_seen_ = arrivals;
  switch (mode_) {
    case Mode::waking:
      // From still wings to full flapping, then back to the speed it flies at.
      if (since >= ramp) {
        f.set_manual_speed(base_);
        mode_ = Mode::flying;
      } else {
        f.set_manual_speed(std::clamp(since / ramp, 0.0, 1.0) * base_.value_or(1.0));
      }
      break;
    case Mode::settling:
      if (since >= ramp) {
        f.set_manual_speed(0.0);
        mode_ = Mode::resting;
      } else {
        f.set_manual_speed(settle_from_ * (1.0 - since / ramp));
      }
      break;
    case Mode::flying:
      // Nobody came for a while: it settles on the keypoint it has just reached.
      if (rest_.start_at_rest && rest_.awake_s > 0.0 && arrived && t_s - last_visit_ >= rest_.awake_s)
        rest_at(f, heading_to_, t_s);
      break;
    case Mode::resting: break;
  }
  heading_to_ = f.path().target();
}

Visitors::Visitors(flight::FlightModel& one, const std::vector<TriggerSpec>& triggers, RestParams rest,
                   std::array<double, 2> band_m, std::optional<double> base_speed)
    : one_(&one), behaviours_{VisitorBehaviour(triggers, rest, band_m, base_speed)}, triggers_(triggers) {}

Visitors::Visitors(flight::Flock& flock, const std::vector<TriggerSpec>& triggers, RestParams rest,
                   std::array<double, 2> band_m, std::optional<double> base_speed)
    : flock_(&flock), triggers_(triggers) {
  behaviours_.reserve(static_cast<std::size_t>(flock.size()));
  for (int b = 0; b < flock.size(); ++b) behaviours_.emplace_back(triggers, rest, band_m, base_speed);
}

void Visitors::begin(double t_s) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) behaviours_[b].begin(model(b), t_s);
}

bool Visitors::fire(std::size_t index, double t_s) {
  if (index >= triggers_.size()) return false;
  const TriggerSpec& t = triggers_[index];
  bool any = false;
  if (!flock_ || t.nearest <= 0) {
    for (std::size_t b = 0; b < behaviours_.size(); ++b) any = behaviours_[b].fire(index, model(b), t_s) || any;
    return any;
  }
  // The nearest few to the sensor, by where they are now: a PIR wakes those that can see it.
  for (const int b : flock_->select(flight::Addressee::nearest_to(t.sensor_m, t.nearest)))
    any = behaviours_[static_cast<std::size_t>(b)].fire(index, model(static_cast<std::size_t>(b)), t_s) || any;
  return any;
}

void Visitors::update(double t_s) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) behaviours_[b].update(model(b), t_s);
}

bool Visitors::cue_wake(double t_s) {
  bool any = false;
  for (std::size_t b = 0; b < behaviours_.size(); ++b) any = behaviours_[b].cue_wake(model(b), t_s) || any;
  return any;
}

void Visitors::cue_rest(double t_s) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) behaviours_[b].cue_rest(model(b), t_s);
}

void Visitors::cue_flee(const flight::Vec3& from, double distance, double t_s) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) behaviours_[b].cue_flee(model(b), from, distance, t_s);
}

void Visitors::cue_point(const flight::Vec3& point, double t_s) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) {
    behaviours_[b].cue_wake(model(b), t_s);
    model(b).divert(point, false);
  }
}

void Visitors::set_base_speed(std::optional<double> speed) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) behaviours_[b].set_base_speed(model(b), speed);
}

void Visitors::set_tempo(double tempo) {
  for (std::size_t b = 0; b < behaviours_.size(); ++b) model(b).set_tempo(tempo);
}

int Visitors::wakes() const {
  int n = 0;
  for (const VisitorBehaviour& v : behaviours_) n += v.wakes();
  return n;
}

int Visitors::flees() const {
  int n = 0;
  for (const VisitorBehaviour& v : behaviours_) n += v.flees();
  return n;
}

int Visitors::ignored() const {
  int n = 0;
  for (const VisitorBehaviour& v : behaviours_) n += v.ignored();
  return n;
}

}  // namespace papilio::control
