#pragma once
// The fixed-rate control loop (docs/contracts.md, "One tick"): flight model → joint map → motion limiter →
// guard → calibration → safety gate → ServoBus::write → telemetry. The steady-state tick allocates
// nothing and never blocks: buses take frames without waiting on the wire.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "papilio/control/bus_skew.hpp"
#include "papilio/control/histogram.hpp"
#include "papilio/control/joint.hpp"
#include "papilio/control/limiter.hpp"
#include "papilio/control/performer.hpp"
#include "papilio/control/safety_io.hpp"
#include "papilio/control/supervisor.hpp"
#include "papilio/control/tracking_check.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/model.hpp"
#include "papilio/flight/worker_pool.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/digital_io.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::control {

/// The most joints one loop drives, over all its buses and butterflies: the size of a tick's
/// sample (a flock of 64 butterflies of 4 joints).
inline constexpr int kMaxJoints = 256;

struct LoopParams {
  double period_s = 0.01;         ///< 100 Hz suits hobby servos
  double homing_fraction = 0.25;  ///< homing moves at this fraction of the joint limits
  double homing_min_s = 1.0;
  double stopping_fraction = 0.5;  ///< a controlled stop may use more of them
  double stopping_min_s = 0.5;
  double bus_timeout_s = 0.25;  ///< a bus failing this long stops the sculpture
  double stall_s = 0.1;         ///< a tick this late stops the sculpture
  int max_consecutive_overruns = 10;
  double tracking_error_deg = 30.0;  ///< a servo this far from its command, on average ...
  double tracking_timeout_s = 0.5;   ///< ... over this long, stops the sculpture (0: never)
  double following_ratio = 0.5;      ///< a feedback range under this share of the command's over
                                     ///< tracking_timeout_s stops it too (0: off; tracking_check.hpp)
  bool restart_after_reset = true;   ///< after an e-stop reset, home and run again
  /// A bus that delivers less than this share of the frames the loop sends it, over a window of
  /// bus_rate_window_s, warns (its own thread logs it) ...
  double bus_rate_warn_fraction = 0.8;
  /// ... and less than this share stops the sculpture: each frame that arrives then carries four
  /// ticks' motion, a stroke at the limiter's fastest is drawn with five (0: never).
  double bus_rate_stop_fraction = 0.25;
  double bus_rate_window_s = 1.0;
  /// The servos perform the flight this long after the model flies it (0 to 2 s). The joints'
  /// maneuver then reads the speed of the stretch of flight each stroke belongs to, not only the
  /// speed before it: a stroke cannot follow a speed it has not seen yet (docs/flight-tuning.md,
  /// "Preview"). The trace's flight columns are the model's at the time performed. Show cues and
  /// triggers act on the model, so they show this much later; safety acts on the servos at once.
  double preview_s = 0.4;
};

/// A frame of joint angles from outside the loop (a JointSource), as the trace records it.
struct SourcedFrame {
  int sequence = -1;            ///< its sequence number as its source sent it; -1: no new frame this tick
  std::int64_t arrival_ns = 0;  ///< when it arrived (hal::monotonic_ns)
};

/// One butterfly of the tick's sample: its flight as the servos perform it now (preview_s ago for
/// the model) and its performer.
struct ButterflyView {
  flight::Vec3 target{0, 0, 0}, position{0, 0, 0}, velocity{0, 0, 0};
  std::array<double, flight::kAngleCount> angles_deg{};  ///< the model's, unconstrained
  int keypoint = 0;
  double heading_deg = 0.0, flap_hz = 0.0, flap_pp_deg = 0.0;
  bool gliding = false;  ///< the model glides (wings held at rest), as performed
  double amp_scale = 1.0, tempo_scale = 1.0;
  double flap_phase_deg = 0.0;  ///< the performer's flap phase, [0, 360): what drives every stroke
  bool flying = false;          ///< running, and its wings perform a stroke or a glide (not perched)
};

