// The control loop end to end in lockstep (docs/contracts.md, "One tick" and "Safety states"), wired as
// `papilio run` wires it: a sim servo bus per [[bus]], a sim e-stop input and a sim power relay.
// Property tests over random configs check every tick's commands against the joints' limits and
// the phase coupling of the joints on the flapping accumulator. Also the loop's plumbing: the SPSC
// queue to the telemetry thread and the latency histogram.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../../support/paths.hpp"
#include "../../support/slow_builds.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/histogram.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/control/spsc_queue.hpp"
#include "papilio/flight/units.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"
#include "papilio/sim/virtual_clock.hpp"

namespace papilio::control {
namespace {

using flight::Angle;

using papilio::testing::kSim;

app::Settings default_settings(bool coarse_wing) {
  app::Settings s = app::load_settings(kSim);
  if (coarse_wing) s.flight.wing_triangles = 64;  // these tests are not about the aerodynamics
  return s;
}

// The sculpture of `papilio run --fast`: app::Hardware in lockstep (the loop on a virtual clock),
// and after every tick the simulated hardware moved on to the next tick's nominal time, as run's
// driver does, before the test's own observer sees the sample.
struct Rig {
  app::Settings s;
  std::unique_ptr<app::Hardware> world;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<ControlLoop> loop;
  std::int64_t period_ns = 0;

  class Driver final : public TickObserver {
   public:
    explicit Driver(Rig& rig) : rig_(rig) {}
    void on_tick(const TickSample& x) override {
      rig_.world->advance_to(rig_.loop->loop_elapsed_ns() + rig_.period_ns);
      if (next) next->on_tick(x);
    }
    TickObserver* next = nullptr;

   private:
    Rig& rig_;
  } driver{*this};

  explicit Rig(app::Settings settings, JointSource* source = nullptr) : s(std::move(settings)) {
    period_ns = std::llround(s.period_s() * 1e9);
    world = std::make_unique<app::Hardware>(s, true);
    model = std::make_unique<flight::FlightModel>(s.flight);
    model->set_manual_speed(s.manual_speed);
    model->set_tempo(s.tempo);
    Sculpture sculpture = world->sculpture(*model);
    sculpture.joint_source = source;
    loop = std::make_unique<ControlLoop>(std::move(sculpture), s.safety, s.limiter);
  }

  bool start() {
    std::string error;
    const bool ok = loop->start(error);
    EXPECT_TRUE(ok) << error;
    return ok;
  }

  // Up to `n` ticks through ControlLoop::run (fewer if the loop ends).
  bool run(std::int64_t n, TickObserver* observer = nullptr) {
    driver.next = observer;
    return loop->run(n, &driver);
  }

  // Runs until `pred` holds for the latest sample (at most `max_ticks`); true if it did.
  bool run_until(const std::function<bool(const TickSample&)>& pred, std::int64_t max_ticks,
                 TickObserver* observer = nullptr) {
    for (std::int64_t k = 0; k < max_ticks; ++k) {
      if (!run(1, observer)) return pred(loop->sample());
      if (pred(loop->sample())) return true;
    }
    return false;
  }

  sim::SimDigitalIn& estop() { return *world->estop(); }
  sim::SimDigitalOut& relay() { return world->relay(); }
  sim::SimServoBus& bus(std::size_t b) { return *world->sim_bus(b); }
  const sim::ServoPlant& plant(std::size_t j) {
    return bus(static_cast<std::size_t>(s.joints[j].bus)).plant(s.joints[j].channel);
  }
  double plant_deg(std::size_t j) { return to_degrees(s.joints[j], s.calibration[j], plant(j).position_us()); }
  double park(std::size_t j) const { return park_degrees(s.joints[j], s.flight.maneuver); }
  double home(std::size_t j) const { return home_degrees(s.joints[j], s.flight.maneuver); }
};

struct Transition {
  SafetyState from, to;
  double t_s;
};

// Watches every tick: soft limits, velocity and acceleration of the commands, continuity across
// mode changes, power in e-stop, tracking, and the phase coupling of the flapping joints.
class Checker final : public TickObserver {
 public:
  explicit Checker(const app::Settings& s, double settle_s = 2.0)
      : joints_(s.joints), T_(s.period_s()), settle_s_(settle_s) {
    const flight::Maneuver m(s.flight.maneuver);
    const int flap = m.source_of(Angle::gamma);
    const std::size_t n = joints_.size();
    phase_.resize(n);
    err_sq_.assign(n, 0.0);
    err_max_.assign(n, 0.0);
    for (std::size_t j = 0; j < n; ++j) {
      const auto& a = s.flight.maneuver.angle[static_cast<int>(joints_[j].source)];
      PhaseRef& p = phase_[j];
      // Only joints driven from the flapping accumulator, with a stroke big enough to read a phase from.
      p.use = m.source_of(joints_[j].source) == flap && a.amp_pp_deg >= 4.0;
      p.mean = a.mean_deg;
      p.half = a.amp_pp_deg * 0.5;
      p.c = std::cos(flight::deg2rad(a.phase_deg));
      p.s = std::sin(flight::deg2rad(a.phase_deg));
    }
  }

  std::function<void(const TickSample&)> script;  // scripted events, applied between ticks
  const ControlLoop* loop = nullptr;              // for guard clip counts in reports

  void on_tick(const TickSample& x) override {
    const auto n = static_cast<std::size_t>(x.joints);
    ++ticks_;
    if (have_prev_ && x.tick != prev_tick_ + 1) ++tick_gaps_;
    prev_tick_ = x.tick;
    if (have_prev_ && x.state != prev_state_) transitions_.push_back({prev_state_, x.state, x.t_s});
    if (x.state == SafetyState::running && (!have_prev_ || prev_state_ != SafetyState::running)) running_since_ = x.t_s;

    for (std::size_t j = 0; j < n; ++j) {
      const double c = x.cmd_deg[j];
      if (!(c >= joints_[j].min_deg && c <= joints_[j].max_deg)) {
        ++pos_violations_;
        note("position", x, j, c);
      }
      if (!std::isfinite(x.fb_deg[j])) ++fb_missing_;
    }

    if (x.state == SafetyState::estop) {
      // Power is cut at once and nothing may move: the commands freeze.
      if (x.power) ++power_in_estop_;
      if (have_prev_ && prev_state_ == SafetyState::estop)
        for (std::size_t j = 0; j < n; ++j) estop_cmd_moves_ += x.cmd_deg[j] != prev_cmd_[j];
      resume_pending_ = true;
      for (std::size_t j = 0; j < n; ++j) estop_fb_[j] = x.fb_deg[j];
      have_delta_ = false;
    } else if (resume_pending_) {
      // The first tick after a reset: homing starts from where the servos stand, at rest.
      ++resumes_;
      for (std::size_t j = 0; j < n; ++j) {
        resume_gap_fb_ = std::max(resume_gap_fb_, std::abs(x.cmd_deg[j] - estop_fb_[j]));
        resume_gap_cmd_ =
            std::max(resume_gap_cmd_, std::abs(x.cmd_deg[j] - prev_cmd_[j]) / (joints_[j].max_velocity_dps * T_));
        prev_delta_[j] = 0.0;
      }
      have_delta_ = true;
      resume_pending_ = false;
    } else if (have_prev_) {
      for (std::size_t j = 0; j < n; ++j) {
        const double d = x.cmd_deg[j] - prev_cmd_[j];
        const double v = std::abs(d) / T_;
        worst_v_ = std::max(worst_v_, v / joints_[j].max_velocity_dps);
        if (v > joints_[j].max_velocity_dps * (1 + 1e-6) + 1e-9) {
          ++vel_violations_;
          note("velocity", x, j, v);
        }
        if (have_delta_) {
          const double a = std::abs(d - prev_delta_[j]) / (T_ * T_);
          worst_a_ = std::max(worst_a_, a / joints_[j].max_accel_dps2);
          if (a > joints_[j].max_accel_dps2 * (1 + 1e-6) + 1e-6) {
            ++acc_violations_;
            note("acceleration", x, j, a);
          }
        }
        prev_delta_[j] = d;
      }
      have_delta_ = true;
    }

    if (x.state != SafetyState::running) phase_valid_ = false;
    if (x.state == SafetyState::running) {
      ++running_ticks_;
      for (std::size_t j = 0; j < n; ++j) {
        if (!std::isfinite(x.fb_deg[j])) continue;
        const double e = std::abs(x.cmd_deg[j] - x.fb_deg[j]);
        err_sq_[j] += e * e;
        err_max_[j] = std::max(err_max_[j], e);
      }
      ++err_count_;
      if (x.t_s - running_since_ < settle_s_) phase_valid_ = false;
      if (x.t_s - running_since_ >= settle_s_) {
        check_phase(x);
        if (loop) steady_clips_ += loop->guard_clips() - clips_at_prev_tick_;
      }
      min_tempo_ = std::min(min_tempo_, x.tempo_scale);
    }

    for (std::size_t j = 0; j < n; ++j) prev_cmd_[j] = x.cmd_deg[j];
    prev_state_ = x.state;
    have_prev_ = true;
    last_ = x;
    if (loop) clips_at_prev_tick_ = loop->guard_clips();
    if (script) script(x);
  }

  void expect_clean(const std::string& what) const {
    EXPECT_EQ(tick_gaps_, 0) << what;
    EXPECT_EQ(pos_violations_, 0) << what << first_;
    EXPECT_EQ(vel_violations_, 0) << what << " (worst |v|/vmax " << worst_v_ << ")" << first_;
    EXPECT_EQ(acc_violations_, 0) << what << " (worst |a|/amax " << worst_a_ << ")" << first_;
    EXPECT_EQ(power_in_estop_, 0) << what;
    EXPECT_EQ(estop_cmd_moves_, 0) << what;
    EXPECT_LE(resume_gap_fb_, 1e-9) << what << ": after a reset homing must start where the servos are";
  }

