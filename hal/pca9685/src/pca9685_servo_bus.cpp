#include "papilio/hal/pca9685/pca9685_servo_bus.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <thread>

#include "papilio/hal/clock.hpp"

namespace papilio::hal::pca9685 {

namespace {

constexpr std::int64_t kLogEveryNs = 2000000000LL;    // reconnect attempts: one line per 2 s at most
constexpr std::int64_t kStuckAfterNs = 1000000000LL;  // a transaction this long is a hung adapter

}  // namespace

Pca9685ServoBus::Pca9685ServoBus(BusConfig config, std::unique_ptr<I2cTransport> transport)
    : ThreadedServoBus(Settings{config.name, config.reconnect_min_s, config.reconnect_max_s, kStuckAfterNs}),
      config_(std::move(config)),
      transport_(transport ? std::move(transport) : make_transport(config_)) {
  prescale_ = config_.prescale();
}

Pca9685ServoBus::~Pca9685ServoBus() { close(); }

std::string Pca9685ServoBus::name() const { return describe(config_); }

bool Pca9685ServoBus::init_chip(std::string& error) {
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

Status Pca9685ServoBus::open_device() {
  sent_enabled_ = false;  // the bus thread starts afresh
  have_frame_ = false;
  last_ok_ = true;
  std::string error;
  if (!init_chip(error)) {
    open_failed(fmt::format("{}: {}", name(), error));
    return Status::io_error;
  }
  log().info("bus \"{}\": {} ready: prescale {} ({:.2f} Hz), {:.2f} µs per count", config_.name, transport_->describe(),
             prescale_, config_.actual_pwm_hz(), count_us(config_.oscillator_hz, prescale_));
  return Status::ok;
}

void Pca9685ServoBus::disconnect() {
  if (link_up_) {
    // Nobody commands the servos from now on: no pulses (the PCA9685 has no watchdog of its own).
    const auto off = all_off();
    transport_->write(config_.address, off);
  }
  link_up_ = false;
  if (transport_) transport_->close();
}

ServoCapabilities Pca9685ServoBus::capabilities() const {
  ServoCapabilities c;
  c.channels = config_.channels;
  c.pulse_resolution_us = count_us(config_.oscillator_hz, prescale_);
  c.max_update_hz = max_update_hz(config_);
  c.has_feedback = false;
  c.has_watchdog = false;
  return c;
}

void Pca9685ServoBus::health_counters(BusHealth& h) const {
  h.timeouts = counts_.relaxed<&Pca9685Stats::timeouts>();
  h.io_errors = counts_.relaxed<&Pca9685Stats::io_errors>() + counts_.relaxed<&Pca9685Stats::gone>();
  h.protocol_errors = counts_.relaxed<&Pca9685Stats::nacks>() + counts_.relaxed<&Pca9685Stats::busy>();
}

Pca9685Stats Pca9685ServoBus::stats() const {
  Pca9685Stats s;
  counts_.copy_to(s);
  copy_counters_to(s);
  std::lock_guard<std::mutex> lock(transport_stats_mutex_);
  s.transport = transport_stats_;
  return s;
}

std::string Pca9685ServoBus::stats_text() const {
  const Pca9685Stats s = stats();
  const I2cTransportStats& t = s.transport;
  return fmt::format(
      "{} frames ok; NACKs {}, timeouts {}, busy {}, io errors {}, unplugged {}, reconnects {}, dropped "
      "frames {}; {} I2C transactions, {} retries, {} reports, {} status polls, {} busy replies, {} cancels",
      s.frames_ok, s.nacks, s.timeouts, s.busy, s.io_errors, s.gone, s.reconnects, s.dropped_frames, t.transactions,
      t.retries, t.reports, t.status_polls, t.busy_replies, t.cancels);
}

void Pca9685ServoBus::count(I2cResult r) {
  switch (r) {
    case I2cResult::ok: return;
    case I2cResult::nack: counts_.add<&Pca9685Stats::nacks>(); break;
    case I2cResult::timeout: counts_.add<&Pca9685Stats::timeouts>(); break;
    case I2cResult::busy: counts_.add<&Pca9685Stats::busy>(); break;
    case I2cResult::gone: counts_.add<&Pca9685Stats::gone>(); break;
    case I2cResult::io_error: counts_.add<&Pca9685Stats::io_errors>(); break;
  }
  note_failure();
}

bool Pca9685ServoBus::send(const ServoFrame& frame, bool enabled) {
  FrameBytes bytes{};
  encode_frame(frame, config_.channels, config_.oscillator_hz, prescale_, enabled, bytes);
  failures().request_started(monotonic_ns());
  const I2cResult r = transport_->write(config_.address, bytes);  // all 16 channels, one I2C write
  failures().request_done();
  {
    std::lock_guard<std::mutex> lock(transport_stats_mutex_);
    transport_stats_ = transport_->stats();
  }
  if (r == I2cResult::ok) {
    if (streak_logged_)
      log().info("bus \"{}\": frames go through again after {} failed", config_.name,
                 failures().consecutive_failures());
    streak_logged_ = false;
    note_success(true);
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
    link_lost();  // the first reopen at once, then backing off
  }
  return false;
}

bool Pca9685ServoBus::has_work(bool fresh, bool want) {
  have_frame_ = have_frame_ || fresh;
  // Nothing new, the outputs as wanted and the last frame through: wait for the loop.
  return !(link_up_ && !fresh && (want == sent_enabled_ || !have_frame_) && last_ok_);
}

bool Pca9685ServoBus::cycle(const ServoFrame& frame, bool, bool want) {
  if (!have_frame_) {
    last_ok_ = true;
    return true;
  }
  last_ok_ = send(frame, want);
  if (last_ok_) sent_enabled_ = want;
  // A failed frame with nothing newer: wait for the loop's next one rather than spin.
  return last_ok_ || !link_up_;
}

bool Pca9685ServoBus::connect(std::string& error) {
  if (init_chip(error)) return true;
  note_failure();
  return false;
}

void Pca9685ServoBus::reconnected() {
  log().info("bus \"{}\": {} is back; the PCA9685 is initialised again", config_.name, transport_->describe());
}

void Pca9685ServoBus::reconnect_failed(const std::string& error, std::int64_t wait_ns) {
  if (monotonic_ns() - last_retry_log_ns_ > kLogEveryNs) {
    log().warn("bus \"{}\": warning: {}; next try in {:.0f} ms", config_.name, error,
               static_cast<double>(wait_ns) * 1e-6);
    last_retry_log_ns_ = monotonic_ns();
  }
}

// Nothing on the bus thread at the end: close()'s disconnect() switches every output off. A frame
// that close() cut off during a back-off is not counted as dropped (it never was on this bus).
void Pca9685ServoBus::finish(ServoFrame&, bool) {}

}  // namespace papilio::hal::pca9685