/// Everything one tick did, for telemetry and the trace. Plain data, fixed size.
struct TickSample {
  std::int64_t tick = 0;
  double t_s = 0.0;  ///< loop time since start
  SafetyState state = SafetyState::idle;
  int estops = 0;          ///< e-stop latches so far (Supervisor::estops)
  int refused_resets = 0;  ///< resets refused because the e-stop was held
  bool power = false;
  flight::Vec3 target{0, 0, 0}, position{0, 0, 0}, velocity{0, 0, 0};
  std::array<double, flight::kAngleCount> angles_deg{};  ///< the model's, unconstrained
  int keypoint = 0;
  double heading_deg = 0.0, flap_hz = 0.0, flap_pp_deg = 0.0;
  int joints = 0;
  std::array<double, kMaxJoints> cmd_deg{};  ///< after limiter and guard
  std::array<double, kMaxJoints> fb_deg{};   ///< NaN where the bus gives no feedback
  double amp_scale = 1.0, tempo_scale = 1.0;
  double flap_phase_deg = 0.0;        ///< the performer's flap phase, [0, 360): what drives every stroke
  long guard_clips = 0;               ///< ControlLoop::guard_clips() so far
  bool gliding = false;               ///< the model glides (wings held at rest), as performed
  std::int64_t lateness_ns = 0;       ///< how late the tick woke
  std::int64_t work_ns = 0;           ///< how long the tick's work took, on the real clock (also under --fast)
  std::uint32_t rejoining_buses = 0;  ///< bit b: bus b's joints are homing again to rejoin the flight
  std::int64_t write_ns = 0;          ///< when the tick handed its frames to the buses (hal::monotonic_ns)
  SourcedFrame sourced;               ///< the JointSource's frame this tick took (sequence -1: none)
  /// Every butterfly (the fields above are butterfly 0's): `butterflies` of them at `flock`, which
  /// the loop owns and rewrites each tick. Valid only while an observer's on_tick runs; a copy kept
  /// past it (telemetry's queue) must carry its own (Telemetry does).
  int butterflies = 1;
  const ButterflyView* flock = nullptr;
  int flying = 0;               ///< butterflies flying (ButterflyView::flying)
  std::uint32_t buses_out = 0;  ///< bit b: bus b, not critical, is out while the others fly on
  /// The bus in the worst health: out, else failing now, else with the most faults (timeouts, I/O
  /// and protocol errors, reconnects) so far; -1 while every bus is clean.
  int worst_bus = -1;
  std::uint64_t worst_bus_faults = 0;  ///< ... its faults so far
};

/// Joint angles from outside the loop: the show's "direct" personality (docs/show-control.md).
/// While running, the joints follow them in place of their own maneuver, through the same guard,
/// calibration and safety; while no source drives them, they rest at home (a ramp within the
/// homing limits). Polled once a tick, on the loop's thread: must not block or allocate.
class JointSource {
 public:
  virtual ~JointSource() = default;
  /// Fills `deg` (one angle per joint, config order) with what the joints follow now and returns
  /// true; false: nothing drives them (no source yet, or it was lost and asks for rest). `frame`
  /// gets the frame taken this tick, if a new one came.
  virtual bool poll(std::span<double> deg, SourcedFrame& frame) = 0;
};

/// The sculpture the loop drives: borrowed, not owned.
struct Sculpture {
  /// One butterfly; or, with `flock`, null (the loop sets it to the flock's first butterfly).
  flight::FlightModel* flight = nullptr;
  /// A flock (docs/flock.md): each joint moves the butterfly its JointSpec::butterfly names.
  flight::Flock* flock = nullptr;
  flight::WorkerPool* pool = nullptr;  ///< optional: the flock steps on it (else on the loop's thread)
  /// Per bus, whether its loss stops the sculpture (empty: every bus is critical). A bus that is
  /// not critical may fail on its own: its joints hold, the others fly on, and it rejoins (homing
  /// again) when it comes back.
  std::vector<bool> bus_critical;
  /// Whether bus b's loss stops the sculpture (bus_critical's rule).
  bool critical(std::size_t b) const { return bus_critical.empty() || bus_critical.at(b); }
  std::vector<JointSpec> joints;
  std::vector<Calibration> calibration;  ///< one per joint
  std::vector<hal::ServoBus*> buses;
  hal::Clock* clock = nullptr;
  hal::DigitalIn* estop = nullptr;         ///< optional
  hal::DigitalOut* power_relay = nullptr;  ///< optional
  hal::DigitalIn* reset_button = nullptr;  ///< optional: a press resets a latched e-stop
  hal::DigitalOut* status_led = nullptr;   ///< optional: the safety state's blink pattern
  std::vector<std::string> bus_names;      ///< the [[bus]] names, for messages (may be empty)
  JointSource* joint_source = nullptr;     ///< optional: the joints follow it while running
};

/// Why a bus made the loop stop (ControlLoop::bus_stop()).
enum class BusStopCause {
  none,
  failing,  ///< its requests failed for longer than bus_timeout_s
  slow,     ///< it delivered less than bus_rate_stop_fraction of the frames the loop sent it
  fault,    ///< its device reported a fault that means harm (ServoBus::stop_cause())
};