  double rms_error(std::size_t j) const { return std::sqrt(err_sq_[j] / std::max<long>(1, err_count_)); }
  double max_error(std::size_t j) const { return err_max_[j]; }
  bool saw(SafetyState from, SafetyState to) const {
    return std::any_of(transitions_.begin(), transitions_.end(),
                       [&](const Transition& t) { return t.from == from && t.to == to; });
  }

  const std::vector<JointSpec>& joints_;
  double T_;
  double settle_s_;
  long ticks_ = 0, tick_gaps_ = 0, running_ticks_ = 0;
  long pos_violations_ = 0, vel_violations_ = 0, acc_violations_ = 0;
  long power_in_estop_ = 0, estop_cmd_moves_ = 0, fb_missing_ = 0;
  long resumes_ = 0;
  double resume_gap_fb_ = 0.0, resume_gap_cmd_ = 0.0;  // degrees; multiples of vmax·T
  double worst_v_ = 0.0, worst_a_ = 0.0;
  std::string first_;
  std::vector<Transition> transitions_;
  // Phase coupling.
  long phase_checks_ = 0, phase_checks_active_ = 0;  // steady-state checks; those with tempo_scale < 0.5
  long phase_checks_amp_active_ = 0;                 // those with amp_scale < 0.5
  double phase_err_max_deg_ = 0.0, phase_err_active_max_deg_ = 0.0;
  double min_tempo_ = 1.0;
  std::string phase_worst_;
  long steady_clips_ = 0;  // guard clips while running in steady state
  long cycles_ = 0;        // flap cycles completed while the phase was checked
  TickSample last_{};

 private:
  struct PhaseRef {
    bool use = false;
    double mean = 0, half = 1, c = 1, s = 0;
  };

  void note(const char* what, const TickSample& x, std::size_t j, double value) {
    if (!first_.empty()) return;
    std::ostringstream o;
    o << "\n  first: " << what << " of joint " << joints_[j].name << " at t = " << x.t_s << " s (tick " << x.tick
      << ", state " << to_string(x.state) << "): " << value << "; cmd " << x.cmd_deg[j] << ", previous " << prev_cmd_[j]
      << ", limits [" << joints_[j].min_deg << ", " << joints_[j].max_deg << "], vmax " << joints_[j].max_velocity_dps
      << ", amax " << joints_[j].max_accel_dps2 << ", previous state " << to_string(prev_state_);
    first_ = o.str();
  }

  // Every flapping joint's command, mapped back to its angle and normalised, is θ_n = L cos(Φ + p)
  // for ONE level L and phase Φ. Fit (L cos Φ, L sin Φ) by least squares; a joint's residual over L
  // (radians) is a lower bound on its phase error.
  void check_phase(const TickSample& x) {
    double a11 = 0, a12 = 0, a22 = 0, b1 = 0, b2 = 0;
    std::array<double, kMaxJoints> nv{};
    int used = 0;
    for (std::size_t j = 0; j < phase_.size(); ++j) {
      const PhaseRef& p = phase_[j];
      if (!p.use) continue;
      const double theta = (x.cmd_deg[j] - joints_[j].offset_deg) / joints_[j].sign;
      nv[j] = (theta - p.mean) / p.half;
      // θ_n = C cos p - S sin p with C = L cos Φ, S = L sin Φ.
      const double u = p.c, w = -p.s;
      a11 += u * u;
      a12 += u * w;
      a22 += w * w;
      b1 += u * nv[j];
      b2 += w * nv[j];
      ++used;
    }
    const double det = a11 * a22 - a12 * a12;
    if (used < 3 || det < 1e-6) return;
    const double C = (b1 * a22 - b2 * a12) / det, S = (a11 * b2 - a12 * b1) / det;
    const double L = std::hypot(C, S);
    if (L < 0.01) {  // too small a stroke to read a phase from
      phase_valid_ = false;
      return;
    }
    double worst = 0.0;
    std::size_t worst_j = 0;
    for (std::size_t j = 0; j < phase_.size(); ++j) {
      const PhaseRef& p = phase_[j];
      if (!p.use) continue;
      const double r = std::abs(nv[j] - (C * p.c - S * p.s)) / L;
      if (r > worst) {
        worst = r;
        worst_j = j;
      }
    }
    // Count flap cycles (the common phase wrapping round) to show the checks spanned cycle boundaries.
    const double phi = std::atan2(S, C);
    if (phase_valid_ && phi - last_phi_ < -flight::kPi) ++cycles_;
    last_phi_ = phi;
    phase_valid_ = true;
    const double deg = flight::rad2deg(worst);
    ++phase_checks_;
    if (deg > phase_err_max_deg_ && deg >= 1.0) {
      std::ostringstream o;
      o << "\n  worst phase error " << deg << "° at t = " << x.t_s << " s (running for " << x.t_s - running_since_
        << " s), joint " << joints_[worst_j].name << ", tempo_scale " << x.tempo_scale << ", amp_scale " << x.amp_scale
        << ", level " << L;
      if (loop)
        o << ", guard clips so far " << loop->guard_clips() << " (" << loop->guard_clips() - clips_at_prev_tick_
          << " this tick)";
      phase_worst_ = o.str();
    }
    phase_err_max_deg_ = std::max(phase_err_max_deg_, deg);
    if (x.tempo_scale < 0.5) {
      ++phase_checks_active_;
      phase_err_active_max_deg_ = std::max(phase_err_active_max_deg_, deg);
    }
    if (x.amp_scale < 0.5) ++phase_checks_amp_active_;
  }

