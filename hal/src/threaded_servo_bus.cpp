#include "papilio/hal/threaded_servo_bus.hpp"

#include <fmt/format.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "papilio/hal/clock.hpp"

namespace papilio::hal {

namespace {

std::int64_t seconds_to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

ThreadedServoBus::ThreadedServoBus(const Settings& settings)
    : settings_(settings),
      reconnect_min_ns_(seconds_to_ns(settings.reconnect_min_s)),
      reconnect_max_ns_(seconds_to_ns(settings.reconnect_max_s)) {
  failures_.set_stuck_after(settings.stuck_after_ns);
}

// Nothing to do here: the derived destructor's close() joined the thread while the derived members
// it uses still lived. (worker_'s own destructor joins too, but by then those members are gone.)
ThreadedServoBus::~ThreadedServoBus() = default;

spdlog::logger& ThreadedServoBus::log() {
  static const std::shared_ptr<spdlog::logger> logger = [] {
    auto l = std::make_shared<spdlog::logger>("bus", std::make_shared<spdlog::sinks::stderr_sink_mt>());
    l->set_pattern("papilio: %v");
    l->set_level(spdlog::level::info);
    return l;
  }();
  return *logger;
}

Status ThreadedServoBus::open() {
  if (worker_.running()) return Status::ok;
  open_error_.clear();
  const Status st = open_device();
  if (st != Status::ok) return st;
  feedback_.take(last_feedback_);  // the reading open_device() published, if any
  failures_.reset();
  wire_.reset();
  window_ = DeliveryWindow{};
  worker_.start([this] { run(); });
  return Status::ok;
}

void ThreadedServoBus::close() {
  const bool was_open = worker_.running();
  worker_.stop();
  if (was_open) log().info("{}", stats_line());
  disconnect();
}

Status ThreadedServoBus::set_enabled(bool enabled) { return worker_.set_enabled(enabled); }

Status ThreadedServoBus::write(const ServoFrame& frame) {
  const Status st = worker_.write(frame);
  if (st == Status::ok) counters_.frames_written.fetch_add(1, std::memory_order_relaxed);
  return st;
}

void ThreadedServoBus::watch_rate(double warn_fraction, double window_s) {
  rate_warn_fraction_.store(std::max(0.0, warn_fraction), std::memory_order_relaxed);
  rate_window_s_.store(std::max(1e-3, window_s), std::memory_order_relaxed);
}

Status ThreadedServoBus::read(ServoFeedback& feedback) {
  if (!worker_.running()) return Status::not_open;
  if (!settings_.has_feedback) return Status::unsupported;
  feedback_.take(last_feedback_);
  feedback = last_feedback_.fb;
  feedback.age_ns = monotonic_ns() - last_feedback_.stamp_ns;
  return Status::ok;
}

BusHealth ThreadedServoBus::health() const {
  BusHealth h;
  h.frames_ok = counters_.frames_ok.load(std::memory_order_relaxed);
  h.frames_written = counters_.frames_written.load(std::memory_order_relaxed);
  health_counters(h);
  h.reconnects = counters_.reconnects.load(std::memory_order_relaxed);
  h.outputs_lost += h.reconnects;  // a reopened device starts with its outputs off
  h.dropped_frames = counters_.dropped_frames.load(std::memory_order_relaxed);
  failures_.report(h, monotonic_ns());
  return h;
}

std::string ThreadedServoBus::stats_line() const {
  return fmt::format("bus \"{}\" ({}): {}", settings_.bus_name, name(), stats_text());
}

void ThreadedServoBus::open_failed(const std::string& why) { open_error_ = why; }

std::string ThreadedServoBus::reconnected_text() const {
  return fmt::format("reconnected to {}{}", name(),
                     failed_connects_
                         ? fmt::format(" after {} failed attempt{}", failed_connects_, failed_connects_ == 1 ? "" : "s")
                         : std::string());
}

void ThreadedServoBus::log_limited_slot(std::size_t kind, const std::string& message) {
  if (const auto line = warnings_.admit(static_cast<WarningSlot>(kind), monotonic_ns(), message))
    log().warn("bus \"{}\": {}", settings_.bus_name, *line);
}

void ThreadedServoBus::note_failure() { failures_.note_failure(monotonic_ns()); }

void ThreadedServoBus::note_success(bool frame_sent) {
  failures_.note_success();
  if (frame_sent) counters_.frames_ok.fetch_add(1, std::memory_order_relaxed);
}

void ThreadedServoBus::link_lost() { next_connect_ns_ = monotonic_ns(); }

void ThreadedServoBus::reconnect_failed(const std::string&, std::int64_t) {}

std::string ThreadedServoBus::slow_delivery_fix() const {
  return "find what slows the device down (its cable, its load, its settings), or raise [loop] period_s";
}

void ThreadedServoBus::watch_delivery() {
  const double fraction = rate_warn_fraction_.load(std::memory_order_relaxed);
  const std::int64_t now = monotonic_ns();
  DeliveryWindow w;
  w.start_ns = now;
  w.written = counters_.frames_written.load(std::memory_order_relaxed);
  w.delivered = counters_.frames_ok.load(std::memory_order_relaxed);
  w.dropped = counters_.dropped_frames.load(std::memory_order_relaxed);
  w.failures = failures_.total_failures();
  if (fraction <= 0.0 || window_.start_ns == 0) {
    window_ = w;
    return;
  }
  const double span_s = static_cast<double>(now - window_.start_ns) * 1e-9;
  if (span_s < rate_window_s_.load(std::memory_order_relaxed)) return;
  const std::uint64_t written = w.written - window_.written;
  const std::uint64_t delivered = w.delivered - window_.delivered;
  const std::uint64_t dropped = w.dropped - window_.dropped;
  const bool failed = w.failures != window_.failures;  // those have warnings of their own
  window_ = w;
  constexpr std::uint64_t kFewest = 10;  // a window of fewer frames says nothing about a rate
  if (failed || written < kFewest || static_cast<double>(delivered) >= fraction * static_cast<double>(written)) return;
  log_limited_slot(kDeliverySlot,
                   fmt::format("warning: delivered {:.1f} frames/s of the {:.1f} the loop sent over the last {:.1f} s "
                               "({} of {} replaced by a newer one before they were sent): the servos get the motion "
                               "in coarse steps. Fix: {}",
                               static_cast<double>(delivered) / span_s, static_cast<double>(written) / span_s, span_s,
                               dropped, written, slow_delivery_fix()));
}

void ThreadedServoBus::finish(ServoFrame&, bool cut_off) {
  if (cut_off) counters_.dropped_frames.fetch_add(1, std::memory_order_relaxed);  // taken, never sent
}

bool ThreadedServoBus::reconnect() {
  std::string error;
  failures_.request_started(monotonic_ns());
  const bool ok = connect(error);
  failures_.request_done();
  if (ok) {
    counters_.reconnects.fetch_add(1, std::memory_order_relaxed);
    reconnected();
    failed_connects_ = 0;
    backoff_ns_ = 0;
    return true;
  }
  ++failed_connects_;
  backoff_ns_ = backoff_ns_ == 0 ? reconnect_min_ns_ : std::min(2 * backoff_ns_, reconnect_max_ns_);
  next_connect_ns_ = monotonic_ns() + backoff_ns_;
  reconnect_failed(error, backoff_ns_);
  return false;
}

void ThreadedServoBus::run() {
  ServoFrame frame{};
  bool cut_off = false;
  for (;;) {
    const auto turn = worker_.next(frame);
    if (!turn) break;
    const auto [seen, fresh, want] = *turn;
    if (!has_work(fresh, want)) {
      worker_.wait(seen);
      continue;
    }
    if (!link_up()) {
      worker_.sleep_until(next_connect_ns_);  // the back-off; close() cuts it short
      if (worker_.stopping()) {
        cut_off = fresh;
        break;
      }
      if (!reconnect()) {
        if (fresh) counters_.dropped_frames.fetch_add(1, std::memory_order_relaxed);  // taken, never sent
        watch_delivery();
        continue;
      }
    }
    // The wire time (WIRE TIMES, in the header): the start of the cycle, noted once it delivered.
    const std::uint64_t delivered = counters_.frames_ok.load(std::memory_order_relaxed);
    const std::int64_t started = monotonic_ns();
    const bool again = cycle(frame, fresh, want);
    if (fresh && counters_.frames_ok.load(std::memory_order_relaxed) != delivered) wire_.note(frame.tick, started);
    watch_delivery();
    if (!again) worker_.wait(seen);
  }
  finish(frame, cut_off);
}

}  // namespace papilio::hal