/// The bus that stopped the loop, why, and what it had delivered.
struct BusStop {
  int bus = -1;
  BusStopCause cause = BusStopCause::none;
  std::uint64_t frames_ok = 0;  ///< its frames delivered when it stopped the loop (did it carry the park?)
  // `slow`: the window that showed it.
  double window_s = 0.0;
  std::uint64_t sent = 0, delivered = 0, replaced = 0;
  double sent_hz = 0.0, delivered_hz = 0.0;
  int joint = -1;  ///< `slow`, found through this joint falling behind (under bus_rate_warn_fraction)
};

/// Sees every tick's sample, on the loop's thread; must not block or allocate.
class TickObserver {
 public:
  virtual ~TickObserver() = default;
  /// Called after each tick.
  virtual void on_tick(const TickSample& sample) = 0;
};

/// The observers of a run, each called in turn after every tick: the list is fixed before the loop
/// starts, so a tick never allocates for it. Null entries (an observer a run does without) are
/// skipped.
class TickObservers final : public TickObserver {
 public:
  TickObservers(std::initializer_list<TickObserver*> observers) : observers_(observers) {}
  void on_tick(const TickSample& sample) override {
    for (TickObserver* o : observers_)
      if (o) o->on_tick(sample);
  }

 private:
  std::vector<TickObserver*> observers_;
};

class ControlLoop {
 public:
  ControlLoop(Sculpture sculpture, LoopParams params, LimiterParams limiter);

  /// Opens the buses and starts homing. Not in the tick; returns false (with `error`) on failure.
  bool start(std::string& error);
  /// One tick at the clock's now, `lateness_ns` after its deadline; false once the loop should end.
  bool tick(std::int64_t lateness_ns = 0);
  /// Ticks at absolute deadlines until the loop ends (or after `max_ticks`, if positive), counting
  /// overruns. Returns false once the loop has ended.
  bool run(std::int64_t max_ticks = -1, TickObserver* observer = nullptr);

  /// From any thread or a signal handler: stop (park) at the next tick.
  void request_stop() { stop_requested_.store(true); }
  /// From any thread or a signal handler: latch the e-stop at the next tick.
  void request_estop() { io_.request_estop(); }
  /// From any thread or a signal handler: reset a latched e-stop (ignored while it is held).
  void request_reset() { io_.request_reset(); }
  /// On the loop's thread, between ticks (a tick observer): joint `j`'s gain from the next tick on,
  /// held to [0, its configured gain] (false when it had to be held, or `j` is no joint). The
  /// limiter's envelope was sized for the configured gain, so a lower one only performs less and
  /// every limit still holds; the joint eases to it at kGainPerSecond, so the change is no jump.
  bool set_joint_gain(std::size_t j, double gain);
  /// The gain joint `j` eases to, and the most it may be given (its configured gain).
  double joint_gain(std::size_t j) const { return j < gain_wanted_.size() ? gain_wanted_[j] : 0.0; }
  double joint_gain_max(std::size_t j) const { return j < gain_max_.size() ? gain_max_[j] : 0.0; }
  /// How fast a joint's gain moves to a new one: the whole of a gain of 1 in half a second.
  static constexpr double kGainPerSecond = 2.0;

  const TickSample& sample() const { return sample_; }
  const SafetySupervisor& supervisor() const { return supervisor_; }
  /// The buses' opening, servo power, the e-stop and reset inputs and the status LED.
  const SafetyIo& safety_io() const { return io_; }
  /// Butterfly b's motion limiter (its joints' envelope; b 0 without a flock).
  const MotionLimiter& limiter(int b = 0) const { return fliers_.at(static_cast<std::size_t>(b))->limiter; }
  /// The skew between buses, per tick: how far apart the buses put one tick's frames on the wire.
  const BusSkew& bus_skew() const { return bus_skew_; }
  /// Butterflies the loop flies (1 without a flock).
  int butterflies() const { return static_cast<int>(fliers_.size()); }
  /// Buses that are out now, not critical, while the rest fly on (bit b: bus b; buses past 31 are
  /// not shown).
  std::uint32_t buses_out() const { return buses_out_; }
  const LatencyHistogram& lateness() const { return lateness_; }
  const LatencyHistogram& work() const { return work_; }
  std::int64_t overruns() const { return overruns_; }
  /// Commands the joints' guards clipped, plus pulses held inside kMinPulseUs..kMaxPulseUs on the
  /// way to a bus (which a loaded calibration makes impossible: a bug's count).
  long guard_clips() const;
  const Sculpture& sculpture() const { return s_; }
  const LoopParams& params() const { return p_; }
  /// The tick's nominal time (start + ticks × period), ns on the clock's timeline.
  std::int64_t loop_time_ns() const { return loop_ns_; }
  /// Nominal time since start(), ns.
  std::int64_t loop_elapsed_ns() const { return loop_ns_ - start_ns_; }
  /// The bus whose failure stopped the loop (-1 if none).
  int lost_bus() const { return lost_bus_; }
  /// The same bus, why it stopped the loop, and what it had delivered.
  const BusStop& bus_stop() const { return bus_stop_; }
  /// The joint whose servo stopped following (-1 if none).
  int lost_joint() const { return tracking_loss_.joint; }
  /// The first joint that stopped following its command, why and by how much (joint -1: none).
  const TrackingLoss& tracking_loss() const { return tracking_loss_; }