  std::vector<PhaseRef> phase_;
  bool phase_valid_ = false;
  double last_phi_ = 0.0;
  std::vector<double> err_sq_, err_max_;
  long err_count_ = 0;
  long clips_at_prev_tick_ = 0;
  bool have_prev_ = false, have_delta_ = false, resume_pending_ = false;
  std::int64_t prev_tick_ = 0;
  SafetyState prev_state_ = SafetyState::idle;
  double running_since_ = 0.0;
  std::array<double, kMaxJoints> prev_cmd_{}, prev_delta_{}, estop_fb_{};
};

// The checker must see what it is meant to catch, or the tests below prove nothing.
TickSample synthetic_sample(const app::Settings& s, std::int64_t k, double phase, double level, double shift_deg,
                            std::size_t shifted) {
  TickSample x;
  x.tick = k + 1;
  x.t_s = static_cast<double>(k) * s.period_s();
  x.state = SafetyState::running;
  x.power = true;
  x.tempo_scale = 0.1;
  x.joints = static_cast<int>(s.joints.size());
  for (std::size_t j = 0; j < s.joints.size(); ++j) {
    const JointSpec& js = s.joints[j];
    const auto& a = s.flight.maneuver.angle[static_cast<int>(js.source)];
    const double ph = phase + flight::deg2rad(a.phase_deg + (j == shifted ? shift_deg : 0.0));
    const double theta = a.mean_deg + 0.5 * a.amp_pp_deg * level * std::cos(ph);
    x.cmd_deg[j] = js.sign * theta + js.offset_deg;
    x.fb_deg[j] = x.cmd_deg[j];
  }
  return x;
}

TEST(LoopTestChecker, MeasuresTheDecouplingOfOneJointInDegrees) {
  const app::Settings s = default_settings(true);
  for (double shift : {0.0, 0.5, 2.0, 10.0}) {
    Checker check(s, 0.0);
    for (std::int64_t k = 0; k < 400; ++k)
      check.on_tick(synthetic_sample(s, k, flight::kTwoPi * k / 200.0, 0.6, shift, 2));
    EXPECT_EQ(check.phase_checks_, 400);
    EXPECT_EQ(check.phase_checks_active_, 400);
    if (shift == 0.0) {
      EXPECT_LT(check.phase_err_max_deg_, 1e-9);
    } else {
      // One joint of nine shifted by δ: the fit absorbs about a ninth of it.
      EXPECT_GT(check.phase_err_max_deg_, 0.8 * shift) << shift;
      EXPECT_LT(check.phase_err_max_deg_, 1.01 * shift) << shift;
    }
  }
  // A joint whose stroke is off (amplitude, not phase) shows too.
  Checker amp(s, 0.0);
  for (std::int64_t k = 0; k < 200; ++k) {
    TickSample x = synthetic_sample(s, k, flight::kTwoPi * k / 200.0, 0.6, 0.0, 99);
    x.cmd_deg[9] = 0.97 * (x.cmd_deg[9] + 10.0) - 10.0;  // the abdomen's stroke 3% short
    amp.on_tick(x);
  }
  EXPECT_GT(amp.phase_err_max_deg_, 1.0);
}

TEST(LoopTestChecker, CountsLimitViolations) {
  const app::Settings s = default_settings(true);
  const double T = s.period_s();
  auto run = [&](const std::function<double(std::int64_t)>& flap) {
    Checker check(s, 0.0);
    for (std::int64_t k = 0; k < 100; ++k) {
      TickSample x = synthetic_sample(s, k, 0.0, 0.0, 0.0, 99);
      x.cmd_deg[1] = flap(k);
      check.on_tick(x);
    }
    return std::array<long, 3>{check.pos_violations_, check.vel_violations_, check.acc_violations_};
  };
  const JointSpec& flap = s.joints[1];  // -70 .. 90°, 450 °/s, 9000 °/s²
  // Five ticks speeding up at `a`, five slowing down at `a`, then at rest.
  auto bang = [&](double a) {
    std::vector<double> x{10.0};
    for (int k = 1; k < 100; ++k) x.push_back(x.back() + a * T * T * (k <= 5 ? k : k <= 10 ? 10 - k : 0));
    return [x](std::int64_t k) { return x[static_cast<std::size_t>(k)]; };
  };
  EXPECT_EQ(run(bang(flap.max_accel_dps2)), (std::array<long, 3>{0, 0, 0}));
  EXPECT_EQ(run([&](std::int64_t k) { return k == 50 ? 91.0 : 10.0; })[0], 1);
  EXPECT_GT(run([&](std::int64_t k) { return k < 50 ? 10.0 : 10.0 + 1.01 * flap.max_velocity_dps * T; })[1], 0);
  EXPECT_GE(run(bang(1.01 * flap.max_accel_dps2))[2], 9) << "every tick of the move but the first";
}

// ---------------------------------------------------------------------------------------------
// The default sculpture

TEST(ControlLoop, DefaultSculptureFliesItsPathWithEveryServoTracking) {
  auto rig = std::make_unique<Rig>(default_settings(false));  // the real wing: this one is about the flight
  Checker check(rig->s);
  check.loop = rig->loop.get();
  ASSERT_TRUE(rig->start());
  EXPECT_EQ(rig->loop->supervisor().state(), SafetyState::homing);
  std::array<long, 16> arrivals_at{};
  long last_arrivals = 0;
  int last_keypoint = rig->model->path().index();
  check.script = [&](const TickSample&) {
    const long a = rig->model->path().arrivals();
    if (a > last_arrivals) ++arrivals_at[static_cast<std::size_t>(last_keypoint)];
    last_arrivals = a;
    last_keypoint = rig->model->path().index();
  };
  const auto ticks = static_cast<std::int64_t>(std::llround(60.0 / rig->s.period_s()));
  EXPECT_TRUE(rig->run(ticks, &check));
  const std::size_t n = rig->s.joints.size();
  ASSERT_EQ(n, 10u);

  EXPECT_EQ(rig->loop->supervisor().state(), SafetyState::running);
  EXPECT_TRUE(check.saw(SafetyState::homing, SafetyState::running));
  EXPECT_NEAR(rig->loop->sample().t_s, 60.0 - rig->s.period_s(), 1e-9);
  EXPECT_EQ(rig->world->virtual_clock()->now_ns(), rig->loop->loop_time_ns())
      << "lockstep: the loop slept to each deadline";
  EXPECT_EQ(rig->loop->overruns(), 0);
  check.expect_clean("default sculpture");
  EXPECT_EQ(check.fb_missing_, 0) << "every servo gives finite feedback";

  // It flew: every keypoint of the loop round the garden bed was reached.
  const std::size_t kp = rig->s.flight.path.keypoints.size();
  for (std::size_t k = 0; k < kp; ++k) EXPECT_GE(arrivals_at[k], 1) << "keypoint " << k + 1 << " never reached";

  // Every servo followed its commands.
  for (std::size_t j = 0; j < n; ++j) {
    EXPECT_LT(check.rms_error(j), 10.0) << rig->s.joints[j].name;
    EXPECT_LT(check.max_error(j), 25.0) << rig->s.joints[j].name;
    EXPECT_TRUE(std::isfinite(rig->loop->sample().fb_deg[j]));
  }

  // The limiter was at work (a servo cannot flap 150° at 11 Hz) and the phases stayed coupled.
  EXPECT_LT(check.min_tempo_, 0.5);
  EXPECT_GT(check.phase_checks_active_, 1000);
  EXPECT_GT(check.cycles_, 20) << "flap cycles seen while checking";
  EXPECT_LT(check.phase_err_active_max_deg_, 1.0) << check.phase_worst_;
  EXPECT_LT(check.phase_err_max_deg_, 1.0) << check.phase_worst_;
}

TEST(ControlLoop, APreviewShowsTheModelAsItFlewThatLongBeforeAndTheServosPerformIt) {
  // The same flight with and without a preview: the model flies the same (nothing the servos do
  // reaches it), so with a preview of D the sample shows at each tick what the one without showed
  // D earlier, target and all, while the joints' commands read the speed D ahead of it.
  constexpr std::int64_t kTicks = 1500;
  auto flight_of = [&](double preview_s) {
    app::Settings s = default_settings(true);
    s.safety.preview_s = preview_s;
    auto rig = std::make_unique<Rig>(s);
    std::vector<TickSample> samples;
    samples.reserve(kTicks);
    struct Keep final : TickObserver {
      std::vector<TickSample>* out;
      void on_tick(const TickSample& x) override { out->push_back(x); }
    } keep;
    keep.out = &samples;
    EXPECT_TRUE(rig->start());
    EXPECT_TRUE(rig->run(kTicks, &keep));
    return samples;
  };
  const std::vector<TickSample> now = flight_of(0.0), late = flight_of(0.3);
  ASSERT_EQ(now.size(), static_cast<std::size_t>(kTicks));
  ASSERT_EQ(late.size(), now.size());
  const double T = default_settings(true).period_s();
  const auto lag = static_cast<std::size_t>(std::lround(0.3 / T));
  std::size_t running_from = 0;
  while (running_from < now.size() && now[running_from].state != SafetyState::running) ++running_from;
  ASSERT_LT(running_from + lag + 100, now.size()) << "the flight began";
  long compared = 0, cmd_differs = 0;
  for (std::size_t k = running_from + lag; k < now.size(); ++k) {
    const TickSample& a = late[k];
    const TickSample& b = now[k - lag];
    ASSERT_EQ(a.state, SafetyState::running);
    EXPECT_EQ(a.position, b.position) << "tick " << k;
    EXPECT_EQ(a.velocity, b.velocity) << "tick " << k;
    EXPECT_EQ(a.target, b.target) << "tick " << k;
    EXPECT_EQ(a.angles_deg, b.angles_deg) << "tick " << k;
    EXPECT_EQ(a.keypoint, b.keypoint) << "tick " << k;
    ++compared;
    if (std::abs(a.cmd_deg[1] - now[k].cmd_deg[1]) > 1e-6) ++cmd_differs;
  }
  EXPECT_GT(compared, 1000);
  // Before the flight the preview shows where the model starts.
  EXPECT_EQ(late[running_from].position, now[running_from - 1].position);
  // The commands are the performer's, on the servos' own timeline: not delayed, but steered by
  // the speed to come, so they differ from the run without a preview once the speed changes.
  EXPECT_GT(cmd_differs, 100);
}

TEST(ControlLoop, DefaultSculptureKeepsThePhasesWhenTheLimiterShrinksTheStroke) {
  // limit_tempo_scale = 1 and limit_trade = 0: the flapping keeps the model's tempo (up to the
  // loop's cap) and the stroke shrinks to what the servos can follow. The coupling must hold just
  // the same.
  app::Settings s = default_settings(true);
  s.limiter.tempo_scale = 1.0;
  s.limiter.trade = 0.0;
  auto rig = std::make_unique<Rig>(s);
  Checker check(rig->s, 3.0);
  check.loop = rig->loop.get();
  ASSERT_TRUE(rig->start());
  EXPECT_TRUE(rig->run(6000, &check));
  check.expect_clean("amplitude preference");
  EXPECT_GT(check.phase_checks_, 1000);
  EXPECT_LT(check.phase_err_max_deg_, 1.0) << check.phase_worst_;
  EXPECT_EQ(check.steady_clips_, 0) << "the guard clipped single joints in steady flight";
}

TEST(ControlLoop, FlappingJointsShareOnePhaseInTheDefaultSculpture) {
  // The brief's explicit reading for the default phases: γ_n = ψ_n, φ_n = -γ_n, ζ_n = β_n, and
  // atan2(ζ_n, γ_n) is the one flap phase.
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->run(300);  // past the start-up stroke growth
  const auto& js = rig->s.joints;
  const auto& m = rig->s.flight.maneuver;
  auto norm = [&](const TickSample& x, std::size_t j) {
    const auto& a = m.angle[static_cast<int>(js[j].source)];
    return ((x.cmd_deg[j] - js[j].offset_deg) / js[j].sign - a.mean_deg) / (a.amp_pp_deg * 0.5);
  };
  long checked = 0;
  double worst = 0.0;
  double last_phase = 0.0;
  int last_checked = -2;
  long phase_steps_back = 0;
  for (int k = 0; k < 1500; ++k) {
    ASSERT_TRUE(rig->run(1));
    const TickSample& x = rig->loop->sample();
    ASSERT_EQ(x.state, SafetyState::running);
    const double g = norm(x, 1);  // left_fore_flap
    const double L = std::hypot(g, norm(x, 5));
    if (x.tempo_scale >= 0.5 || L < 0.2) continue;  // only while the limiter is clearly at work
    const double tol = flight::deg2rad(1.0) * L;
    for (std::size_t j : {1, 2, 3, 4}) EXPECT_NEAR(norm(x, j), g, tol) << js[j].name;  // the four flaps
    for (std::size_t j : {7, 8}) EXPECT_NEAR(norm(x, j), g, tol) << js[j].name;        // the sweeps
    EXPECT_NEAR(norm(x, 9), -g, tol) << "abdomen";
    EXPECT_NEAR(norm(x, 6), norm(x, 5), tol) << "feathers";
    EXPECT_NEAR(norm(x, 0), norm(x, 5), tol) << "thorax (follows the flap, -90°)";
    worst = std::max(worst, std::abs(norm(x, 2) - g) / L);
    // The common phase advances monotonically (mod 2π): no joint runs backwards in the cycle.
    const double phase = std::atan2(norm(x, 5), g);
    double d = phase - last_phase;
    if (d < -flight::kPi) d += flight::kTwoPi;
    if (last_checked == k - 1 && d < -1e-9) ++phase_steps_back;
    last_phase = phase;
    last_checked = k;
    ++checked;
  }
  EXPECT_GT(checked, 1000);
  EXPECT_EQ(phase_steps_back, 0);
  EXPECT_LT(flight::rad2deg(worst), 1.0);
}

TEST(ControlLoop, EstopCutsPowerAtTheNextTickAndNothingMovesUntilReset) {
  auto rig = std::make_unique<Rig>(default_settings(true));
  Checker check(rig->s);
  check.loop = rig->loop.get();
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000, &check));
  rig->run(500, &check);  // mid-flight, servos moving fast
  ASSERT_TRUE(rig->relay().asserted());
  ASSERT_TRUE(rig->bus(0).powered());
  const std::size_t n = rig->s.joints.size();

