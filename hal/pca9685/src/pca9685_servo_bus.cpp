#include "papilio/hal/pca9685/pca9685_servo_bus.hpp"

#include <fmt/format.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "papilio/hal/clock.hpp"

namespace papilio::hal::pca9685 {

namespace {

constexpr std::int64_t kLogEveryNs = 2000000000LL;      // reconnect attempts: one line per 2 s at most
constexpr std::int64_t kStuckAfterNs = 1000000000LL;    // a transaction this long is a hung adapter

std::int64_t ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

spdlog::logger& log() {
  static const std::shared_ptr<spdlog::logger> logger = [] {
    auto l = std::make_shared<spdlog::logger>("pca9685", std::make_shared<spdlog::sinks::stderr_sink_mt>());
    l->set_pattern("papilio: %v");
    l->set_level(spdlog::level::info);
    return l;
  }();
  return *logger;
}

}  // namespace

Pca9685ServoBus::Pca9685ServoBus(BusConfig config, std::unique_ptr<I2cTransport> transport)
    : config_(std::move(config)), transport_(transport ? std::move(transport) : make_transport(config_)) {
  prescale_ = config_.prescale();
  failures_.set_stuck_after(kStuckAfterNs);
}

Pca9685ServoBus::~Pca9685ServoBus() { close(); }

std::string Pca9685ServoBus::name() const { return describe(config_); }

bool Pca9685ServoBus::connect(std::string& error) {
  I2cResult r = transport_->open();
  if (r != I2cResult::ok) {
    error = transport_->last_error();
    return false;
  }
  const std::uint8_t a = config_.address;
  // Outputs off first, so a chip that kept running from an earlier program stops (an orderly
  // shutdown, 7.3.1.1) and the sleep below does not arm a restart of stale pulses.
  const auto off = all_off();
  r = transport_->write(a, off);
  for (const InitWrite& w : init_sequence(prescale_)) {
    if (r != I2cResult::ok) break;
    r = transport_->write(a, w.bytes);
    if (w.wait_s > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(w.wait_s));
  }
  std::array<std::uint8_t, 1> readback{};
  const std::array<std::uint8_t, 1> reg{kPreScale};
  if (r == I2cResult::ok) r = transport_->write_read(a, reg, readback);
  if (r != I2cResult::ok) {
    error = transport_->last_error();
    transport_->close();
    return false;
  }
  if (readback[0] != prescale_) {
    error = fmt::format("the device at 0x{:02X} on {} does not act like a PCA9685 (PRE_SCALE reads 0x{:02X} after "
                        "writing 0x{:02X}). Fix: check the address in the [[bus]]",
                        a, transport_->describe(), readback[0], prescale_);
    transport_->close();
    return false;
  }
  link_up_ = true;
  return true;
}

Status Pca9685ServoBus::open() {
  if (worker_.running()) return Status::ok;
  open_error_.clear();
  std::string error;
  if (!connect(error)) {
    open_error_ = fmt::format("{}: {}", name(), error);
    log().error("bus \"{}\": {}", config_.name, open_error_);
    return Status::io_error;
  }
  log().info("bus \"{}\": {} ready: prescale {} ({:.2f} Hz), {:.2f} µs per count", config_.name,
             transport_->describe(), prescale_, config_.actual_pwm_hz(), count_us(config_.oscillator_hz, prescale_));
  failures_.reset();
  worker_.start([this] { thread_main(); });
  return Status::ok;
}

void Pca9685ServoBus::close() {
  const bool was_open = worker_.running();
  worker_.stop();
  if (link_up_) {
    // Nobody commands the servos from now on: no pulses (the PCA9685 has no watchdog of its own).
    const auto off = all_off();
    transport_->write(config_.address, off);
  }
  link_up_ = false;
  if (transport_) transport_->close();
  if (was_open) log().info("{}", stats_line());
}

Status Pca9685ServoBus::set_enabled(bool enabled) {
  return worker_.set_enabled(enabled);
}

Status Pca9685ServoBus::write(const ServoFrame& frame) {
  return worker_.write(frame);
}

Status Pca9685ServoBus::read(ServoFeedback&) { return worker_.running() ? Status::unsupported : Status::not_open; }

ServoCapabilities Pca9685ServoBus::capabilities() const {
  ServoCapabilities c;
  c.channels = config_.channels;
  c.pulse_resolution_us = count_us(config_.oscillator_hz, prescale_);
  c.max_update_hz = max_update_hz(config_);
  c.has_feedback = false;
  c.has_watchdog = false;
  return c;
}

BusHealth Pca9685ServoBus::health() const {
  BusHealth h;
  h.frames_ok = stats_.frames_ok.load(std::memory_order_relaxed);
  h.timeouts = stats_.timeouts.load(std::memory_order_relaxed);
  h.io_errors = stats_.io_errors.load(std::memory_order_relaxed) + stats_.gone.load(std::memory_order_relaxed);
  h.protocol_errors = stats_.nacks.load(std::memory_order_relaxed) + stats_.busy.load(std::memory_order_relaxed);
  h.reconnects = stats_.reconnects.load(std::memory_order_relaxed);
  h.dropped_frames = stats_.dropped_frames.load(std::memory_order_relaxed);
  failures_.report(h, monotonic_ns());
  return h;
}

Pca9685Stats Pca9685ServoBus::stats() const {
  Pca9685Stats s;
  s.frames_ok = stats_.frames_ok.load();
  s.nacks = stats_.nacks.load();
  s.timeouts = stats_.timeouts.load();
  s.busy = stats_.busy.load();
  s.io_errors = stats_.io_errors.load();
  s.gone = stats_.gone.load();
  s.reconnects = stats_.reconnects.load();
  s.dropped_frames = stats_.dropped_frames.load();
  std::lock_guard<std::mutex> lock(transport_stats_mutex_);
  s.transport = transport_stats_;
  return s;
}

std::string Pca9685ServoBus::stats_line() const {
  const Pca9685Stats s = stats();
  return fmt::format(
      "bus \"{}\" ({}): {} frames ok; NACKs {}, timeouts {}, busy {}, io errors {}, unplugged {}, reconnects {}, "
      "dropped frames {}; {} I2C transactions, {} retries, {} reports, {} status polls, {} busy replies, {} cancels",
      config_.name, name(), s.frames_ok, s.nacks, s.timeouts, s.busy, s.io_errors, s.gone, s.reconnects,
      s.dropped_frames, s.transport.transactions, s.transport.retries, s.transport.reports, s.transport.status_polls,
      s.transport.busy_replies, s.transport.cancels);
}

void Pca9685ServoBus::note_failure() {
  failures_.note_failure(monotonic_ns());
}

void Pca9685ServoBus::count(I2cResult r) {
  switch (r) {
    case I2cResult::ok: return;
    case I2cResult::nack: stats_.nacks.fetch_add(1, std::memory_order_relaxed); break;
    case I2cResult::timeout: stats_.timeouts.fetch_add(1, std::memory_order_relaxed); break;
    case I2cResult::busy: stats_.busy.fetch_add(1, std::memory_order_relaxed); break;
    case I2cResult::gone: stats_.gone.fetch_add(1, std::memory_order_relaxed); break;
    case I2cResult::io_error: stats_.io_errors.fetch_add(1, std::memory_order_relaxed); break;
  }
  note_failure();
}

bool Pca9685ServoBus::send(const ServoFrame& frame, bool enabled) {
  FrameBytes bytes{};
  encode_frame(frame, config_.channels, config_.oscillator_hz, prescale_, enabled, bytes);
  failures_.request_started(monotonic_ns());
  const I2cResult r = transport_->write(config_.address, bytes);  // all 16 channels, one I2C write
  failures_.request_done();
  {
    std::lock_guard<std::mutex> lock(transport_stats_mutex_);
    transport_stats_ = transport_->stats();
  }
  if (r == I2cResult::ok) {
    stats_.frames_ok.fetch_add(1, std::memory_order_relaxed);
    if (streak_logged_)
      log().info("bus \"{}\": frames go through again after {} failed", config_.name, failures_.consecutive_failures());
    streak_logged_ = false;
    failures_.note_success();
    return true;
  }
  count(r);
  if (!streak_logged_) {
    log().warn("bus \"{}\": warning: {}: {}", config_.name, to_string(r), transport_->last_error());
    streak_logged_ = true;
  }
  if (r == I2cResult::gone) {
    link_up_ = false;
    transport_->close();
    next_connect_ns_ = monotonic_ns();  // the first reopen at once, then backing off
  }
  return false;
}

void Pca9685ServoBus::thread_main() {
  ServoFrame frame{};
  bool sent_enabled = false, have_frame = false, last_ok = true;
  for (;;) {
    const auto turn = worker_.next(frame);
    if (!turn) break;
    const auto [seen, fresh, want] = *turn;
    have_frame = have_frame || fresh;
    if (link_up_ && !fresh && (want == sent_enabled || !have_frame) && last_ok) {
      worker_.wait(seen);
      continue;
    }
    if (!link_up_) {
      worker_.sleep_until(next_connect_ns_);
      if (worker_.stopping()) break;
      std::string error;
      if (!connect(error)) {
        note_failure();
        backoff_ns_ = backoff_ns_ == 0 ? ns(config_.reconnect_min_s) : std::min(2 * backoff_ns_, ns(config_.reconnect_max_s));
        next_connect_ns_ = monotonic_ns() + backoff_ns_;
        if (monotonic_ns() - last_retry_log_ns_ > kLogEveryNs) {
          log().warn("bus \"{}\": warning: {}; next try in {:.0f} ms", config_.name, error,
                     static_cast<double>(backoff_ns_) * 1e-6);
          last_retry_log_ns_ = monotonic_ns();
        }
        if (fresh) stats_.dropped_frames.fetch_add(1, std::memory_order_relaxed);  // taken, never sent
        continue;
      }
      backoff_ns_ = 0;
      stats_.reconnects.fetch_add(1, std::memory_order_relaxed);
      log().info("bus \"{}\": {} is back; the PCA9685 is initialised again", config_.name, transport_->describe());
    }
    if (!have_frame) {
      last_ok = true;
      continue;
    }
    last_ok = send(frame, want);
    if (last_ok) sent_enabled = want;
    // A failed frame with nothing newer: wait for the loop's next one rather than spin.
    if (!last_ok && link_up_) worker_.wait(seen);
  }
}

}  // namespace papilio::hal::pca9685
