#include "papilio/app/run/telemetry.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

namespace papilio::app {

namespace {
constexpr std::size_t kQueueSamples = 2048;  // 20 s of ticks at 100 Hz
// The flock's views beside them: as many ticks' worth, up to about 12 MB (a large flock's queue
// then holds fewer ticks; in real time a sample that does not fit is dropped, and counted).
constexpr std::size_t kMostFlockViews = std::size_t{12} << 20 >> 8;  // ~200 B a view
}  // namespace

Telemetry::Telemetry(const Settings& settings, TraceWriter* trace, bool lockstep, bool status)
    : settings_(settings),
      trace_(trace),
      lockstep_(lockstep),
      status_(status),
      tty_(isatty(STDOUT_FILENO) == 1),
      queue_(kQueueSamples),
      flock_queue_(std::min(kQueueSamples * static_cast<std::size_t>(settings.butterfly_count()),
                            std::max(kMostFlockViews, static_cast<std::size_t>(settings.butterfly_count())))),
      views_(static_cast<std::size_t>(settings.butterfly_count())) {
  stats_.arrivals.assign(static_cast<std::size_t>(flight::stop_count(settings.flight.path)), 0);
  if (settings.flight.path.mode == flight::TargetMode::path) path_.emplace(settings.flight.path.spline);
  stats_.err_sq_sum.assign(settings.joints.size(), 0.0);
  stats_.err_max.assign(settings.joints.size(), 0.0);
  stats_.err_count.assign(settings.joints.size(), 0);
  for (const auto& b : settings.buses) bus_names_.push_back(b.name);
}

Telemetry::~Telemetry() { finish(); }

void Telemetry::start() {
  thread_ = std::thread([this] { thread_main(); });
}

void Telemetry::finish() {
  if (!thread_.joinable()) return;
  done_.store(true);
  thread_.join();
}

void Telemetry::on_tick(const control::TickSample& s) {
  const auto n = static_cast<std::size_t>(s.flock ? s.butterflies : 0);
  while (!(flock_queue_.has_room(n) && queue_.has_room(1))) {
    if (!lockstep_) {
      ++dropped_;  // real time: the loop never waits for telemetry
      return;
    }
    std::this_thread::yield();
  }
  for (std::size_t b = 0; b < n; ++b) flock_queue_.try_push(s.flock[b]);
  queue_.try_push(s);
}

bool Telemetry::pop(control::TickSample& s) {
  if (!queue_.try_pop(s)) return false;
  const auto n = static_cast<std::size_t>(s.flock ? s.butterflies : 0);
  if (views_.size() < n) views_.resize(n);  // a sample of more butterflies than the config's: only in tests
  for (std::size_t b = 0; b < n; ++b) flock_queue_.try_pop(views_[b]);
  if (s.flock) s.flock = views_.data();
  return true;
}

std::vector<SafetyNotice> safety_notices(const control::TickSample& before, const control::TickSample& now,
                                         const std::vector<std::string>& bus_names) {
  std::vector<SafetyNotice> out;
  if (const std::uint32_t began = now.rejoining_buses & ~before.rejoining_buses; began != 0)
    for (std::size_t b = 0; b < 32; ++b)
      if (began & (1U << b))
        out.push_back({true, fmt::format("papilio run: bus \"{}\" lost its outputs while it was away (its board's "
                                         "watchdog, or a reconnect) at t = {:.2f} s: its joints home again from "
                                         "where they are, then rejoin the flight",
                                         b < bus_names.size() ? bus_names[b] : std::to_string(b), now.t_s)});
  // The e-stop's promise is that power is cut on the tick it latches; the notice says so only when
  // the sample shows it, and a sample in e-stop with power on is an error of its own.
  if (now.estops > before.estops && !now.power) {
    const int n = now.estops - before.estops;
    out.push_back(
        {true, fmt::format("papilio run: e-stop{} at t = {:.2f} s: servo power cut. The sculpture stays still until "
                           "the e-stop is released and a reset is given ([gpio.reset], or SIGUSR2)",
                           n > 1 ? fmt::format(" ({} times)", n) : "", now.t_s)});
  }
  if (now.state == control::SafetyState::estop && now.power &&
      !(before.state == control::SafetyState::estop && before.power))
    out.push_back({true,
                   fmt::format("papilio run: e-stop at t = {:.2f} s, but servo power is still on. Fix: switch the "
                               "sculpture's supply off by hand, and report this as a bug",
                               now.t_s)});
  if (now.refused_resets > before.refused_resets)
    out.push_back({true,
                   fmt::format("papilio run: reset refused at t = {:.2f} s: the e-stop is still pressed. Fix: release "
                               "it, then give the reset again",
                               now.t_s)});
  if (before.state == control::SafetyState::estop && now.state != control::SafetyState::estop)
    out.push_back({false, fmt::format("papilio run: e-stop reset at t = {:.2f} s: {}", now.t_s,
                                      now.power ? fmt::format("servo power on, {}", control::to_string(now.state))
                                                : std::string(control::to_string(now.state)))});
  return out;
}

void Telemetry::consume(const control::TickSample& s) {
  if (on_sample_) on_sample_(s);
  for (const SafetyNotice& n : safety_notices(last_seen_, s, bus_names_)) {
    if (n.warning) spdlog::warn("{}", n.text);
    else spdlog::info("{}", n.text);
  }
  last_seen_ = s;
  RunStats& st = stats_;
  if (trace_ && traced_ticks_++ % settings_.trace.every_ticks == 0) {
    trace_->write(s);
    if (trace_->dropped_rows() > 0 && !warned_trace_behind_) {
      warned_trace_behind_ = true;
      spdlog::warn("papilio run: warning: the trace {} has fallen behind (its disk or reader is slow): rows are being "
                   "dropped from t = {:.2f} s, and counted in the summary; the flight goes on",
                   trace_->path(), s.t_s);
    }
  }
  ++st.samples;
  const double z = s.position.z();
  st.z_min = std::min(st.z_min, z);
  st.z_max = std::max(st.z_max, z);
  if (z < settings_.altitude_band_m[0] || z > settings_.altitude_band_m[1]) ++st.outside_band;
  if (s.keypoint != st.last_keypoint && st.last_keypoint < static_cast<int>(st.arrivals.size()))
    ++st.arrivals[static_cast<std::size_t>(st.last_keypoint)];
  // Until an open path is finished: hovering at its end afterwards is no following.
  if (path_ && st.path_finished_s < 0.0) {
    const double d = path_->closest(s.position).distance;
    st.path_dist_sq_sum += d * d;
    st.path_dist_max = std::max(st.path_dist_max, d);
    ++st.path_samples;
    if (path_->loop() && s.keypoint < st.last_keypoint) ++st.path_laps;
    if (!path_->loop() && s.keypoint == path_->anchors() - 1 && st.path_finished_s < 0.0) st.path_finished_s = s.t_s;
  }
  st.last_keypoint = s.keypoint;
  if (st.have_last) st.distance += (s.position - st.last_pos).norm();
  st.last_pos = s.position;
  st.have_last = true;
  if (s.state != control::SafetyState::running) return;
  ++st.running_samples;
  const double v = s.velocity.norm();
  st.speed_sum += v;
  st.speed_max = std::max(st.speed_max, v);
  st.flap_sum += s.flap_hz;
  st.stroke_sum += s.flap_pp_deg;
  st.amp_scale_min = std::min(st.amp_scale_min, s.amp_scale);
  st.tempo_scale_min = std::min(st.tempo_scale_min, s.tempo_scale);
  st.amp_scale_sum += s.amp_scale;
  st.tempo_scale_sum += s.tempo_scale;
  for (int j = 0; j < s.joints; ++j) {
    const double fb = s.fb_deg[static_cast<std::size_t>(j)];
    if (!std::isfinite(fb)) continue;
    const double e = std::abs(s.cmd_deg[static_cast<std::size_t>(j)] - fb);
    st.err_sq_sum[static_cast<std::size_t>(j)] += e * e;
    st.err_max[static_cast<std::size_t>(j)] = std::max(st.err_max[static_cast<std::size_t>(j)], e);
    ++st.err_count[static_cast<std::size_t>(j)];
  }
}

std::string status_line(const control::TickSample& s, const Settings& settings, const RunStats& st) {
  double err = 0.0;
  int worst = -1;
  for (int j = 0; j < s.joints; ++j)
    if (std::isfinite(s.fb_deg[static_cast<std::size_t>(j)])) {
      const double e = std::abs(s.cmd_deg[static_cast<std::size_t>(j)] - s.fb_deg[static_cast<std::size_t>(j)]);
      if (worst < 0 || e > err) {
        err = e;
        worst = j;
      }
    }
  (void)st;
  if (!settings.butterflies.empty()) {
    // A flock: how many fly, the joint furthest from its command, the bus in the worst health.
    std::string line = fmt::format("t {:7.2f} s  {:<8} flock {}/{} flying", s.t_s, control::to_string(s.state),
                                   s.flying, s.butterflies);
    if (worst >= 0)
      line += fmt::format("  worst joint {} {:.1f}°", settings.joints[static_cast<std::size_t>(worst)].name, err);
    if (s.worst_bus >= 0 && static_cast<std::size_t>(s.worst_bus) < settings.buses.size()) {
      const bool out = s.worst_bus < 32 && (s.buses_out & (1U << s.worst_bus)) != 0;
      line += fmt::format("  worst bus {} {} fault{}{}", settings.buses[static_cast<std::size_t>(s.worst_bus)].name,
                          s.worst_bus_faults, s.worst_bus_faults == 1 ? "" : "s", out ? ", OUT" : "");
    } else {
      line += "  buses ok";
    }
    return line + fmt::format("  servos: tempo x{:.2f} amp x{:.2f}", s.tempo_scale, s.amp_scale);
  }
  std::string line = fmt::format(
      "t {:7.2f} s  {:<8} pos ({:5.2f}, {:5.2f}, {:4.2f}) m  {:4.2f} m/s  keypoint {}/{}  flap {:4.1f} Hz {:5.1f}°",
      s.t_s, control::to_string(s.state), s.position.x(), s.position.y(), s.position.z(), s.velocity.norm(),
      s.keypoint + 1, flight::stop_count(settings.flight.path), s.flap_hz, s.flap_pp_deg);
  if (s.joints > 0)
    line += fmt::format("  servos: tempo x{:.2f} amp x{:.2f} err {:4.1f}°", s.tempo_scale, s.amp_scale, err);
  return line;
}

void Telemetry::thread_main() {
  using clock = std::chrono::steady_clock;
  const double every = tty_ ? settings_.loop.status_interval_s : std::max(1.0, settings_.loop.status_interval_s);
  auto next_status = clock::now();
  control::TickSample s;
  bool have = false;
  for (;;) {
    bool got = false;
    while (pop(s)) {
      consume(s);
      got = have = true;
    }
    if (hook_) hook_->on_poll();
    if (status_ && have && clock::now() >= next_status && !output_lost_.load()) {
      print_status(tty_ ? "\r%s\033[K" : "%s\n", status_line(s, settings_, stats_));
      next_status = clock::now() + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(every));
    }
    if (!got) {
      if (done_.load()) {
        while (pop(s)) consume(s);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  if (status_ && have && !output_lost_.load())
    print_status(tty_ ? "\r%s\033[K\n" : "%s\n", status_line(s, settings_, stats_));
}

bool Telemetry::print_status(const char* format, const std::string& line) {
  std::printf(format, line.c_str());
  if (std::fflush(stdout) == 0 && !std::ferror(stdout)) return true;
  if (!output_lost_.exchange(true) && on_output_lost_) on_output_lost_();
  return false;
}

}  // namespace papilio::app