  rig->estop().press();
  ASSERT_TRUE(rig->run(1, &check));
  const TickSample& x = rig->loop->sample();
  EXPECT_EQ(x.state, SafetyState::estop);
  EXPECT_EQ(rig->loop->supervisor().state(), SafetyState::estop);
  EXPECT_FALSE(x.power);
  EXPECT_FALSE(rig->relay().asserted()) << "the relay must open on the tick after the press";
  EXPECT_FALSE(rig->bus(0).powered());
  EXPECT_EQ(rig->loop->supervisor().estops(), 1);

  std::vector<double> held(n), cmd(n);
  for (std::size_t j = 0; j < n; ++j) {
    held[j] = rig->plant(j).position_us();
    cmd[j] = x.cmd_deg[j];
  }
  auto nothing_moved = [&](const char* when) {
    for (std::size_t j = 0; j < n; ++j) {
      EXPECT_EQ(rig->plant(j).position_us(), held[j]) << when << ": " << rig->s.joints[j].name;
      EXPECT_EQ(rig->plant(j).velocity_us_per_s(), 0.0) << when;
      EXPECT_EQ(rig->loop->sample().cmd_deg[j], cmd[j]) << when;
    }
  };

  // Two seconds of e-stop, button held.
  rig->run(200, &check);
  nothing_moved("held");
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);

  // A reset while the button is held is refused.
  rig->loop->request_reset();
  rig->run(1, &check);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);
  EXPECT_EQ(rig->loop->supervisor().refused_resets(), 1);
  EXPECT_FALSE(rig->relay().asserted());
  // Released, but not yet reset: still latched.
  rig->estop().release();
  rig->run(100, &check);
  nothing_moved("released, not reset");
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);
  EXPECT_FALSE(rig->relay().asserted());
  EXPECT_EQ(rig->relay().changes(), 2) << "closed once at homing, opened once at the e-stop";

  // Reset after release: it homes (from where the servos stand) and flies again.
  rig->loop->request_reset();
  rig->run(1, &check);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::homing);
  EXPECT_TRUE(rig->relay().asserted());
  for (std::size_t j = 0; j < n; ++j)
    EXPECT_NEAR(rig->loop->sample().cmd_deg[j], to_degrees(rig->s.joints[j], rig->s.calibration[j], held[j]), 1e-9)
        << "homing starts from the servo's position: " << rig->s.joints[j].name;
  ASSERT_TRUE(rig->run_until([](const TickSample& s) { return s.state == SafetyState::running; }, 3000, &check));
  rig->run(500, &check);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::running);
  bool moved = false;
  for (std::size_t j = 0; j < n; ++j) moved = moved || std::abs(rig->plant(j).position_us() - held[j]) > 5.0;
  EXPECT_TRUE(moved);
  EXPECT_EQ(check.resumes_, 1);
  EXPECT_TRUE(check.saw(SafetyState::running, SafetyState::estop));
  EXPECT_TRUE(check.saw(SafetyState::estop, SafetyState::homing));
  check.expect_clean("e-stop and resume");
  for (std::size_t j = 0; j < n; ++j) EXPECT_LT(check.rms_error(j), 10.0) << rig->s.joints[j].name;
}

// A show's direct personality, as the loop sees it: angles to follow, or nothing.
class FakeJointSource final : public JointSource {
 public:
  bool poll(std::span<double> deg, SourcedFrame& frame) override {
    ++polls;
    if (!follow) return false;
    for (std::size_t j = 0; j < deg.size(); ++j) deg[j] = want(j);
    frame.sequence = sequence;
    frame.arrival_ns = 42;
    return true;
  }
  std::function<double(std::size_t)> want;
  bool follow = true;
  int sequence = 7;
  int polls = 0;
};

TEST(ControlLoop, AJointSourceDrivesTheJointsWithinTheirLimitsAndLettingGoSendsThemHome) {
  FakeJointSource source;
  auto rig = std::make_unique<Rig>(default_settings(true), &source);
  const std::vector<JointSpec>& joints = rig->s.joints;
  const std::size_t n = joints.size();
  double t = 0.0;
  // A slow sway about each joint's centre, a quarter of its travel: well within its limits.
  source.want = [&](std::size_t j) {
    const JointSpec& js = joints[j];
    return 0.5 * (js.min_deg + js.max_deg) + 0.25 * (js.max_deg - js.min_deg) * std::sin(2 * M_PI * 0.3 * t);
  };
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 3000));
  EXPECT_EQ(source.polls, 1) << "asked only while running, once a tick";
  // Every tick within each joint's position, velocity and acceleration limits.
  std::vector<double> prev(n), prev_v(n, 0.0);
  for (std::size_t j = 0; j < n; ++j) prev[j] = rig->loop->sample().cmd_deg[j];
  const double T = rig->s.period_s();
  long bad = 0;
  bool first = true;  // the velocity before it (homing's last) is not known here: no acceleration then
  const auto tick = [&](int ticks) {
    for (int k = 0; k < ticks; ++k) {
      t += T;
      ASSERT_TRUE(rig->run(1));
      const TickSample& x = rig->loop->sample();
      for (std::size_t j = 0; j < n; ++j) {
        const JointSpec& js = joints[j];
        const double v = (x.cmd_deg[j] - prev[j]) / T;
        if (x.cmd_deg[j] < js.min_deg - 1e-9 || x.cmd_deg[j] > js.max_deg + 1e-9 ||
            std::abs(v) > js.max_velocity_dps * (1 + 1e-9) + 1e-9 ||
            (!first && std::abs(v - prev_v[j]) / T > js.max_accel_dps2 * (1 + 1e-6) + 1e-6)) {
          ++bad;
          ADD_FAILURE() << js.name << " at t " << t << ": " << x.cmd_deg[j] << " v " << v << " a "
                        << (v - prev_v[j]) / T;
        }
        prev[j] = x.cmd_deg[j];
        prev_v[j] = v;
      }
      first = false;
    }
  };
  tick(300);
  const TickSample& x = rig->loop->sample();
  EXPECT_EQ(x.state, SafetyState::running);
  EXPECT_EQ(x.sourced.sequence, 7);
  EXPECT_EQ(x.sourced.arrival_ns, 42);
  // After the first guarded catch-up from home, the joints are where the source says (the guard
  // lets a slow sway through untouched).
  for (std::size_t j = 0; j < n; ++j) EXPECT_NEAR(x.cmd_deg[j], source.want(j), 1e-9) << joints[j].name;
  // A source asking past a joint's travel gets its end, at the joint's velocity limit.
  source.want = [&](std::size_t j) { return joints[j].max_deg + 50.0; };
  tick(300);
  for (std::size_t j = 0; j < n; ++j) EXPECT_NEAR(rig->loop->sample().cmd_deg[j], joints[j].max_deg, 1e-9);
  EXPECT_GT(rig->loop->guard_clips(), 0);
  // Nothing drives them any more: home, along the rest ramp within the homing limits.
  source.follow = false;
  tick(400);
  for (std::size_t j = 0; j < n; ++j) EXPECT_NEAR(rig->loop->sample().cmd_deg[j], rig->home(j), 1e-9) << joints[j].name;
  EXPECT_EQ(rig->loop->sample().sourced.sequence, -1);
  EXPECT_EQ(bad, 0) << "ticks past a position, velocity or acceleration limit";
  // The e-stop wins over the source, as over the flight.
  source.follow = true;
  rig->loop->request_estop();
  ASSERT_TRUE(rig->run(1));
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);
  EXPECT_FALSE(rig->relay().asserted());
  const int polls = source.polls;
  rig->run(50);
  EXPECT_EQ(source.polls, polls) << "not asked outside running";
}

TEST(ControlLoop, EstopRequestedFromSoftwareLatchesToo) {
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->loop->request_estop();
  rig->run(1);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);
  EXPECT_FALSE(rig->relay().asserted());
  // The button is not held, so a reset is accepted.
  rig->loop->request_reset();
  rig->run(1);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::homing);
  EXPECT_EQ(rig->loop->supervisor().refused_resets(), 0);
}

TEST(ControlLoop, AnUnreadableEstopLineCountsAsPressed) {
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->estop().set_broken(true);
  rig->run(1);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop);
  EXPECT_FALSE(rig->relay().asserted());
  rig->loop->request_reset();
  rig->run(1);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::estop) << "a reset cannot be accepted while the line is unreadable";
  EXPECT_EQ(rig->loop->supervisor().refused_resets(), 1);
}