 private:
  void begin_homing();
  void begin_stopping();
  /// Plans `ramp` from every joint's command and velocity to `pose` of it, within `fraction` of the
  /// joints' limits and at least `min_s` (a stop to the park pose, a rest to home).
  void plan_from_commands(JointRamp& ramp, double (*pose)(const JointSpec&, const flight::ManeuverParams&),
                          double fraction, double min_s);
  void begin_running();
  /// The feedback the tracking check may judge: NaN where the bus is failing or its reading stale.
  const double* tracked_feedback();
  /// Notes each bus's outputs_lost; a bus that lost its outputs while running starts to rejoin.
  void watch_outputs_lost();
  /// Plans bus b's joints from their feedback to the home pose, then a blend into the flight.
  void begin_rejoin(std::size_t b);
  /// The running command of joint j while its bus rejoins (`flight_deg` the flight's command).
  double rejoining_degrees(std::size_t j, double flight_deg);
  /// How long a rejoining joint takes to blend from home into the flight.
  double rejoin_blend_s() const { return std::max(p_.homing_min_s, 10.0 * p_.period_s); }
  // What the trace shows of the model: its state at one tick, kept for the preview.
  struct ModelView {
    flight::Vec3 target{0, 0, 0}, position{0, 0, 0}, velocity{0, 0, 0};
    std::array<double, flight::kAngleCount> angles_deg{};
    int keypoint = 0;
    double heading_deg = 0.0, flap_hz = 0.0, flap_pp_deg = 0.0;
    bool gliding = false;
  };
  // One butterfly as its joints perform it: its model, its joints' envelope and performer, the
  // speed they follow, the preview's ring of its model's states. Each its own, so one butterfly's
  // warp or stroke never reaches another's joints.
  struct Flier {
    Flier(flight::FlightModel& m, const std::vector<JointSpec>& own, const LimiterParams& l, std::size_t views,
          int substeps);
    flight::FlightModel* model;
    std::vector<std::size_t> joints;  // its joints, as indices into the sculpture's
    MotionLimiter limiter;
    Performer performer;               // what its joints perform (after limiter, which it reads)
    Performer trial;                   // scratch for the time warp
    SpeedWindow speed_window;          // its model's speed over its last wingbeat
    std::vector<double> speed_inputs;  // per substep of this tick: the frequency's mean ...
    std::vector<double> level_inputs;  // ... and the stroke's
    std::vector<ModelView> views;      // its model's last preview ticks, a ring (size ticks + 1)
    std::size_t view_head = 0;         // the newest entry of views
    double warp = 1.0;
  };
  /// The maneuver joint j's butterfly flies.
  const flight::ManeuverParams& maneuver_of(std::size_t j) const {
    return fliers_[static_cast<std::size_t>(s_.joints[j].butterfly)]->model->params().maneuver;
  }
  /// How many model steps of speed the joints' maneuver averages, for its frequency and its stroke.
  struct SpeedWindows {
    int freq_samples = 1, level_samples = 1;
  };
  SpeedWindows speed_windows(const Flier& f, double dt) const;
  /// Steps every butterfly's model through this tick, noting the speeds its joints follow.
  void step_flight();
  void advance_joint_maneuver(Flier& f, double dt);
  /// Asks the joint source for this tick's angles; on losing it, plans the rest ramp home.
  void poll_joint_source();
  /// While running with a joint source: joint j's angle from it, or on the rest ramp.
  double sourced_degrees(std::size_t j) const;
  void command_joints();
  void write_buses();
  void read_feedback();
  void fill_sample();
  /// A model's state now, as the trace shows it.
  static ModelView view_model(const flight::FlightModel& f);
  /// Notes each model's state after this tick's steps; the sample then shows the one preview_s ago.
  void record_model_views();
  /// A bus that is not critical may fail alone while the others fly on (Sculpture::critical).
  bool critical(std::size_t b) const { return s_.critical(b); }
  /// Notes the buses out (not critical, failing) and starts a rejoin for each that came back.
  void watch_buses_out();
  // The buses' health beyond failing: their devices' fault bits, and the frames they deliver.
  // A span of the window while the bus was failing.
  struct Outage {
    std::int64_t start_ns = 0, ns = 0;  // start_ns 0: none
    std::int64_t tick = 0, ticks = 0;
    std::uint64_t dropped_at = 0, dropped = 0;
  };
  struct DeliveryWindow {
    std::int64_t start_ns = 0;  // 0: begins at the next tick that moves
    std::int64_t tick = 0;
    std::uint64_t frames_ok = 0, dropped = 0;
    // Outages are bus_timeout_s's to judge: a window leaves out up to that much of them (the time
    // the user lets a bus fail for). The frames of any more count as lost, so a bus that fails on
    // and off, never for long, is judged by its rate.
    Outage forgiven, current;
    BusStop last;  // the last whole window's figures (sent 0: none yet)
  };
  /// The figures of the window from `w`'s start to now, its forgiven outages left out, into `out`.
  void measure(const DeliveryWindow& w, const hal::BusHealth& h, std::int64_t now, BusStop& out) const;
  void check_bus_delivery(SupervisorInputs& in, std::int64_t now);
  void blame_slow_bus(SupervisorInputs& in, int bus, std::int64_t now);
  void note_bus_stop(int bus, BusStopCause cause, const hal::BusHealth& h);

