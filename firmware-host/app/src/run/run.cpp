#include "papilio/app/run/run.hpp"

#include <fmt/format.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "papilio/app/hardware/gpio_world.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/app/run/panel_model.hpp"
#include "papilio/app/run/service.hpp"
#include "papilio/app/run/show_driver.hpp"
#include "papilio/app/run/show_network.hpp"
#include "papilio/app/run/stop_signals.hpp"
#include "papilio/app/run/telemetry.hpp"
#include "papilio/app/run/trace.hpp"
#include "papilio/app/tools/motion.hpp"
#include "papilio/app/tools/plot.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/panel/panel_link.hpp"

namespace papilio::app {

namespace {

// The --sim-event actions on one joint's simulated servo: a fault and its end.
bool is_joint_action(const std::string& a) {
  for (const char* p : {"freeze:", "thaw:", "dead:", "revive:"})
    if (a.rfind(p, 0) == 0) return true;
  return false;
}

// Applies scheduled events on the loop's thread, between ticks, so lockstep runs stay deterministic,
// and ends the run at its duration. The first of a run's tick observers.
class RunDriver final : public control::TickObserver {
 public:
  RunDriver(control::ControlLoop& loop, Hardware& world, const Settings& s, std::vector<SimEvent> events,
            std::optional<double> duration)
      : loop_(loop), world_(world), settings_(s), events_(std::move(events)), duration_(duration) {
    std::stable_sort(events_.begin(), events_.end(),
                     [](const SimEvent& a, const SimEvent& b) { return a.t_s < b.t_s; });
  }

  void on_tick(const control::TickSample& s) override {
    // The next tick's nominal time, for the simulated hardware.
    world_.advance_to(loop_.loop_elapsed_ns() + static_cast<std::int64_t>(std::llround(settings_.period_s() * 1e9)));
    while (next_event_ < events_.size() && events_[next_event_].t_s <= s.t_s + 1e-9) apply(events_[next_event_++]);
    if (duration_ && s.t_s + 1e-9 >= *duration_) loop_.request_stop();
  }

 private:
  int joint_index(const std::string& name) const {
    for (std::size_t j = 0; j < settings_.joints.size(); ++j)
      if (settings_.joints[j].name == name) return static_cast<int>(j);
    return -1;
  }

  void apply(const SimEvent& e) {
    const std::string& a = e.action;
    if (a == "estop") {
      if (world_.estop()) world_.estop()->press();
      else loop_.request_estop();
    } else if (a == "release") {
      if (world_.estop()) world_.estop()->release();
    } else if (a == "reset") {
      // Through the simulated reset button when the config has one, as a real one would.
      if (auto* button = world_.gpio().sim_reset()) {
        button->press();
        button->release();
      } else {
        loop_.request_reset();
      }
    } else if (a == "stop") {
      loop_.request_stop();
    } else if (a == "bus-dead" || a == "bus-alive") {
      for (std::size_t b = 0; b < world_.bus_count(); ++b)
        if (auto* sim = world_.sim_bus(b)) sim->set_dead(a == "bus-dead");
    } else if (a.rfind("trigger:", 0) == 0) {
      // A visitor passes a simulated trigger input: a press and a release.
      if (auto* in = world_.gpio().sim_trigger(a.substr(8))) {
        in->press();
        in->release();
      }
    } else if (is_joint_action(a)) {
      const int j = joint_index(a.substr(a.find(':') + 1));
      if (j < 0) return;
      const auto& js = settings_.joints[static_cast<std::size_t>(j)];
      auto* bus = world_.sim_bus(static_cast<std::size_t>(js.bus));
      if (!bus) return;  // faults are injected into simulated boards only
      const std::string kind = a.substr(0, a.find(':'));
      // freeze/thaw: the feedback stops changing, or moves again; dead/revive: the servo ignores its
      // targets, or follows them again.
      if (kind == "freeze" || kind == "thaw") bus->freeze_feedback(js.channel, kind == "freeze");
      else bus->set_channel_dead(js.channel, kind == "dead");
    }
  }