TEST(ControlLoop, RequestStopParksAtThePark) {
  app::Settings s = default_settings(true);
  s.joints[0].park_deg = -30.0;  // the thorax parks nose-down; the others at home
  auto rig = std::make_unique<Rig>(s);
  Checker check(rig->s);
  check.loop = rig->loop.get();
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000, &check));
  rig->run(700, &check);
  rig->loop->request_stop();
  rig->run(1, &check);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::stopping);
  EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::requested);
  EXPECT_FALSE(rig->run(5000, &check)) << "run() ends once parked";
  const TickSample& x = rig->loop->sample();
  EXPECT_EQ(x.state, SafetyState::parked);
  EXPECT_FALSE(x.power);
  EXPECT_FALSE(rig->relay().asserted());
  for (std::size_t j = 0; j < rig->s.joints.size(); ++j)
    EXPECT_NEAR(x.cmd_deg[j], rig->park(j), 1e-6) << rig->s.joints[j].name;
  EXPECT_NEAR(x.cmd_deg[0], -30.0, 1e-6);
  // Stopping took no longer than a few seconds and ended with the servos at the park pose.
  EXPECT_TRUE(check.saw(SafetyState::running, SafetyState::stopping));
  EXPECT_TRUE(check.saw(SafetyState::stopping, SafetyState::parked));
  for (std::size_t j = 0; j < rig->s.joints.size(); ++j)
    EXPECT_NEAR(rig->plant_deg(j), rig->park(j), 1.0) << rig->s.joints[j].name;
  check.expect_clean("stop");
}

TEST(ControlLoop, TheStopRampContinuesTheRunningMotion) {
  // begin_stopping() plans the ramp from each joint's command and velocity, so the first stopping
  // command should carry on at about the running velocity (changing by at most the stop's share of
  // the acceleration limit), and the guard should have nothing to correct.
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->run(700);
  const std::size_t n = rig->s.joints.size();
  const double T = rig->s.period_s();
  std::vector<double> x0(n), x1(n);
  rig->run(1);
  for (std::size_t j = 0; j < n; ++j) x0[j] = rig->loop->sample().cmd_deg[j];
  rig->run(1);
  for (std::size_t j = 0; j < n; ++j) x1[j] = rig->loop->sample().cmd_deg[j];
  const long clips_before = rig->loop->guard_clips();
  rig->loop->request_stop();
  rig->run(1);
  ASSERT_EQ(rig->loop->sample().state, SafetyState::stopping);
  double fastest = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    const JointSpec& js = rig->s.joints[j];
    const double v_run = (x1[j] - x0[j]) / T;
    const double v_stop = (rig->loop->sample().cmd_deg[j] - x1[j]) / T;
    fastest = std::max(fastest, std::abs(v_run) / js.max_velocity_dps);
    EXPECT_LE(std::abs(v_stop - v_run), rig->s.safety.stopping_fraction * js.max_accel_dps2 * T * (1 + 1e-9))
        << js.name << ": running at " << v_run << " deg/s, the first stopping command moves at " << v_stop << " deg/s";
  }
  ASSERT_GT(fastest, 0.3) << "pick a moment when the joints are moving";
  rig->run(300);
  EXPECT_EQ(rig->loop->guard_clips(), clips_before) << "the guard had to correct the stop ramp";
}

TEST(ControlLoop, ADeadBusEndsInAControlledStopForBusLost) {
  auto rig = std::make_unique<Rig>(default_settings(true));
  Checker check(rig->s);
  check.loop = rig->loop.get();
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000, &check));
  rig->run(300, &check);
  rig->bus(0).set_dead(true);
  const double dead_at = rig->loop->sample().t_s;
  // Within its tolerance the loop carries on.
  rig->run(static_cast<std::int64_t>(0.2 / rig->s.period_s()), &check);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::running);
  EXPECT_FALSE(std::isfinite(rig->loop->sample().fb_deg[1])) << "no feedback from a dead bus";
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state != SafetyState::running; }, 100, &check));
  const TickSample& x = rig->loop->sample();
  EXPECT_EQ(x.state, SafetyState::stopping);
  EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::bus_lost);
  EXPECT_EQ(rig->loop->lost_bus(), 0);
  EXPECT_GT(x.t_s - dead_at, rig->s.safety.bus_timeout_s - 1e-9);
  EXPECT_LT(x.t_s - dead_at, rig->s.safety.bus_timeout_s + 4 * rig->s.period_s());
  EXPECT_FALSE(rig->run(5000, &check));
  EXPECT_EQ(rig->loop->sample().state, SafetyState::parked);
  EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::bus_lost);
  for (std::size_t j = 0; j < rig->s.joints.size(); ++j)
    EXPECT_NEAR(rig->loop->sample().cmd_deg[j], rig->park(j), 1e-6) << rig->s.joints[j].name;
  EXPECT_FALSE(rig->relay().asserted());
  check.expect_clean("dead bus");
}

TEST(ControlLoop, AServoThatStopsFollowingEndsInAControlledStop) {
  // A dead channel (a stalled or unplugged servo) while flying: its feedback stays put while its
  // command flaps on, so the loop parks the sculpture for tracking_lost and names the joint.
  for (bool freeze : {false, true}) {
    SCOPED_TRACE(freeze ? "frozen feedback" : "dead channel");
    auto rig = std::make_unique<Rig>(default_settings(true));
    Checker check(rig->s);
    check.loop = rig->loop.get();
    ASSERT_TRUE(rig->start());
    ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000, &check));
    rig->run(500, &check);
    const JointSpec& flap = rig->s.joints[3];  // left_hind_flap
    if (freeze) rig->bus(0).freeze_feedback(flap.channel, true);
    else rig->bus(0).set_channel_dead(flap.channel, true);
    const double failed_at = rig->loop->sample().t_s;
    const double stuck_deg = rig->loop->sample().fb_deg[3];
    ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state != SafetyState::running; }, 6000, &check));
    EXPECT_EQ(rig->loop->sample().state, SafetyState::stopping);
    EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::tracking_lost);
    EXPECT_EQ(rig->loop->lost_joint(), 3);
    const double delay = rig->loop->sample().t_s - failed_at;
    // The error is averaged over tracking_timeout_s (an exponential average): a large error trips it
    // sooner than the full window, but never within a few ticks.
    EXPECT_GE(delay, 0.2 * rig->s.safety.tracking_timeout_s);
    // The command keeps flapping through the stuck position, so it is not "far off" all the time;
    // still, a servo that has stopped following should be caught within a few strokes.
    EXPECT_LE(delay, rig->s.safety.tracking_timeout_s + 2.0)
        << flap.name << " stuck at " << stuck_deg << "° while its command flaps round it: caught only after " << delay
        << " s";
    EXPECT_FALSE(rig->run(5000, &check));
    EXPECT_EQ(rig->loop->sample().state, SafetyState::parked);
    check.expect_clean("tracking lost");
  }
}

// The last line of defence: a calibration that would send a pulse outside the servo envelope (one
// the loader refuses, put straight into the sculpture here) never reaches the bus outside
// 500..2500 µs; each clamp counts with the guard's clips.
TEST(ControlLoop, NoPulseLeavesTheServoEnvelopeWhateverTheCalibration) {
  app::Settings s = default_settings(true);
  s.calibration[1] = {100.0, 1500.0, 3500.0, false, false};  // left_fore_flap, far past both ends
  // A servo held at the clamp cannot follow its command, which the tracking check would stop for
  // (its own tests): here the flight must go on, stroke after stroke, against the clamp.
  s.safety.tracking_timeout_s = 0.0;
  auto rig = std::make_unique<Rig>(s);
  ASSERT_TRUE(rig->start());
  const int channel = rig->s.joints[1].channel;
  double lo = 1e9, hi = -1e9;
  for (int k = 0; k < 3000 && rig->run(1); ++k) {
    const double us = rig->bus(0).target_us(channel);
    lo = std::min(lo, us);
    hi = std::max(hi, us);
  }
  ASSERT_EQ(rig->loop->sample().state, SafetyState::running) << to_string(rig->loop->supervisor().reason());
  EXPECT_GE(lo, kMinPulseUs);
  EXPECT_LE(hi, kMaxPulseUs);
  EXPECT_DOUBLE_EQ(hi, kMaxPulseUs) << "the stroke should have reached the clamp: this test tests nothing";
  EXPECT_GT(rig->loop->guard_clips(), 0);
}

// The small joints' whole stroke is smaller than tracking_error_deg: a dead servo there was never far
// enough off to trip. Judged in proportion to its own motion, it is caught like a flap.
TEST(ControlLoop, ADeadServoOnASmallJointEndsInAControlledStop) {
  for (const std::size_t j : {std::size_t{0}, std::size_t{5}, std::size_t{9}}) {  // thorax, feather, abdomen
    auto rig = std::make_unique<Rig>(default_settings(true));
    SCOPED_TRACE(rig->s.joints[j].name);
    ASSERT_TRUE(rig->start());
    ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
    rig->run(500);
    rig->bus(0).set_channel_dead(rig->s.joints[j].channel, true);
    const double dead_at = rig->loop->sample().t_s;
    ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state != SafetyState::running; }, 3000));
    EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::tracking_lost);
    const TrackingLoss& loss = rig->loop->tracking_loss();
    EXPECT_EQ(loss.joint, static_cast<int>(j));
    EXPECT_TRUE(loss.not_following) << "caught as far off, at " << loss.error_deg << "°";
    EXPECT_LT(loss.error_deg, rig->s.safety.tracking_error_deg) << "the old test alone would have caught it";
    EXPECT_LT(loss.feedback_range_deg, rig->s.safety.following_ratio * loss.command_range_deg);
    EXPECT_LE(rig->loop->sample().t_s - dead_at, 2 * rig->s.safety.tracking_timeout_s + 0.5);
  }
}

