#include "papilio/hal/maestro/maestro_servo_bus.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "links.hpp"
#include "papilio/hal/clock.hpp"

namespace papilio::hal::maestro {

namespace {

std::int64_t ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

MaestroServoBus::MaestroServoBus(BusConfig config, std::unique_ptr<UsbSeam> seam)
    // One request cannot legitimately take longer than its timeout (twice, with the settle after it).
    : ThreadedServoBus(Settings{config.name, config.reconnect_min_s, config.reconnect_max_s,
                                ns(4.0 * config.response_timeout_s + 0.1), config.feedback}),
      config_(std::move(config)),
      seam_(std::move(seam)) {
  budget_ = frame_budget(config_);
}

MaestroServoBus::~MaestroServoBus() { close(); }

std::string MaestroServoBus::name() const {
  BusConfig c = config_;
  c.model = model();  // the model found on the device, once open
  return describe(c);
}

std::optional<Model> MaestroServoBus::model() const { return link_ ? link_->model() : config_.model; }

bool MaestroServoBus::prepare_device() {
  // The config's limits win over whatever the Maestro stored, on every (re)connect.
  for (int c = 0; c < config_.channels; ++c)
    if (!transact("set speed and acceleration",
                  [&] { return link_->write_limits(c, config_.speed, config_.acceleration); }))
      return false;
  const std::uint16_t units = serial_timeout_units(config_.serial_timeout_s);
  bool ok = true;
  if (config_.link == Link::usb)
    ok = transact("arm the serial timeout", [&] { return link_->arm_serial_timeout(units); });
  return ok;
}

Status MaestroServoBus::open_device() {
  unread_errors_.store(0, std::memory_order_relaxed);
  if (config_.link == Link::usb && !seam_) {
    std::string error;
    seam_ = make_default_usb_seam(error);
    if (!seam_) {
      open_failed(error);
      return Status::io_error;
    }
  }
  link_ = make_link(config_, seam_.get());
  Status st = Status::io_error;
  for (int attempt = 0; attempt < 3; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(ns(config_.reconnect_min_s) << attempt));
    st = link_->connect();
    if (st == Status::ok) break;
  }
  if (st != Status::ok) {
    open_failed(link_->last_error());
    link_.reset();
    return st == Status::timeout ? Status::timeout : Status::io_error;
  }
  link_up_ = true;
  // Limits and watchdog, then the outputs off, then where the servos are.
  ServoFrame off{};
  std::string why;
  if (!prepare_device()) {
    why = fmt::format("{} did not take its settings: {}", name(), link_ ? link_->last_error() : "gone");
  } else {
    cycle(off, false, false);
    if (!last_cycle_ok_) why = fmt::format("{} did not answer properly: {}", name(), link_->last_error());
  }
  if (!why.empty()) {
    open_failed(why);
    if (link_) link_->disconnect();
    link_up_ = false;
    return Status::io_error;
  }
  return Status::ok;
}

void MaestroServoBus::disconnect() {
  if (link_) link_->disconnect();
  link_up_ = false;
  link_.reset();
}

Status MaestroServoBus::read(ServoFeedback& feedback) {
  const Status st = ThreadedServoBus::read(feedback);
  if (st == Status::ok) feedback.fault_bits |= unread_errors_.exchange(0, std::memory_order_acq_rel);
  return st;
}

ServoCapabilities MaestroServoBus::capabilities() const {
  ServoCapabilities c;
  c.channels = config_.channels;
  c.pulse_resolution_us = 0.25;
  c.max_update_hz = budget_.max_update_hz;
  c.has_feedback = config_.feedback;
  c.has_watchdog = config_.serial_timeout_s > 0.0;
  return c;
}

void MaestroServoBus::health_counters(BusHealth& h) const {
  h.timeouts = counts_.relaxed<&MaestroStats::timeouts>();
  h.io_errors = counts_.relaxed<&MaestroStats::io_errors>();
  h.protocol_errors = counts_.relaxed<&MaestroStats::stalls>();
}

MaestroStats MaestroServoBus::stats() const {
  MaestroStats s;
  counts_.copy_to(s);
  copy_counters_to(s);
  return s;
}

std::string MaestroServoBus::stats_text() const {
  const MaestroStats s = stats();
  return fmt::format(
      "{} frames ok, {} requests; timeouts {}, stalls {}, io errors {}, reconnects {}, dropped frames {}, "
      "retries {}, device errors {}, serial timeouts {}",
      s.frames_ok, s.requests, s.timeouts, s.stalls, s.io_errors, s.reconnects, s.dropped_frames, s.retries,
      s.device_errors, s.serial_timeouts);
}

template <class Op>
bool MaestroServoBus::transact(const char* what, Op&& op) {
  const int tries = 1 + std::max(0, config_.retries);
  for (int t = 0; t < tries && link_up_; ++t) {
    if (t > 0) counts_.add<&MaestroStats::retries>();
    failures().request_started(monotonic_ns());
    const Status s = op();
    failures().request_done();
    counts_.add<&MaestroStats::requests>(static_cast<std::uint64_t>(std::max(1, link_->requests_of_last_call())));
    if (s == Status::ok) return true;
    if (s == Status::unsupported) return true;  // the link cannot (serial: the timeout is the device's setting)
    note_failure();
    const std::string why = link_->last_error();
    if (s == Status::io_error) {
      counts_.add<&MaestroStats::io_errors>();
      log_limited(Kind::io, fmt::format("warning: {}: {}; reconnecting", what, why));
      link_->disconnect();
      link_up_ = false;
      link_lost();  // the first reconnect at once, then backing off
      return false;
    }
    if (s == Status::timeout) {
      counts_.add<&MaestroStats::timeouts>();
      log_limited(Kind::timeout, fmt::format("warning: {}: timeout: {}", what, why));
    } else {
      counts_.add<&MaestroStats::stalls>();
      log_limited(Kind::stall, fmt::format("warning: {}: {}", what, why));
    }
    if (frame_pending()) break;  // a newer frame waits; it wins over a retry
  }
  return false;
}

bool MaestroServoBus::read_feedback(ServoFeedback& fb) {
  std::array<std::uint16_t, kMaxChannels> positions{};
  std::uint16_t errors = 0;
  const auto n = static_cast<std::size_t>(config_.channels);
  fb.count = config_.channels;
  if (!transact("read positions and errors",
                [&] { return link_->read_state(std::span(positions).first(n), errors); })) {
    for (std::size_t c = 0; c < n; ++c) fb.valid[c] = false;
    return false;
  }
  for (std::size_t c = 0; c < n; ++c) {
    fb.pulse_us[c] = positions[c] * 0.25;
    fb.valid[c] = positions[c] != 0;  // 0: no pulses, so no position either
  }
  fb.fault_bits = errors;
  if (errors != 0) {
    unread_errors_.fetch_or(errors, std::memory_order_acq_rel);
    counts_.add<&MaestroStats::device_errors>();
    const bool timed_out = (errors & error::serial_timeout) != 0;
    if (timed_out) counts_.add<&MaestroStats::serial_timeouts>();
    log_limited(
        Kind::device_error,
        fmt::format("warning: the Maestro reported {} (error register 0x{:04x}), cleared; its servos went home, "
                    "the next frame sets them again{}",
                    describe_errors(errors), errors,
                    timed_out ? ". Its serial timeout tripped: frames came too slowly (raise serial_timeout_ms)" : ""));
  }
  return true;
}

bool MaestroServoBus::has_work(bool fresh, bool want) {
  // Nothing new to send (and the outputs are as wanted): wait for the loop. A lost device is
  // reconnected only when there is something to send, so an idle bus never spins.
  return fresh || (!want && !sent_off_);
}

bool MaestroServoBus::cycle(const ServoFrame& frame, bool, bool want) {
  std::array<std::uint16_t, kMaxChannels> targets{};
  const auto n = static_cast<std::size_t>(config_.channels);
  for (std::size_t c = 0; c < n; ++c)
    targets[c] = want && static_cast<int>(c) < frame.count ? to_quarter_us(frame.pulse_us[c]) : 0;
  bool ok = transact("set targets", [&] { return link_->write_targets(std::span(targets).first(n)); });
  if (ok) sent_off_ = !want;
  if (config_.feedback) {
    StampedFeedback sf;
    if (link_up_) ok = read_feedback(sf.fb) && ok;
    else sf.fb.count = config_.channels;  // every reading invalid
    sf.stamp_ns = monotonic_ns();
    publish_feedback(sf);
  }
  last_cycle_ok_ = ok && link_up_;
  if (last_cycle_ok_) note_success(true);
  return true;
}

bool MaestroServoBus::connect(std::string&) {
  if (link_->connect() != Status::ok) {
    counts_.add<&MaestroStats::io_errors>();
    note_failure();
    log_limited(Kind::io, fmt::format("warning: {}", link_->last_error()));
    return false;
  }
  link_up_ = true;
  if (prepare_device()) return true;
  link_->disconnect();  // its requests counted, noted and logged what failed
  link_up_ = false;
  return false;
}

void MaestroServoBus::reconnected() { log_limited(Kind::reconnect, reconnected_text()); }

void MaestroServoBus::finish(ServoFrame& frame, bool cut_off) {
  ThreadedServoBus::finish(frame, cut_off);
  // Closing: the outputs go off (nobody commands them from now on; the serial timeout would do
  // the same, later).
  if (link_up_) {
    ServoFrame off{};
    cycle(off, false, false);
  }
}

}  // namespace papilio::hal::maestro