  control::ControlLoop& loop_;
  Hardware& world_;
  const Settings& settings_;
  std::vector<SimEvent> events_;
  std::size_t next_event_ = 0;
  std::optional<double> duration_;
};

// Real-time scheduling and locked memory, where the system allows them.
void ask_for_realtime(const LoopSettings& l) {
  if (l.lock_memory && mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    spdlog::warn("papilio run: warning: cannot lock memory ({}); carrying on. Fix: run as a service with "
                 "LimitMEMLOCK=infinity, or as root",
                 std::strerror(errno));
  if (l.realtime) {
    sched_param sp{};
    sp.sched_priority = l.rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
      spdlog::warn("papilio run: warning: no real-time priority (SCHED_FIFO {}: {}); carrying on. Fix: run "
                   "as a service with LimitRTPRIO={}, or as root",
                   l.rt_priority, std::strerror(errno), l.rt_priority);
  }
}

std::string us(std::int64_t ns) { return fmt::format("{:.1f}", static_cast<double>(ns) * 1e-3); }

// Why the run stopped, for the summary: a bus that stopped it says how.
std::string stop_reason_text(const control::ControlLoop& loop) {
  const control::StopReason why = loop.supervisor().reason();
  if (why == control::StopReason::bus_lost) {
    switch (loop.bus_stop().cause) {
      case control::BusStopCause::slow: return "bus too slow";
      case control::BusStopCause::fault: return "board fault";
      default: break;
    }
  }
  return std::string(control::to_string(why));
}

// The error for a controlled stop that a bus made: what the bus did, what became of the servos
// (did the park reach them?), and the fix.
std::string bus_stop_message(const Settings& s, const control::ControlLoop& loop, Hardware& world) {
  const control::BusStop& stop = loop.bus_stop();
  const auto b = static_cast<std::size_t>(std::max(0, loop.lost_bus()));
  const std::string name = b < s.buses.size() ? s.buses[b].name : "?";
  if (b >= world.bus_count()) return fmt::format("controlled stop: bus \"{}\" was lost", name);
  hal::ServoBus& bus = world.bus(b);
  switch (stop.cause) {
    case control::BusStopCause::slow: {
      // Found by its own window, or through a joint that fell behind while it delivered few frames.
      const int j = stop.joint;
      const std::string why =
          j >= 0 && static_cast<std::size_t>(j) < s.joints.size()
              ? fmt::format("under [safety] bus_rate_warn_fraction = {:g}: joint \"{}\" fell more than "
                            "tracking_error_deg = {:g}° behind its command",
                            s.safety.bus_rate_warn_fraction, s.joints[static_cast<std::size_t>(j)].name,
                            s.safety.tracking_error_deg)
              : fmt::format("under [safety] bus_rate_stop_fraction = {:g}", s.safety.bus_rate_stop_fraction);
      return fmt::format(
          "controlled stop: bus \"{}\" delivered {:.1f} frames/s of the {:.1f} the loop sent it over {:.1f} s ({} of "
          "{} frames; {} replaced by newer ones before they were sent), too few for the servos to follow the motion "
          "({}). The sculpture was parked, at the bus's pace. Fix: find what slows the bus down (`papilio check` "
          "shows the rate it should sustain), or raise [loop] period_s",
          name, stop.delivered_hz, stop.sent_hz, stop.window_s, stop.delivered, stop.sent, stop.replaced, why);
    }
    case control::BusStopCause::fault:
      return fmt::format("controlled stop: bus \"{}\": {}. The sculpture was parked", name, bus.stop_cause());
    default: break;
  }
  std::string what = fmt::format("controlled stop: bus \"{}\" stopped answering for longer than [safety] "
                                 "bus_timeout_s = {:g} s. ",
                                 name, s.safety.bus_timeout_s);
  // Did the park reach this bus's servos? Only if it answered again during the stop.
  const hal::BusHealth h = bus.health();
  if (h.failing_for_ns == 0 && h.frames_ok > stop.frames_ok)
    return what + "It answered again during the stop, and the sculpture was parked. Fix: check the bus's cable and "
                  "power, then run again";
  const std::size_t others = s.buses.size() - 1;
  what += others == 0 ? "It could not carry the park: its outputs were left to "
                      : fmt::format("The other bus{} parked {} servos; this one could not carry the park, and its "
                                    "outputs were left to ",
                                    others == 1 ? "" : "es", others == 1 ? "its" : "their");
  const hal::ServoCapabilities caps = bus.capabilities();
  const bool relay = s.gpio.backend == "gpiod" && world.gpio().power_relay() != nullptr;
  std::string guard;
  if (caps.has_watchdog)
    guard = caps.watchdog_s > 0.0
                ? fmt::format("its boards' watchdog, which switches them off {:g} ms after the last write that got "
                              "through",
                              caps.watchdog_s * 1e3)
                : "its device's own watchdog, which switches them off once frames stop";
  if (relay)
    guard += fmt::format("{}the power relay ([gpio.power_relay]), opened once the others parked",
                         guard.empty() ? "" : ", and to ");
  if (guard.empty())
    return what + "nothing: no watchdog is armed on it and no power relay cuts its servos, so they hold their last "
                  "pulses until their supply is cut. Fix: cut their power now; then give the bus a watchdog (or its "
                  "servo supply a [gpio.power_relay]), and check its cable and power";
  return what + guard + ". Fix: check the bus's cable and power, then run again";
}

// Waits (at most half a second) until no bus's counters change over 20 ms.
void settle_buses(Hardware& world) {
  auto counts = [&] {
    std::vector<std::uint64_t> c;
    for (std::size_t b = 0; b < world.bus_count(); ++b) {
      const hal::BusHealth h = world.bus(b).health();
      c.push_back(h.frames_ok + h.dropped_frames + h.timeouts + h.io_errors + h.protocol_errors);
    }
    return c;
  };
  auto before = counts();
  for (int i = 0; i < 25; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    auto now = counts();
    if (now == before) return;
    before = std::move(now);
  }
}

void print_summary(const Settings& s, const control::ControlLoop& loop, const Telemetry& tel, double wall_s,
                   const TraceWriter* trace, Hardware& world, bool lockstep) {
  const RunStats& st = tel.stats();
  const auto& sample = loop.sample();
  const double sim_s = sample.t_s;
  const long n = std::max(1L, st.running_samples);
  std::printf("summary: %.1f s in %.2f s wall (%.0fx real time), ended %s%s\n", sim_s, wall_s,
              wall_s > 0 ? sim_s / wall_s : 0.0, std::string(control::to_string(sample.state)).c_str(),
              loop.supervisor().reason() == control::StopReason::none
                  ? ""
                  : fmt::format(" ({})", stop_reason_text(loop)).c_str());
  if (!s.butterflies.empty())
    std::printf("  (the keypoint, path, altitude, speed and flapping lines are the first butterfly's, %s, against "
                "the room's target; `papilio motion` measures each)\n",
                s.butterflies.front().name.c_str());
  long visited = 0, arrivals = 0;
  std::string per;
  for (std::size_t i = 0; i < st.arrivals.size(); ++i) {
    visited += st.arrivals[i] > 0;
    arrivals += st.arrivals[i];
    per += fmt::format("{}{}", i ? " " : "", st.arrivals[i]);
  }
  const std::size_t kp = st.arrivals.size();
  std::printf("  keypoints  %ld of %zu reached, %ld arrivals (%.1f laps); per keypoint: %s\n", visited, kp, arrivals,
              static_cast<double>(arrivals) / static_cast<double>(std::max<std::size_t>(kp, 1)), per.c_str());
  if (s.flight.path.mode == flight::TargetMode::path) {
    const flight::SplineSpec& c = s.flight.path.spline;
    const double len = flight::SampledSpline(c).length();
    const std::string end = c.loop ? fmt::format("{} lap{}", st.path_laps, st.path_laps == 1 ? "" : "s")
                            : st.path_finished_s >= 0.0 ? fmt::format("finished at t = {:.1f} s", st.path_finished_s)
                                                        : std::string("not finished");
    std::printf("  path       %s, %s, %.2f m: %s; distance to it rms %.3f m, max %.3f m\n",
                std::string(flight::to_string(c.kind)).c_str(), c.loop ? "looped" : "open", len, end.c_str(),
                std::sqrt(st.path_dist_sq_sum / static_cast<double>(std::max(1L, st.path_samples))), st.path_dist_max);
  }
  std::printf("  altitude   %.2f .. %.2f m, band %.2f .. %.2f m, outside %.1f%% of the time\n", st.z_min, st.z_max,
              s.altitude_band_m[0], s.altitude_band_m[1], 100.0 * st.outside_band / std::max(1L, st.samples));
  std::printf("  speed      mean %.2f m/s, max %.2f m/s, distance %.1f m\n", st.speed_sum / n, st.speed_max,
              st.distance);
  std::printf("  flapping   mean %.1f Hz, stroke %.0f° peak to peak (the model's)\n", st.flap_sum / n,
              st.stroke_sum / n);
  if (!s.joints.empty()) {
    std::printf("  limiter    tempo x%.3f (min x%.3f), amplitude x%.3f (min x%.3f), guard clips %ld\n",
                st.tempo_scale_sum / n, st.tempo_scale_min, st.amp_scale_sum / n, st.amp_scale_min, loop.guard_clips());
    std::printf("  tracking   |cmd - fb| while running, rms / max (deg):\n");
    for (std::size_t j = 0; j < s.joints.size(); ++j) {
      const long c = std::max(1L, st.err_count[j]);
      std::printf("    %-18s %6.2f / %6.2f%s\n", s.joints[j].name.c_str(), std::sqrt(st.err_sq_sum[j] / c),
                  st.err_max[j], st.err_count[j] == 0 ? "  (no feedback)" : "");
    }
  }
  const auto& w = loop.work();
  const auto& l = loop.lateness();
  // In lockstep nothing sleeps, so there is no lateness to give; the work is the CPU's, as ever.
  const std::string late = lockstep ? std::string("no wake-ups (lockstep)")
                                    : fmt::format("wake-up lateness p50 {} p99 {} max {} µs", us(l.percentile(0.5)),
                                                  us(l.percentile(0.99)), us(l.max()));
  std::printf("  loop       %lld ticks, %lld overruns, e-stops %d; tick work p50 %s p99 %s max %s µs; %s\n",
              static_cast<long long>(sample.tick), static_cast<long long>(loop.overruns()), loop.supervisor().estops(),
              us(w.percentile(0.5)).c_str(), us(w.percentile(0.99)).c_str(), us(w.max()).c_str(), late.c_str());
  // How far apart the buses put one tick's frames on the wire (docs/flock.md, "Many buses").
  if (world.bus_count() > 1) std::printf("  bus skew   %s\n", loop.bus_skew().summary().c_str());
  for (std::size_t b = 0; b < world.bus_count(); ++b) {
    const hal::BusHealth h = world.bus(b).health();
    // Of the frames the loop sent, how many the bus delivered (where it counts them).
    const std::string sent =
        h.frames_written > 0
            ? fmt::format(" of {} sent ({:.0f}%)", h.frames_written,
                          100.0 * static_cast<double>(h.frames_ok) / static_cast<double>(h.frames_written))
            : std::string();
    std::printf("  bus        \"%s\": %llu frames ok%s, %llu timeouts, %llu io errors, %llu protocol errors, %llu "
                "reconnects, %llu frames replaced before sending\n",
                s.buses[b].name.c_str(), static_cast<unsigned long long>(h.frames_ok), sent.c_str(),
                static_cast<unsigned long long>(h.timeouts), static_cast<unsigned long long>(h.io_errors),
                static_cast<unsigned long long>(h.protocol_errors), static_cast<unsigned long long>(h.reconnects),
                static_cast<unsigned long long>(h.dropped_frames));
  }
  if (tel.dropped() > 0) std::printf("  telemetry  %ld samples dropped (the trace has gaps)\n", tel.dropped());
  if (trace)
    std::printf("  trace      %s (%ld rows%s)\n", trace->path().c_str(), trace->rows(),
                trace->dropped_rows() > 0
                    ? fmt::format(", {} dropped while its disk or reader was slow", trace->dropped_rows()).c_str()
                    : "");
}

// The summary's motion lines: what the servos performed, from the trace just written (the report
// of `papilio motion --config`, its main figures). A trace that cannot be measured (a FIFO, too
// short a flight) says why in one line.
void print_motion_summary(const Settings& s, const std::string& config_path, const std::string& trace_path) {
  if (s.joints.empty()) return;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(trace_path, ec)) {
    std::printf("  motion     n/a: the trace is not a file to read back (papilio motion TRACE measures one)\n");
    return;
  }
  try {
    const MotionConfig mc{config_path, s.joints, s.flight.maneuver};
    const MotionReport r = analyse_motion(read_motion_trace_file(trace_path), &mc);
    std::printf("  motion     flap %.2f / %.2f / %.2f Hz (p5/p50/p95) over %ld strokes, stroke %.0f°; vs speed per "
                "stroke Pearson %+.2f Spearman %+.2f\n",
                r.frequency_hz.p5, r.frequency_hz.p50, r.frequency_hz.p95, r.cycles, r.stroke_deg.p50,
                r.frequency_vs_speed.pearson, r.frequency_vs_speed.spearman);
    std::printf("             period change p50 %.1f%% p95 %.1f%%, jerk x%.2f of a sinusoid, %ld hesitations, "
                "phase error worst %.2f°, %ld guard clips while running (papilio motion %s: all of it)\n",
                100 * r.period_change_p50, 100 * r.period_change_p95, r.jerk_ratio, r.hesitations,
                std::max(std::isnan(r.flap_phase_error_max_deg) ? 0.0 : r.flap_phase_error_max_deg,
                         std::isnan(r.other_phase_error_max_deg) ? 0.0 : r.other_phase_error_max_deg),
                std::max(0L, r.guard_clips_running), trace_path.c_str());
  } catch (const std::exception& e) {
    // The reader's message is "motion: ... . Fix: ..."; the summary gives its reason only.
    std::string why = e.what();
    if (why.rfind("motion: ", 0) == 0) why.erase(0, 8);
    if (const auto fix = why.find(". Fix:"); fix != std::string::npos) why.erase(fix);
    std::printf("  motion     n/a: %s\n", why.c_str());
  }
}

// The show inputs' line of the summary: every packet's fate, the cues, and how soon a packet took
// effect.
void print_show_summary(const ShowDriver& d, double period_s) {
  const show::ShowCounters& k = d.last().counters;
  const auto v = [&](show::Verdict x) {
    return static_cast<unsigned long long>(k.verdicts[static_cast<std::size_t>(x)]);
  };
  std::printf("  show       %llu packets, %llu accepted, %llu malformed, %llu not allowed, %llu for other universes, "
              "%llu out of order, %llu refused (priority or second source), %llu preview, %llu sync (%llu held for "
              "sync, %llu synced, %llu replaced while held), %llu losses; "
              "%llu cues, %ld acted on, %ld dropped; %ld software e-stops\n",
              static_cast<unsigned long long>(k.received), static_cast<unsigned long long>(k.accepted),
              static_cast<unsigned long long>(k.malformed), static_cast<unsigned long long>(k.not_allowed),
              static_cast<unsigned long long>(k.other_universe), v(show::Verdict::out_of_order),
              v(show::Verdict::lower_priority) + v(show::Verdict::refused_source), v(show::Verdict::preview),
              static_cast<unsigned long long>(k.sync), static_cast<unsigned long long>(k.held_for_sync),
              static_cast<unsigned long long>(k.synced), static_cast<unsigned long long>(k.sync_replaced),
              static_cast<unsigned long long>(k.losses), static_cast<unsigned long long>(k.cues), d.cues_applied(),
              d.cues_dropped(), d.estops());
  if (k.osc_messages > 0 || std::any_of(k.osc_errors.begin(), k.osc_errors.end(), [](auto n) { return n > 0; })) {
    std::string refused;
    for (std::size_t e = 0; e < show::kOscErrorCount; ++e)
      if (k.osc_errors[e] > 0)
        refused += fmt::format(", {} {}", k.osc_errors[e], show::to_string(static_cast<show::OscError>(e)));
    std::printf("  show       OSC: %llu messages acted on%s\n", static_cast<unsigned long long>(k.osc_messages),
                refused.c_str());
  }
  const control::LatencyHistogram& l = d.latency();
  if (l.count() > 0) {
    const auto ticks = [&](std::int64_t ns) { return static_cast<double>(ns) * 1e-9 / period_s; };
    std::printf("  show       packet to the loop: p50 %s µs (%.2f ticks), p99 %s µs (%.2f ticks), over %llu packets\n",
                us(l.percentile(0.5)).c_str(), ticks(l.percentile(0.5)), us(l.percentile(0.99)).c_str(),
                ticks(l.percentile(0.99)), static_cast<unsigned long long>(l.count()));
  }
}

// The joints over the network: a node's frames and how soon each reached the servos; a conductor's
// frames sent.
void print_network_summary(const DirectJoints* d, const show::SacnSender* out, double period_s) {
  if (d) {
    const control::LatencyHistogram& l = d->to_write();
    const auto ticks = [&](std::int64_t ns) { return static_cast<double>(ns) * 1e-9 / period_s; };
    std::printf("  show       direct: %llu frames followed, %llu superseded; arrival to servo write: "
                "p50 %s µs (%.2f ticks), p99 %s µs (%.2f ticks)\n",
                static_cast<unsigned long long>(d->frames()), static_cast<unsigned long long>(d->superseded()),
                us(l.percentile(0.5)).c_str(), ticks(l.percentile(0.5)), us(l.percentile(0.99)).c_str(),
                ticks(l.percentile(0.99)));
    // The node's ticks locked to the conductor's frames (docs/show-control.md, "Phase lock").
    if (const show::PhaseLock* lock = d->phase_lock())
      std::printf("  show       phase lock: %s at the end; %llu corrections, %.2f ms moved in all\n",
                  lock->locked() ? "locked" : "free-running", static_cast<unsigned long long>(lock->corrections()),
                  static_cast<double>(lock->shifted_ns()) * 1e-6);
  }
  if (out) {
    const show::SenderCounters c = out->counters();
    std::printf("  show       sACN out: %llu frames, %llu packets (%llu sync, %llu discovery), %llu replaced before "
                "sending, %llu send errors\n",
                static_cast<unsigned long long>(c.frames), static_cast<unsigned long long>(c.packets),
                static_cast<unsigned long long>(c.sync), static_cast<unsigned long long>(c.discovery),
                static_cast<unsigned long long>(c.replaced), static_cast<unsigned long long>(c.errors));
  }
}

}  // namespace

std::optional<SimEvent> parse_sim_event(const std::string& text, std::string& error) {
  const auto colon = text.find(':');
  SimEvent e;
  try {
    std::size_t used = 0;
    e.t_s = std::stod(text.substr(0, colon), &used);
    if (used != colon) throw std::invalid_argument("time");
  } catch (const std::exception&) {
    error = fmt::format("\"{}\": expected TIME:ACTION, e.g. 30:estop", text);
    return std::nullopt;
  }
  e.action = colon == std::string::npos ? "" : text.substr(colon + 1);
  static const char* plain[] = {"estop", "release", "reset", "stop", "bus-dead", "bus-alive"};
  const bool known = std::any_of(std::begin(plain), std::end(plain), [&](const char* p) { return e.action == p; }) ||
                     is_joint_action(e.action) || e.action.rfind("trigger:", 0) == 0;
  if (!std::isfinite(e.t_s) || e.t_s < 0) {
    error = fmt::format("\"{}\": the time must be a finite number of seconds, 0 or more, e.g. 30:estop", text);
    return std::nullopt;
  }
  if (!known) {
    error = fmt::format("\"{}\": unknown action. Use estop, release, reset, stop, bus-dead, bus-alive, "
                        "freeze:JOINT, thaw:JOINT, dead:JOINT, revive:JOINT or trigger:NAME after a time in seconds",
                        text);
    return std::nullopt;
  }
  return e;
}

int run_flight(const Settings& settings_in, const RunOptions& opt) {
  Settings settings = settings_in;
  if (opt.period_s) settings.safety.period_s = *opt.period_s;
  for (const SimEvent& e : opt.events) {
    const auto name = e.action.substr(e.action.find(':') + 1);
    if (is_joint_action(e.action) &&
        std::none_of(settings.joints.begin(), settings.joints.end(), [&](const auto& j) { return j.name == name; })) {
      spdlog::error("papilio run: --sim-event {}: no joint named \"{}\" in {}", e.action, name, settings.file);
      return 2;
    }
    if (e.action.rfind("trigger:", 0) == 0 &&
        (settings.gpio.backend != "sim" || std::none_of(settings.gpio.triggers.begin(), settings.gpio.triggers.end(),
                                                        [&](const auto& t) { return t.behaviour.name == name; }))) {
      spdlog::error("papilio run: --sim-event {}: no simulated [[gpio.trigger]] named \"{}\" in {}. Fix: add one "
                    "(docs/gpio.md) with [gpio] backend = \"sim\"",
                    e.action, name, settings.file);
      return 2;
    }
  }

  // One butterfly, or a flock of them ([[butterfly]], docs/flock.md) on a pool of threads started
  // here, before the loop. `model` is the one butterfly, or the flock's first.
  std::optional<flight::FlightModel> single;
  std::unique_ptr<flight::Flock> flock;
  std::unique_ptr<flight::WorkerPool> pool;
  try {
    if (settings.butterflies.empty()) {
      single.emplace(settings.flight);
    } else {
      flock = std::make_unique<flight::Flock>(settings.flock_params());
      if (settings.flock_threads > 1) pool = std::make_unique<flight::WorkerPool>(settings.flock_threads);
    }
  } catch (const std::invalid_argument& e) {
    spdlog::error("papilio run: {}: {}", settings.file, e.what());
    return 2;
  }
  flight::FlightModel& model = single ? *single : flock->butterfly(0);
  for (int b = 0; b < settings.butterfly_count(); ++b) {
    flight::FlightModel& m = single ? *single : flock->butterfly(b);
    m.set_manual_speed(opt.speed ? opt.speed : settings.manual_speed);
    m.set_tempo(opt.tempo.value_or(settings.tempo));
  }
  std::unique_ptr<Hardware> world_ptr;
  try {
    world_ptr = std::make_unique<Hardware>(settings, opt.fast);
  } catch (const std::exception& e) {
    spdlog::error("papilio run: {}", e.what());
    return 1;
  }
  Hardware& world = *world_ptr;
  // The show-control inputs ([sacn], [artnet]): their sockets are bound here, before the loop, so
  // a port that cannot be had stops the run with the reason; nothing listens without them.
  std::unique_ptr<show::ShowReceiver> show_receiver;
  if (settings.show.any()) {
    try {
      show_receiver = std::make_unique<show::ShowReceiver>(settings.show);
    } catch (const std::exception& e) {
      spdlog::error("papilio run: {}: {}", settings.file, e.what());
      return 1;
    }
  }
  // The joints over the show network: a node's follow the direct personality, a conductor's go out
  // as sACN ([sacn_out]); nothing is sent without it.
  std::optional<DirectJoints> direct_joints;
  if (show_receiver && settings.show.direct()) direct_joints.emplace(*show_receiver, settings.joints);
  std::unique_ptr<show::SacnSender> sacn_sender;
  if (settings.show.sacn_out.enabled) {
    try {
      sacn_sender = std::make_unique<show::SacnSender>(settings.show.sacn_out, conductor_cid(settings.show.sacn_out));
    } catch (const std::exception& e) {
      spdlog::error("papilio run: {}: {}", settings.file, e.what());
      return 1;
    }
  }
  std::optional<Conductor> conductor;
  if (sacn_sender) conductor.emplace(*sacn_sender, settings.joints, settings.butterfly_count());
  // The loop never asks a bus for more frames than it can take (papilio check shows the rates); the
  // config passed this check, --period-ms may not.
  try {
    check_loop_rate(settings);
  } catch (const ConfigError& e) {
    spdlog::error("papilio run: {}", e.what());
    return 2;
  }
  control::Sculpture sculpture = world.sculpture(model);
  if (flock) {
    sculpture.flight = nullptr;
    sculpture.flock = flock.get();
    sculpture.pool = pool.get();
  }
  if (direct_joints) sculpture.joint_source = &*direct_joints;
  // A node's ticks phase-locked to its conductor's frames (show::PhaseLock).
  if (direct_joints) sculpture.clock = &direct_joints->phase_locked(*sculpture.clock, settings.period_s());
  control::ControlLoop loop(std::move(sculpture), settings.safety, settings.limiter);

  std::string trace_path = opt.trace_path.empty() ? settings.trace.path : opt.trace_path;
  if (trace_path.empty() && !opt.plot_path.empty()) {
    const auto dot = opt.plot_path.rfind('.');
    trace_path = (dot == std::string::npos ? opt.plot_path : opt.plot_path.substr(0, dot)) + ".csv";
  }
  if (opt.latency_test) trace_path.clear();
  if (!trace_path.empty() && !opt.plot_path.empty()) {
    std::error_code ec;
    if (std::filesystem::weakly_canonical(trace_path, ec) == std::filesystem::weakly_canonical(opt.plot_path, ec)) {
      spdlog::error("papilio run: --plot {} is the trace's own file: the picture would replace the trace. Fix: give "
                    "the plot a name of its own, e.g. --plot flight.svg",
                    opt.plot_path);
      return 2;
    }
  }
  std::unique_ptr<TraceWriter> trace;
  try {
    std::vector<std::string> butterflies;
    for (const ButterflySettings& b : settings.butterflies) butterflies.push_back(b.name);
    // In real time a disk that falls behind costs trace rows, counted; in lockstep it costs time.
    if (!trace_path.empty())
      trace = std::make_unique<TraceWriter>(trace_path, TraceLayout::of(settings.joints, butterflies),
                                            opt.fast ? TraceWriter::WhenBehind::wait : TraceWriter::WhenBehind::drop,
                                            direct_joints || sacn_sender);
  } catch (const std::exception& e) {
    spdlog::error("papilio run: {}", e.what());
    return 1;
  }

  const flight::FlightParams& fp = settings.flight;
  const auto speed = opt.speed ? opt.speed : settings.manual_speed;
  const std::string flying = flock ? fmt::format("a flock of {} butterflies on {} thread{}", flock->size(),
                                                 settings.flock_threads, settings.flock_threads == 1 ? "" : "s")
                                   : fmt::format("{}, {} wing triangles", flight::species_info(fp.species).name,
                                                 model.wings().triangle_count());
  std::printf("papilio run: %s, seed %llu, %zu joints on %zu bus%s, %g Hz loop, %s%s\n", flying.c_str(),
              static_cast<unsigned long long>(fp.seed), settings.joints.size(), settings.buses.size(),
              settings.buses.size() == 1 ? "" : "es", 1.0 / settings.period_s(),
              opt.fast ? "lockstep (--fast)" : "real time",
              speed ? fmt::format(", manual speed {:g}", *speed).c_str() : "");
  if (!world.gpio().banner().empty()) std::printf("  gpio       %s\n", world.gpio().banner().c_str());
  if (show_receiver) std::printf("  show       listening: %s\n", show_receiver->banner().c_str());
  if (direct_joints) std::printf("  show       the joints follow the direct personality\n");
  if (sacn_sender) std::printf("  show       %s\n", sacn_sender->banner().c_str());
  // The live panel (docs/panel.md): bound here, before the loop, so a port that cannot be had stops
  // the run with the reason; nothing listens without [panel].
  std::unique_ptr<panel::PanelServer> panel_server;
  if (settings.panel.enabled) {
    try {
      panel_server =
          std::make_unique<panel::PanelServer>(settings.panel, panel_model(settings, model, opt.fast),
                                               panel_controls(settings, speed, opt.tempo.value_or(settings.tempo)));
    } catch (const std::exception& e) {
      spdlog::error("papilio run: {}: {}", settings.file, e.what());
      return 1;
    }
    std::printf("  panel      %s%s\n", panel_server->url().c_str(),
                settings.panel.token.empty() ? "" : fmt::format(" (token from {})", settings.panel.token_file).c_str());
  }
  std::fflush(stdout);

  std::string error;
  if (!loop.start(error)) {
    spdlog::error("papilio run: {}", error);
    return 1;
  }
  if (!opt.fast) ask_for_realtime(settings.loop);
  Telemetry telemetry(settings, trace.get(), opt.fast, opt.status && !opt.latency_test);
  // Under systemd: READY=1, the watchdog petted while the loop ticks, the status file.
  SystemdNotifier notifier;
  ServiceMonitor service(loop, settings, notifier, service_status_path());
  telemetry.set_hook(&service);
  if (sacn_sender) service.set_sender(sacn_sender.get());  // the conductor's counters in the status file
  // A reader that went away (`papilio run | head`): the run parks and ends, with its trace whole.
  telemetry.set_on_output_lost([&loop] { loop.request_stop(); });
  RunDriver driver(loop, world, settings, opt.events,
                   opt.latency_test ? opt.duration_s.value_or(10.0) : opt.duration_s);
  // The visitors at [[gpio.trigger]], each reaching the butterflies it addresses.
  std::optional<TriggerDriver> trigger_driver;
  if (flock) trigger_driver.emplace(world.gpio(), *flock, settings, speed);
  else trigger_driver.emplace(world.gpio(), model, settings, speed);
  TriggerDriver& triggers = *trigger_driver;
  // The show's cues steer the same behaviour the triggers do (docs/show-control.md).
  std::optional<ShowDriver> show_driver;
  if (show_receiver) {
    show_driver.emplace(*show_receiver, loop, triggers.visitors(), settings, speed, opt.tempo.value_or(settings.tempo));
    service.set_show(&show_driver->last());
  }
  // The panel's speed, tempo, cues and e-stop go through a ShowDriver of their own, as a console's
  // do; "auto" drive is the model's own speed. The panel's status and gains go by PanelLink.
  std::optional<panel::PanelLink> panel_link;
  std::optional<ShowDriver> panel_driver;
  if (panel_server) {
    panel_link.emplace(*panel_server, loop);
    panel_driver.emplace([&panel_link](show::ShowSnapshot& out) { return panel_link->take(out); }, loop,
                         triggers.visitors(), settings, std::nullopt, opt.tempo.value_or(settings.tempo));
    telemetry.set_on_sample([&panel_server](const control::TickSample& s) { panel_server->on_sample(s); });
  }
  // In this order after each tick: the events and the duration, the triggers, the show, the panel,
  // the joints over the network (a node's frame times, a conductor's frame out), the service,
  // telemetry.
  control::TickObservers observers{&driver,
                                   &triggers,
                                   show_driver ? &*show_driver : nullptr,
                                   panel_link ? &*panel_link : nullptr,
                                   panel_driver ? &*panel_driver : nullptr,
                                   direct_joints ? &*direct_joints : nullptr,
                                   conductor ? &*conductor : nullptr,
                                   &service,
                                   &telemetry};
  telemetry.start();
  if (show_receiver) show_receiver->start();
  if (sacn_sender) sacn_sender->start();
  // SIGINT, SIGTERM and SIGHUP (the terminal went away) park the sculpture, SIGUSR1 latches the
  // e-stop, SIGUSR2 is the reset. SIGPIPE is ignored: a write to a closed pipe fails instead, and
  // telemetry stops the run for it.
  std::signal(SIGPIPE, SIG_IGN);
  std::optional<SignalRoute<control::ControlLoop>> signals;
  signals.emplace(loop, std::initializer_list<int>{SIGHUP});
  service.ready();
  const auto wall_start = std::chrono::steady_clock::now();
  loop.run(-1, &observers);
  signals.reset();
  if (show_receiver) show_receiver->stop();
  if (direct_joints) direct_joints->finish();
  if (sacn_sender) sacn_sender->stop();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  telemetry.finish();
  if (panel_server) panel_server->stop();
  service.finish();
  if (telemetry.output_lost())
    spdlog::warn("papilio run: standard output was closed (its reader went away): the sculpture was parked and the "
                 "run ended at t = {:.2f} s",
                 loop.sample().t_s);

  int code = 0;
  if (trace) {
    try {
      trace->close();
    } catch (const std::exception& e) {
      spdlog::error("papilio run: {}", e.what());
      code = 1;
    }
  }
  if (opt.latency_test) {
    const auto& l = loop.lateness();
    std::printf("latency test: %llu wake-ups at %g Hz over %.1f s; lateness p50 %s µs, p99 %s µs, p99.9 %s µs, max %s "
                "µs; %lld overruns\n",
                static_cast<unsigned long long>(l.count()), 1.0 / settings.period_s(), wall_s,
                us(l.percentile(0.5)).c_str(), us(l.percentile(0.99)).c_str(), us(l.percentile(0.999)).c_str(),
                us(l.max()).c_str(), static_cast<long long>(loop.overruns()));
    return code;
  }
  // The last tick's frame may still be on its way: let every bus finish it, so the summary's
  // counts are the ones each bus reports when it closes.
  if (!opt.fast) settle_buses(world);
  print_summary(settings, loop, telemetry, wall_s, trace.get(), world, opt.fast);
  if (flock)
    std::printf("  flock      %d butterflies, %d flying at the end; closest pair %.3f m now (never under %g m: %llu "
                "butterfly-steps held at it), %llu speed cuts\n",
                flock->size(), loop.sample().flying, flock->closest_pair_m(), settings.flocking.min_separation_m,
                static_cast<unsigned long long>(flock->contacts()),
                static_cast<unsigned long long>(flock->speed_cuts()));
  if (trace && code == 0) print_motion_summary(settings, settings.file, trace->path());
  if (show_driver) print_show_summary(*show_driver, settings.period_s());
  print_network_summary(direct_joints ? &*direct_joints : nullptr, sacn_sender.get(), settings.period_s());
  if (panel_server) {
    const panel::PanelCounters k = panel_server->counters();
    std::printf("  panel      %llu connections, %llu refused, %llu dropped for not reading; %ld changes taken, %ld "
                "software e-stops, %ld gains held to their bounds\n",
                static_cast<unsigned long long>(k.connections), static_cast<unsigned long long>(k.refused_connections),
                static_cast<unsigned long long>(k.dropped_clients), panel_link->taken(), panel_driver->estops(),
                panel_link->gains_held());
  }

  const control::StopReason why = loop.supervisor().reason();
  if (why == control::StopReason::bus_lost) {
    spdlog::error("papilio run: {}", bus_stop_message(settings, loop, world));
    code = 1;
  } else if (why == control::StopReason::tracking_lost) {
    const control::TrackingLoss& loss = loop.tracking_loss();
    const std::string joint =
        settings.joints.empty() ? "?" : settings.joints[static_cast<std::size_t>(std::max(0, loss.joint))].name;
    const std::string what =
        loss.not_following
            ? fmt::format("its feedback moved over {:.1f}° while its command moved over {:.1f}° in the last {:g} s "
                          "(under [safety] following_ratio = {:g} of it)",
                          loss.feedback_range_deg, loss.command_range_deg, settings.safety.tracking_timeout_s,
                          settings.safety.following_ratio)
            : fmt::format("it was on average {:.1f}° from its command over {:g} s (more than [safety] "
                          "tracking_error_deg = {:g}°)",
                          loss.error_deg, settings.safety.tracking_timeout_s, settings.safety.tracking_error_deg);
    spdlog::error("papilio run: controlled stop: joint \"{}\" stopped following its command: {}: a stalled or "
                  "unplugged servo, or frozen feedback. The sculpture was parked. Fix: check that servo and its "
                  "linkage, then run again",
                  joint, what);
    code = 1;
  } else if (why == control::StopReason::loop_stalled || why == control::StopReason::overruns) {
    spdlog::error("papilio run: controlled stop: the control loop {}. The sculpture was parked. Fix: lower the load on "
                  "the board, or raise [loop] period_s",
                  why == control::StopReason::loop_stalled ? "stalled" : "overran its period repeatedly");
    code = 1;
  }
  if (code == 0 && !opt.plot_path.empty() && trace) {
    try {
      PlotOptions po;
      po.title = fmt::format("papilio: {} flight, {:.0f} s", flight::species_info(fp.species).name, loop.sample().t_s);
      set_plot_guide(po, fp.path);
      plot_trace(trace_path, opt.plot_path, po);
      std::printf("  plot       %s\n", opt.plot_path.c_str());
    } catch (const std::exception& e) {
      spdlog::error("papilio run: {}", e.what());
      code = 1;
    }
  }
  std::fflush(stdout);
  return code;
}

}  // namespace papilio::app