// A bus whose board watchdog switched its outputs off while it was away comes back with its servos
// wherever they sagged to. Its joints home again from their feedback, with the homing ramp's limits,
// and blend back into the flight; they never chase the flight's command at once (it was 39° off).
TEST(ControlLoop, ABusBackFromAWatchdogTripHomesItsJointsBeforeTheyRejoin) {
  app::Settings s = default_settings(true);
  auto params = std::make_shared<sim::SimBusParams>(*s.buses[0].config_as<sim::SimBusParams>());
  params->watchdog_s = 0.1;
  s.buses[0].config = params;
  s.safety.bus_timeout_s = 1.0;  // an outage that the loop rides out, but the board's watchdog does not
  auto rig = std::make_unique<Rig>(s);
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->run(437);
  rig->bus(0).set_dead(true);
  rig->run(30);  // 0.3 s: past the 0.1 s watchdog
  rig->bus(0).set_dead(false);
  const std::size_t flap = 1;
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.rejoining_buses != 0; }, 5));
  EXPECT_EQ(rig->bus(0).health().outputs_lost, 1u);
  const TickSample first = rig->loop->sample();
  EXPECT_NEAR(first.cmd_deg[flap], first.fb_deg[flap], 2.0) << "the rejoin did not start where the servo is";
  // Through the rejoin the flaps move within the homing ramp's limits, and then fly again.
  const JointSpec& js = rig->s.joints[flap];
  double prev = first.cmd_deg[flap], far_from_flight = 0.0, v_max = 0.0;
  long ticks = 0;
  for (; rig->loop->sample().rejoining_buses != 0 && ticks < 2000; ++ticks) {
    ASSERT_TRUE(rig->run(1));
    const TickSample& x = rig->loop->sample();
    ASSERT_EQ(x.state, SafetyState::running)
        << to_string(rig->loop->supervisor().reason()) << " at " << x.t_s - first.t_s << " s into the rejoin";
    const double v = (x.cmd_deg[flap] - prev) / rig->s.period_s();
    if (x.t_s - first.t_s < 0.5) v_max = std::max(v_max, std::abs(v));  // inside the homing ramp
    far_from_flight = std::max(far_from_flight, std::abs(x.angles_deg[1] - x.cmd_deg[flap]));
    prev = x.cmd_deg[flap];
  }
  EXPECT_LT(ticks, 2000) << "the bus never finished rejoining";
  EXPECT_LE(v_max, rig->s.safety.homing_fraction * js.max_velocity_dps * 1.01) << "faster than homing";
  EXPECT_GT(far_from_flight, 20.0) << "the flight was never far from the rejoining joint: this tests nothing";
  rig->run(300);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::running);
  EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::none);
}

TEST(ControlLoop, ABusThatComesBackInTimeIsNotLost) {
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  rig->bus(0).set_dead(true);
  rig->run(static_cast<std::int64_t>(0.15 / rig->s.period_s()));
  rig->bus(0).set_dead(false);
  rig->run(200);
  EXPECT_EQ(rig->loop->sample().state, SafetyState::running);
  EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::none);
  EXPECT_GT(rig->bus(0).health().timeouts, 0u);
}

// A bus that fails on and off, each outage shorter than bus_timeout_s, delivers too few frames all
// the same: its rate stops it (on a loaded machine, a Modbus board at 8 ms a byte times out now and
// then between slow replies, and no window was ever judged). A window leaves out up to
// bus_timeout_s of outages, so one short outage a window still never stops a run.
TEST(ControlLoop, ABusThatFailsOnAndOffNeverForLongStopsForItsRate) {
  for (const bool often : {true, false}) {
    SCOPED_TRACE(often ? "dead 15 ticks of every 17" : "dead 15 ticks of every 125");
    auto rig = std::make_unique<Rig>(default_settings(true));
    ASSERT_TRUE(rig->start());
    ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
    const int cycle = often ? 17 : 125;
    const double began = rig->loop->sample().t_s;
    for (int k = 0; k < 600 && rig->loop->sample().state == SafetyState::running; ++k) {
      rig->bus(0).set_dead(k % cycle < 15);
      ASSERT_TRUE(rig->run(1));
    }
    rig->bus(0).set_dead(false);
    ASSERT_GT(rig->bus(0).health().timeouts, 0u);
    if (!often) {
      EXPECT_EQ(rig->loop->sample().state, SafetyState::running) << to_string(rig->loop->supervisor().reason());
      continue;
    }
    ASSERT_EQ(rig->loop->sample().state, SafetyState::stopping);
    EXPECT_EQ(rig->loop->supervisor().reason(), StopReason::bus_lost);
    const BusStop& stop = rig->loop->bus_stop();
    EXPECT_EQ(stop.cause, BusStopCause::slow);
    EXPECT_LT(static_cast<double>(stop.delivered),
              rig->s.safety.bus_rate_stop_fraction * static_cast<double>(stop.sent));
    EXPECT_GE(stop.window_s, rig->s.safety.bus_rate_window_s - 1e-9);
    EXPECT_LT(rig->loop->sample().t_s - began, 3 * rig->s.safety.bus_rate_window_s) << "caught late";
  }
}

TEST(ControlLoop, ConsecutiveRunCallsKeepToTheFixedPeriod) {
  // "The loop has a fixed period, sleeps to absolute deadlines": however run() is called, ticks
  // come one period apart. Here run(1) is called repeatedly with nothing in between; in lockstep
  // the virtual clock must then be at the nominal time of each tick.
  auto rig = std::make_unique<Rig>(default_settings(true));
  ASSERT_TRUE(rig->start());
  sim::VirtualClock& clock = *rig->world->virtual_clock();
  const std::int64_t t0 = clock.now_ns();
  for (int k = 0; k < 100; ++k) rig->loop->run(1, nullptr);
  EXPECT_EQ(rig->loop->loop_time_ns(), t0 + 99 * rig->period_ns);
  EXPECT_EQ(clock.now_ns(), rig->loop->loop_time_ns())
      << "each run(1) ticked at once, without waiting for the next deadline";
}

// ---------------------------------------------------------------------------------------------
// Property tests over random configs, targets and speeds
//
// Each random config flies in lockstep for 20-45 simulated seconds: homing, flight at a random
// manual or flight speed and tempo toward random keypoints, in half the runs an e-stop (held, a
// reset refused while held, release, reset, homing again), then a requested stop to the park pose.
// The runs are made once and shared; each TEST below checks one property over all of them, so a
// failure names the property that broke. They share one process: ctest runs the whole
// ControlLoopProperty suite as one test (tests/CMakeLists.txt), or each TEST would fly all forty.

struct Scenario {
  double duration_s = 0;
  bool estop = false;
  double estop_at_s = 0, estop_hold_s = 0;
  double stop_at_s = 0;
};

app::Settings random_settings(std::mt19937_64& rng, int n, Scenario& sc) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  app::Settings s = default_settings(true);
  s.flight.seed = rng() % 1000;
  auto& m = s.flight.maneuver;
  m.angle[1].amp_pp_deg = 80 + 90 * u(rng);
  m.angle[1].freq_max_hz = 6 + 8 * u(rng);
  m.angle[2].amp_pp_deg = 6 + 24 * u(rng);
  m.angle[3].amp_pp_deg = 5 + 35 * u(rng);
  m.angle[4].amp_pp_deg = 10 + 30 * u(rng);
  if (u(rng) < 0.3) {  // the thorax on its own accumulator, as the paper's table reads
    m.angle[0].follows = Angle::beta;
    m.angle[0].freq_max_hz = 1 + 3 * u(rng);
    m.angle[0].mean_deg = 0.0;
  }
  s.manual_speed = u(rng) < 0.7 ? std::optional<double>(0.6 + 0.4 * u(rng)) : std::nullopt;
  s.tempo = 0.6 + 0.8 * u(rng);
  // A random garden: 3 to 6 keypoints, all within each other's sensory range.
  std::vector<flight::Vec3> kps;
  const int nk = 3 + static_cast<int>(4 * u(rng));
  for (int k = 0; k < nk; ++k) kps.emplace_back(-1.5 + 3 * u(rng), -1.5 + 3 * u(rng), 1.2 + 0.8 * u(rng));
  s.flight.path.keypoints = kps;
  s.flight.start_position_m = kps.front() + flight::Vec3(0.3, -0.2, 0.0);
  const double periods[] = {0.005, 0.01, 0.01, 0.02};
  s.safety.period_s = periods[rng() % 4];
  for (std::size_t j = 0; j < s.joints.size(); ++j) {
    JointSpec& js = s.joints[j];
    js.offset_deg = u(rng) < 0.5 ? 0.0 : -5 + 10 * u(rng);
    const double h = home_degrees(js, m);
    const bool tight = u(rng) < 0.2;  // limits that bind the stroke
    js.min_deg = std::max(-90.0, std::min(0.0, h - (tight ? 2 + 10 * u(rng) : 3 + 70 * u(rng))));
    js.max_deg = std::min(90.0, std::max(0.0, h + (tight ? 2 + 10 * u(rng) : 3 + 70 * u(rng))));
    js.max_velocity_dps = 150 + 750 * u(rng);
    js.max_accel_dps2 = 2500 + 17500 * u(rng);
    js.park_deg.reset();
    if (u(rng) < 0.3) js.park_deg = js.min_deg + (js.max_deg - js.min_deg) * u(rng);
    s.calibration[j] = nominal_calibration(js);
    if (u(rng) < 0.3) {
      // A servo mounted the other way round: the pulse falls as the angle rises, so the pulse at
      // min_deg (max_us when reversed) is the nominal one mirrored about 1500 µs. Flipping `reversed`
      // alone (as this test once did) leaves a joint with min_deg = 0 a pulse that never moves, a
      // servo that never follows: the tracking check's range test stopped those flights.
      Calibration& c = s.calibration[j];
      const double lo = c.min_us, hi = c.max_us;
      c.min_us = 3000.0 - hi;
      c.max_us = 3000.0 - lo;
      c.reversed = true;
    }
  }
  s.limiter.margin = 0.6 + 0.4 * u(rng);
  const bool slow_tempo = n % 4 != 3;  // a quarter keep the model's tempo and shrink the stroke instead
  s.limiter.tempo_scale = slow_tempo ? 0.0 : 1.0;
  s.limiter.trade = slow_tempo ? (n % 8 == 1 ? 1.0 : 0.49 * u(rng)) : 0.0;
  s.safety.homing_fraction = 0.1 + 0.5 * u(rng);
  s.safety.homing_min_s = 0.2 + 1.8 * u(rng);
  s.safety.stopping_fraction = 0.2 + 0.8 * u(rng);
  s.safety.stopping_min_s = 0.1 + 0.9 * u(rng);

  sc.duration_s = 20 + 25 * u(rng);
  sc.estop = n % 2 == 0;
  sc.estop_at_s = 6 + (sc.duration_s / 2 - 6) * u(rng);
  sc.estop_hold_s = 0.3 + 1.5 * u(rng);
  sc.stop_at_s = sc.duration_s - 5;
  return s;
}