  Sculpture s_;
  SafetyIo io_{s_};  // after s_, whose lines it drives
  LoopParams p_;
  std::vector<std::unique_ptr<Flier>> fliers_;  // one per butterfly (a Performer points at its limiter)
  std::vector<ButterflyView> butterfly_views_;  // the sample's flock
  std::uint32_t buses_out_ = 0;
  BusSkew bus_skew_{0, 1};  // sized in the constructor
  SafetySupervisor supervisor_;
  std::vector<JointGuard> guards_;
  long pulse_clips_ = 0;
  JointRamp ramp_;
  // A bus whose outputs went off mid-flight: its joints home again (their own ramp from their
  // feedback) and blend back into the flight, while the other buses fly on.
  struct Rejoin {
    std::uint64_t outputs_lost = 0;  ///< the bus's count last seen
    std::int64_t start_ns = -1;      ///< -1: not rejoining
    JointRamp ramp;
  };
  std::vector<Rejoin> rejoin_;
  // The joint source's angles this tick, and the ramp home while nothing drives the joints.
  std::vector<double> sourced_deg_;
  bool following_ = false;
  JointRamp rest_ramp_;
  std::int64_t rest_start_ns_ = 0;
  std::vector<double> scratch_from_, scratch_v_, scratch_to_;
  std::vector<double> gain_max_, gain_wanted_;  // per joint: the configured gain, the one asked for
  void ease_gains();
  std::vector<hal::ServoFrame> frames_;
  std::vector<hal::ServoFeedback> feedback_;
  std::vector<bool> feedback_ok_;
  TickSample sample_;
  LatencyHistogram lateness_, work_;
  std::atomic<bool> stop_requested_{false};
  std::int64_t start_ns_ = 0;
  std::int64_t loop_ns_ = 0;  // the tick's nominal time
  std::int64_t period_ns_ = 10000000;
  std::int64_t deadline_ns_ = 0;
  std::int64_t ramp_start_ns_ = 0;
  std::int64_t last_tick_ns_ = 0;
  std::int64_t overruns_ = 0;
  int consecutive_overruns_ = 0;
  bool stalled_ = false;
  bool deadline_set_ = false;
  int lost_bus_ = -1;
  TrackingCheck tracking_;
  std::array<double, kMaxJoints> tracked_fb_{};  // scratch for tracked_feedback()
  TrackingLoss tracking_loss_;                   // the first loss of the run, kept across resets
  BusStop bus_stop_;
  std::vector<DeliveryWindow> delivery_;  // per bus
  int substeps_ = 10;
  std::size_t preview_views_ = 1;  // entries of each flier's ring
};

}  // namespace papilio::control
