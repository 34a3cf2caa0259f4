#pragma once
// What visitors do to the butterfly (docs/gpio.md, "Trigger inputs"): a PIR sensor or a button,
// mapped in config to a behaviour. "wake" lifts it from rest: the speed its wings follow ramps up
// and it takes off toward its next keypoint. "flee" gives it a new target away from the sensor.
// With a wake trigger the butterfly starts at rest, and settles at a keypoint again once no
// visitor has come for a while. Pure: it steers the flight model between ticks through the model's
// own inputs (the manual speed and a detour), on the loop's thread; no clock, no I/O.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "papilio/flight/flock.hpp"
#include "papilio/flight/model.hpp"

namespace papilio::control {

enum class TriggerAction : std::uint8_t { wake, flee };

/// One trigger input's behaviour.
struct TriggerSpec {
  std::string name;
  TriggerAction action = TriggerAction::wake;
  flight::Vec3 sensor_m{0.0, 0.0, 0.0};  ///< flee: where the sensor is
  double flee_distance_m = 1.5;          ///< flee: how far from the butterfly the new target is
  double cooldown_s = 2.0;               ///< after firing, ignored for this long
  /// In a flock: it reaches the nearest this many butterflies to sensor_m (0: all of them).
  int nearest = 0;
};

/// Rest and waking.
struct RestParams {
  bool start_at_rest = false;  ///< the butterfly waits at rest for a visitor (set when a wake trigger exists)
  double ramp_s = 2.0;         ///< the wings' speed ramps up (waking) or down (settling) over this long
  double awake_s = 60.0;       ///< with no trigger for this long it settles at its next keypoint (0: never)
};

/// The target a fleeing butterfly at `position` takes: `distance` straight away from `sensor`
/// (horizontally, so it does not dive or climb out of the band), its height kept in `band`.
flight::Vec3 flee_point(const flight::Vec3& position, const flight::Vec3& sensor, double distance,
                        const std::array<double, 2>& band_m);

class VisitorBehaviour {
 public:
  enum class Mode { flying, resting, waking, settling };

  /// `base_speed`: the manual speed the run was started with (--speed), if any; it is what the
  /// butterfly returns to once awake.
  VisitorBehaviour(std::vector<TriggerSpec> triggers, RestParams rest, std::array<double, 2> band_m,
                   std::optional<double> base_speed);

  /// The loop has started running at loop time `t_s`: rest, when configured.
  void begin(flight::FlightModel& f, double t_s);
  /// Trigger `index` asserted at `t_s`. False when it was ignored (cooling down, or not begun).
  bool fire(std::size_t index, flight::FlightModel& f, double t_s);
  /// Once per running tick, after any fire(): ramps the speed, settles when it is time.
  void update(flight::FlightModel& f, double t_s);

  // A show's cues (docs/show-control.md): the same behaviours, asked for by a console instead of
  // a visitor, so they need no [[gpio.trigger]] and have no cooldown (a console means each one).
  /// Lifts it from rest, as a wake trigger does. False when it was not resting (or not begun).
  bool cue_wake(flight::FlightModel& f, double t_s);
  /// Settles it where it is, wings slowing to still over the ramp; a wake lifts it again.
  void cue_rest(flight::FlightModel& f, double t_s);
  /// Sends it `distance` away from `from`, as a flee trigger does.
  void cue_flee(flight::FlightModel& f, const flight::Vec3& from, double distance, double t_s);
  /// The speed it flies at once awake (a show's speed fader); nullopt: the model's own. Takes hold
  /// at once when flying, at the end of the ramp when waking.
  void set_base_speed(flight::FlightModel& f, std::optional<double> speed);

  Mode mode() const { return mode_; }
  bool begun() const { return begun_; }
  const std::vector<TriggerSpec>& triggers() const { return triggers_; }
  int wakes() const { return wakes_; }
  int flees() const { return flees_; }
  /// Triggers ignored while cooling down.
  int ignored() const { return ignored_; }

 private:
  void rest_at(flight::FlightModel& f, const flight::Vec3& perch, double t_s);
  void wake(flight::FlightModel& f, double t_s);

  std::vector<TriggerSpec> triggers_;
  std::vector<double> last_fired_;
  RestParams rest_;
  std::array<double, 2> band_;
  std::optional<double> base_;
  Mode mode_ = Mode::flying;
  bool begun_ = false;
  double mode_since_ = 0.0;
  double settle_from_ = 0.0;  // the speed input when settling began
  double last_visit_ = 0.0;
  long arrivals_seen_ = 0;
  flight::Vec3 heading_to_{0.0, 0.0, 0.0};  // the target before this tick's step
  int wakes_ = 0, flees_ = 0, ignored_ = 0;
};

/// What visitors and a show reach: one butterfly, or each of a flock's, every one with a
/// VisitorBehaviour of its own (it rests, wakes and settles by itself). A trigger reaches the
/// butterflies its spec addresses (TriggerSpec::nearest: the nearest few to its sensor, or all);
/// a show's cues and faders reach all. On the loop's thread; allocates nothing after construction.
class Visitors {
 public:
  /// One butterfly.
  Visitors(flight::FlightModel& one, const std::vector<TriggerSpec>& triggers, RestParams rest,
           std::array<double, 2> band_m, std::optional<double> base_speed);
  /// A flock's butterflies (borrowed).
  Visitors(flight::Flock& flock, const std::vector<TriggerSpec>& triggers, RestParams rest,
           std::array<double, 2> band_m, std::optional<double> base_speed);

  /// How many butterflies.
  int size() const { return static_cast<int>(behaviours_.size()); }
  /// Butterfly b's behaviour (its mode and counters).
  const VisitorBehaviour& behaviour(int b = 0) const { return behaviours_.at(static_cast<std::size_t>(b)); }
  /// The loop has started running at `t_s`: every butterfly begins (at rest, when configured).
  void begin(double t_s);
  bool begun() const { return behaviours_.front().begun(); }
  /// Trigger `index` asserted at `t_s`: each butterfly it addresses takes it. False when none did
  /// (cooling down, or not begun).
  bool fire(std::size_t index, double t_s);
  /// Once per running tick, after any fire(): every butterfly's ramps and settling.
  void update(double t_s);
  /// A show's cues, to every butterfly (VisitorBehaviour's). cue_wake: false when none was resting.
  bool cue_wake(double t_s);
  void cue_rest(double t_s);
  void cue_flee(const flight::Vec3& from, double distance, double t_s);
  /// Wakes every butterfly and sends it to `point` (a show's "path N" cue).
  void cue_point(const flight::Vec3& point, double t_s);
  /// A show's speed and tempo faders, to every butterfly.
  void set_base_speed(std::optional<double> speed);
  void set_tempo(double tempo);
  /// Summed over the butterflies: wakes, flees, triggers ignored while cooling down.
  int wakes() const;
  int flees() const;
  int ignored() const;

 private:
  flight::FlightModel& model(std::size_t b) { return flock_ ? flock_->butterfly(static_cast<int>(b)) : *one_; }

  flight::FlightModel* one_ = nullptr;
  flight::Flock* flock_ = nullptr;
  std::vector<VisitorBehaviour> behaviours_;
  std::vector<TriggerSpec> triggers_;
};

constexpr const char* to_string(TriggerAction a) { return a == TriggerAction::wake ? "wake" : "flee"; }

}  // namespace papilio::control