std::string describe(const app::Settings& s, const Scenario& sc, int n) {
  std::ostringstream o;
  o << "config " << n << ": period " << s.period_s() << " s, speed "
    << (s.manual_speed ? std::to_string(*s.manual_speed) : std::string("flight")) << ", tempo " << s.tempo << ", flap "
    << s.flight.maneuver.angle[1].amp_pp_deg << "° at " << s.flight.maneuver.angle[1].freq_max_hz << " Hz, thorax "
    << (s.flight.maneuver.angle[0].follows == Angle::gamma ? "follows the flap" : "on its own") << ", limiter margin "
    << s.limiter.margin << ", tempo scale " << s.limiter.tempo_scale << " (0: auto), trade " << s.limiter.trade
    << ", e-stop " << (sc.estop ? "at " + std::to_string(sc.estop_at_s) + " s" : std::string("none")) << ", stop at "
    << sc.stop_at_s << " s";
  return o.str();
}

struct ConfigResult {
  std::string what;
  bool slows_tempo = true, estop = false;
  bool started = false, ended = false, parked = false, reason_requested = false;
  bool homed = false, stopped_from_running = false, stop_parked = false, rehomed = false;
  bool reset_refused_while_held = true;
  double park_err_deg = 0.0;
  long ticks = 0, tick_gaps = 0, pos = 0, vel = 0, acc = 0;
  double worst_v = 0, worst_a = 0;
  std::string first;
  long power_in_estop = 0, estop_moves = 0, resumes = 0;
  double resume_gap_fb = 0, resume_gap_cmd = 0;
  long phase_checks = 0, phase_active = 0, phase_amp_active = 0, steady_clips = 0, cycles = 0;
  double phase_max = 0, min_tempo = 1;
  std::string phase_worst;
};

ConfigResult run_random_config(std::mt19937_64& rng, int n) {
  Scenario sc;
  const app::Settings s = random_settings(rng, n, sc);
  ConfigResult r;
  r.what = describe(s, sc, n);
  r.slows_tempo = s.limiter.tempo_scale == 0.0;
  r.estop = sc.estop;
  auto rig = std::make_unique<Rig>(s);
  Checker check(rig->s, 3.0);  // phases are read from 3 s after running begins
  check.loop = rig->loop.get();
  int step = 0;
  double pressed_at = 0.0;
  bool stop_sent = false;
  int refused_before = 0;
  check.script = [&](const TickSample& x) {
    if (sc.estop) {
      switch (step) {
        case 0:
          if (x.state == SafetyState::running && x.t_s >= sc.estop_at_s) {
            rig->estop().press();
            pressed_at = x.t_s;
            step = 1;
          }
          break;
        case 1:
          if (x.t_s >= pressed_at + sc.estop_hold_s) {
            refused_before = rig->loop->supervisor().refused_resets();
            rig->loop->request_reset();  // still held: must be refused
            step = 2;
          }
          break;
        case 2:
          r.reset_refused_while_held =
              x.state == SafetyState::estop && rig->loop->supervisor().refused_resets() == refused_before + 1;
          rig->estop().release();
          step = 3;
          break;
        case 3:
          rig->loop->request_reset();
          step = 4;
          break;
        default: break;
      }
    }
    if (!stop_sent && x.t_s >= sc.stop_at_s && (!sc.estop || step == 4) && x.state != SafetyState::estop) {
      rig->loop->request_stop();
      stop_sent = true;
    }
  };
  r.started = rig->start();
  if (!r.started) return r;
  const auto max_ticks = static_cast<std::int64_t>((sc.duration_s + 30) / s.period_s());
  r.ended = !rig->run(max_ticks, &check);
  const TickSample& last = rig->loop->sample();
  r.parked = last.state == SafetyState::parked;
  r.reason_requested = rig->loop->supervisor().reason() == StopReason::requested;
  if (!r.reason_requested)
    r.what += fmt::format(" [stopped for {}: joint {} {}, error {:.1f}°, ranges {:.2f}° of {:.2f}°]",
                          to_string(rig->loop->supervisor().reason()), rig->loop->tracking_loss().joint,
                          rig->loop->tracking_loss().not_following ? "not following" : "far off",
                          rig->loop->tracking_loss().error_deg, rig->loop->tracking_loss().feedback_range_deg,
                          rig->loop->tracking_loss().command_range_deg);
  for (std::size_t j = 0; j < s.joints.size(); ++j)
    r.park_err_deg = std::max(r.park_err_deg, std::abs(last.cmd_deg[j] - rig->park(j)));
  r.homed = check.saw(SafetyState::homing, SafetyState::running);
  r.stopped_from_running = check.saw(SafetyState::running, SafetyState::stopping);
  r.stop_parked = check.saw(SafetyState::stopping, SafetyState::parked);
  r.rehomed = check.saw(SafetyState::estop, SafetyState::homing);
  r.ticks = check.ticks_;
  r.tick_gaps = check.tick_gaps_;
  r.pos = check.pos_violations_;
  r.vel = check.vel_violations_;
  r.acc = check.acc_violations_;
  r.worst_v = check.worst_v_;
  r.worst_a = check.worst_a_;
  r.first = check.first_;
  r.power_in_estop = check.power_in_estop_;
  r.estop_moves = check.estop_cmd_moves_;
  r.resumes = check.resumes_;
  r.resume_gap_fb = check.resume_gap_fb_;
  r.resume_gap_cmd = check.resume_gap_cmd_;
  r.phase_checks = check.phase_checks_;
  r.phase_active = check.phase_checks_active_;
  r.phase_amp_active = check.phase_checks_amp_active_;
  r.phase_max = check.phase_err_max_deg_;
  r.phase_worst = check.phase_worst_;
  r.steady_clips = check.steady_clips_;
  r.cycles = check.cycles_;
  r.min_tempo = check.min_tempo_;
  return r;
}

// Forty natively; under qemu-user the first eight of the same forty (support/slow_builds.hpp).
constexpr int kRandomConfigs = papilio::testing::emulated_share(40, 5);

const std::vector<ConfigResult>& random_runs() {
  static const std::vector<ConfigResult> runs = [] {
    std::mt19937_64 rng(20240601);
    std::vector<ConfigResult> out;
    for (int n = 0; n < kRandomConfigs; ++n) out.push_back(run_random_config(rng, n));
    return out;
  }();
  return runs;
}

TEST(ControlLoopProperty, EveryRandomRunHomesFliesAndParksAtItsParkPose) {
  long ticks = 0;
  for (const ConfigResult& r : random_runs()) {
    SCOPED_TRACE(r.what);
    ASSERT_TRUE(r.started);
    EXPECT_TRUE(r.ended) << "the run should end parked";
    EXPECT_TRUE(r.parked);
    EXPECT_TRUE(r.reason_requested);
    EXPECT_TRUE(r.homed);
    EXPECT_TRUE(r.stopped_from_running);
    EXPECT_TRUE(r.stop_parked);
    EXPECT_LT(r.park_err_deg, 1e-6) << "the commands end at the park pose";
    EXPECT_EQ(r.tick_gaps, 0);
    if (r.estop) {
      EXPECT_TRUE(r.reset_refused_while_held);
      EXPECT_EQ(r.resumes, 1);
      EXPECT_TRUE(r.rehomed);
    }
    ticks += r.ticks;
  }
  EXPECT_EQ(random_runs().size(), static_cast<std::size_t>(kRandomConfigs));
  EXPECT_GT(ticks, kRandomConfigs * 1000);
}

TEST(ControlLoopProperty, CommandsNeverLeaveTheSoftLimits) {
  for (const ConfigResult& r : random_runs()) EXPECT_EQ(r.pos, 0) << r.what << r.first;
}

TEST(ControlLoopProperty, CommandsNeverExceedAVelocityLimit) {
  // Including across cycle boundaries, homing → running, running → stopping and the resume.
  for (const ConfigResult& r : random_runs())
    EXPECT_EQ(r.vel, 0) << r.what << " (worst |v|/vmax " << r.worst_v << ")" << r.first;
}

TEST(ControlLoopProperty, CommandsNeverExceedAnAccelerationLimit) {
  for (const ConfigResult& r : random_runs())
    EXPECT_EQ(r.acc, 0) << r.what << " (worst |a|/amax " << r.worst_a << ")" << r.first;
}

TEST(ControlLoopProperty, EstopCutsPowerAndFreezesEveryCommand) {
  for (const ConfigResult& r : random_runs()) {
    EXPECT_EQ(r.power_in_estop, 0) << r.what;
    EXPECT_EQ(r.estop_moves, 0) << r.what;
    EXPECT_LE(r.resume_gap_fb, 1e-9) << r.what << ": homing after a reset starts where the servos stand";
  }
}

TEST(ControlLoopProperty, CommandsAreContinuousAcrossTheResumeAfterAnEstop) {
  // The last command before the reset is what the bus was told; the first command after it should
  // not be further from it than the joint may move in one tick. (Homing starts from the feedback,
  // which lags the frozen command by the servo's tracking error.)
  long resumes = 0;
  for (const ConfigResult& r : random_runs()) {
    if (!r.estop) continue;
    ++resumes;
    EXPECT_LE(r.resume_gap_cmd, 1.0 + 1e-6)
        << r.what << ": the command jumped by " << r.resume_gap_cmd << " x vmax·period at the resume";
  }
  EXPECT_GE(resumes, kRandomConfigs / 4);  // half the configs press the e-stop
}

void expect_phases_coupled(bool slows_tempo) {
  long active = 0, all = 0, cycles = 0;
  for (const ConfigResult& r : random_runs()) {
    if (r.slows_tempo != slows_tempo) continue;
    cycles += r.cycles;
    EXPECT_LT(r.phase_max, 1.0) << r.what << r.phase_worst << "\n  guard clips in steady flight: " << r.steady_clips;
    active += slows_tempo ? r.phase_active : r.phase_amp_active;
    all += r.phase_checks;
  }
  // The limiter was clearly at work in a good share of the checked ticks: tempo_scale < 0.5 when it
  // slows the tempo, amp_scale < 0.5 when it shrinks the stroke.
  EXPECT_GT(all, 250 * kRandomConfigs);  // 10,000 over the forty flights (fewer under emulation)
  EXPECT_GT(active, all / 5);
  EXPECT_GT(cycles, 100) << "the checks should span many flap cycles (and their boundaries)";
}

TEST(ControlLoopProperty, PhasesStayCoupledWhenTheLimiterSlowsTheTempo) { expect_phases_coupled(true); }

TEST(ControlLoopProperty, PhasesStayCoupledWhenTheLimiterShrinksTheStroke) { expect_phases_coupled(false); }

// ---------------------------------------------------------------------------------------------
// Plumbing: the queue to the telemetry thread and the latency histogram

TEST(SpscQueue, KeepsOrderAndReportsFullAndEmpty) {
  SpscQueue<int> q(4);
  EXPECT_EQ(q.capacity(), 4u);
  int v = -1;
  EXPECT_FALSE(q.try_pop(v));
  for (int k = 0; k < 4; ++k) EXPECT_TRUE(q.try_push(k));
  EXPECT_FALSE(q.try_push(99)) << "full";
  for (int k = 0; k < 2; ++k) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, k);
  }
  EXPECT_TRUE(q.try_push(4));
  EXPECT_TRUE(q.try_push(5));
  EXPECT_FALSE(q.try_push(6));
  for (int k = 2; k < 6; ++k) {
    ASSERT_TRUE(q.try_pop(v));
    EXPECT_EQ(v, k);
  }
  EXPECT_FALSE(q.try_pop(v));
  // Wrapping round many times keeps order.
  for (int k = 0; k < 1000; ++k) {
    ASSERT_TRUE(q.try_push(k));
    ASSERT_TRUE(q.try_pop(v));
    ASSERT_EQ(v, k);
  }
}

TEST(SpscQueue, TwoThreadsPassAMillionItemsInOrder) {
  struct Item {
    std::uint64_t seq;
    std::uint64_t check;
  };
  SpscQueue<Item> q(1024);
  constexpr std::uint64_t kItems = 1000000;
  std::atomic<bool> go{false};
  std::thread producer([&] {
    while (!go.load()) {
    }
    for (std::uint64_t k = 0; k < kItems;) {
      if (q.try_push({k, k * 2654435761u})) ++k;
      else std::this_thread::yield();
    }
  });
  go.store(true);
  std::uint64_t expected = 0, bad = 0, full_spins = 0;
  Item it{};
  while (expected < kItems) {
    if (q.try_pop(it)) {
      bad += it.seq != expected || it.check != expected * 2654435761u;
      ++expected;
    } else {
      ++full_spins;
      std::this_thread::yield();
    }
  }
  producer.join();
  EXPECT_EQ(expected, kItems);
  EXPECT_EQ(bad, 0u);
  EXPECT_FALSE(q.try_pop(it)) << "nothing extra";
}

TEST(LatencyHistogram, PercentilesRoundUpToTheBinAndMaxIsExact) {
  LatencyHistogram h;
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.percentile(0.5), 0);
  // 1 .. 1000 µs plus 0.3 µs each, in a scrambled order.
  std::vector<std::int64_t> v;
  for (int k = 1; k <= 1000; ++k) v.push_back(k * 1000 + 300);
  std::mt19937 rng(2);
  std::shuffle(v.begin(), v.end(), rng);
  for (auto ns : v) h.record(ns);
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_EQ(h.max(), 1000300);
  std::sort(v.begin(), v.end());
  for (double q : {0.01, 0.1, 0.5, 0.9, 0.99, 0.999}) {
    const auto exact = v[static_cast<std::size_t>(std::ceil(q * 1000)) - 1];
    const std::int64_t p = h.percentile(q);
    EXPECT_GE(p, exact) << q;
    EXPECT_LT(p, exact + 1000) << q << ": within one 1 µs bin";
  }
  EXPECT_EQ(h.percentile(0.5), 501000);
  EXPECT_EQ(h.percentile(1.0), 1000300);
  EXPECT_EQ(h.percentile(0.0), 2000) << "the smallest sample's bin";
  // Percentiles are monotonic in q.
  std::int64_t last = 0;
  for (double q = 0.0; q <= 1.0; q += 0.01) {
    EXPECT_GE(h.percentile(q), last);
    last = h.percentile(q);
  }
}

TEST(LatencyHistogram, OverflowNegativesAndClear) {
  LatencyHistogram h;
  h.record(-5);
  h.record(70000000);  // 70 ms: past the last bin
  h.record(10000);
  EXPECT_EQ(h.count(), 3u);
  EXPECT_EQ(h.max(), 70000000);
  EXPECT_EQ(h.percentile(1.0 / 3.0), 1000) << "the negative counts as 0";
  EXPECT_EQ(h.percentile(0.66), 11000);
  EXPECT_EQ(h.percentile(0.99), 70000000) << "the overflow bin reports the exact maximum";
  h.clear();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.max(), 0);
  EXPECT_EQ(h.percentile(0.99), 0);
}

// ---------------------------------------------------------------------------------------------
// A joint's gain set while it flies (the live panel's `set`, docs/panel.md)

TEST(ControlLoop, AJointsGainIsHeldToItsConfiguredOneAndEasedInWithEveryLimitKept) {
  app::Settings s = default_settings(true);
  auto rig = std::make_unique<Rig>(s);
  ASSERT_TRUE(rig->start());
  ASSERT_TRUE(rig->run_until([](const TickSample& x) { return x.state == SafetyState::running; }, 2000));
  const std::size_t flap = 1;  // left_fore_flap, configured gain 1
  EXPECT_EQ(rig->loop->joint_gain_max(flap), 1.0);
  // Above the configured gain, negative, not a number, or no joint: held, and said so.
  EXPECT_FALSE(rig->loop->set_joint_gain(flap, 1.5));
  EXPECT_EQ(rig->loop->joint_gain(flap), 1.0);
  EXPECT_FALSE(rig->loop->set_joint_gain(flap, -0.5));
  EXPECT_EQ(rig->loop->joint_gain(flap), 0.0);
  EXPECT_FALSE(rig->loop->set_joint_gain(flap, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(rig->loop->joint_gain(flap), 0.0);
  EXPECT_FALSE(rig->loop->set_joint_gain(99, 0.5));
  // Gain 0: the joint eases to its mean pose (no jump: the limits hold on every tick), at
  // kGainPerSecond, and then stands still while the others fly on.
  EXPECT_TRUE(rig->loop->set_joint_gain(flap, 0.0));
  Checker check(s, 0.0);
  const double ease_s = 1.0 / ControlLoop::kGainPerSecond;
  const auto ease_ticks = static_cast<std::int64_t>(std::ceil(ease_s / s.period_s()));
  ASSERT_TRUE(rig->run(ease_ticks + 1, &check));
  EXPECT_EQ(rig->loop->sculpture().joints[flap].gain, 0.0);
  ASSERT_TRUE(rig->run(50, &check));  // the guard's braking from the last stroke is over
  double lo = 1e9, hi = -1e9, other_lo = 1e9, other_hi = -1e9;
  struct Range final : TickObserver {
    double *lo, *hi, *olo, *ohi;
    void on_tick(const TickSample& x) override {
      *lo = std::min(*lo, x.cmd_deg[1]);
      *hi = std::max(*hi, x.cmd_deg[1]);
      *olo = std::min(*olo, x.cmd_deg[2]);
      *ohi = std::max(*ohi, x.cmd_deg[2]);
    }
  } range;
  range.lo = &lo, range.hi = &hi, range.olo = &other_lo, range.ohi = &other_hi;
  ASSERT_TRUE(rig->run(200, &range));
  EXPECT_LT(hi - lo, 1.0) << "gain 0 still moves it";
  EXPECT_NEAR(lo, rig->home(flap), 1.0);
  EXPECT_GT(other_hi - other_lo, 20.0) << "the other fore-wing flew on";
  EXPECT_EQ(check.pos_violations_ + check.vel_violations_ + check.acc_violations_, 0);
}

}  // namespace
}  // namespace papilio::control
