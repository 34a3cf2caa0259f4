#include "papilio/hal/modbus/modbus_servo_bus.hpp"

#include <fmt/format.h>
#include <modbus/modbus.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>

#include "papilio/hal/clock.hpp"

namespace papilio::hal::modbus {

namespace {

constexpr std::uint32_t kStaleHeartbeatBit = 1u << 31;  // in ServoFeedback::fault_bits

void set_timeout(modbus_t* ctx, double s, int (*setter)(modbus_t*, std::uint32_t, std::uint32_t)) {
  const auto us = static_cast<std::uint64_t>(std::llround(std::max(s, 1e-4) * 1e6));
  setter(ctx, static_cast<std::uint32_t>(us / 1000000), static_cast<std::uint32_t>(us % 1000000));
}

std::int64_t ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

ModbusServoBus::ModbusServoBus(BusConfig config)
    // One request cannot legitimately take longer than its timeout plus the settle after it.
    : ThreadedServoBus(Settings{config.name, config.reconnect_min_s, config.reconnect_max_s,
                                ns(2.0 * config.response_timeout_s + 4.0 * config.settle() + 0.1)}),
      config_(std::move(config)) {
  budget_ = wire_budget(config_);
  drivers_.resize(config_.drivers.size());
  int offset = 0;
  for (const Driver& d : config_.drivers) {
    channel_offset_.push_back(offset);
    offset += d.channels;
    has_positions_ = has_positions_ || d.profile.has_position();
  }
}

ModbusServoBus::~ModbusServoBus() { close(); }

std::string ModbusServoBus::name() const { return describe(config_); }

bool ModbusServoBus::create_context(std::string& error) {
  if (config_.transport == Transport::tcp) {
    const std::string port = std::to_string(config_.tcp.port);
    ctx_ = modbus_new_tcp_pi(config_.tcp.host.c_str(), port.c_str());
  } else {
    ctx_ = modbus_new_rtu(config_.rtu.device.c_str(), config_.rtu.baud, config_.rtu.parity, config_.rtu.data_bits,
                          config_.rtu.stop_bits);
  }
  if (!ctx_) {
    error = fmt::format("cannot set up {}: {}", name(), error_text(errno));
    return false;
  }
  set_timeout(ctx_, config_.response_timeout_s, modbus_set_response_timeout);
  set_timeout(ctx_, config_.byte_timeout_s, modbus_set_byte_timeout);
  // papilio recovers by itself (flush, settle, reconnect), counting each step.
  modbus_set_error_recovery(ctx_, MODBUS_ERROR_RECOVERY_NONE);
  return true;
}

bool ModbusServoBus::connect_link(std::string& error) {
  errno = 0;
  if (modbus_connect(ctx_) == -1) {
    const int err = errno;
    error = config_.transport == Transport::tcp
                ? fmt::format("cannot connect to {}:{}: {}", config_.tcp.host, config_.tcp.port, error_text(err))
                : fmt::format("cannot open {}: {}", config_.rtu.device, error_text(err));
    errno = err;
    return false;
  }
  if (config_.transport == Transport::rtu) {
    const RtuSettings& r = config_.rtu;
    if (r.rs485 != Rs485Mode::off && modbus_rtu_set_serial_mode(ctx_, MODBUS_RTU_RS485) == -1) {
      const int err = errno;
      if (r.rs485 == Rs485Mode::on) {
        error = fmt::format("{} refused RS-485 mode ({}), and the config asks for it (rs485 = \"on\"). Fix: use a "
                            "UART with kernel RS-485 support, or set rs485 = \"auto\"",
                            r.device, error_text(err));
        modbus_close(ctx_);
        errno = err;
        return false;
      }
      if (!rs485_warned_) {
        rs485_warned_ = true;
        log().warn("bus \"{}\": warning: {} has no kernel RS-485 mode (TIOCSRS485: {}); carrying on as a plain serial "
                   "line. On a pty or an adapter that switches direction by itself that is right; on a half-duplex "
                   "transceiver wired to RTS, set rts = \"up\" (or \"down\")",
                   config_.name, r.device, error_text(err));
      }
    }
    if (r.rts != RtsMode::none) {
      const int mode = r.rts == RtsMode::up ? MODBUS_RTU_RTS_UP : MODBUS_RTU_RTS_DOWN;
      if (modbus_rtu_set_rts(ctx_, mode) == -1)
        log().warn("bus \"{}\": warning: cannot drive RTS on {}: {}", config_.name, r.device, error_text(errno));
      if (r.rts_delay_us >= 0) modbus_rtu_set_rts_delay(ctx_, r.rts_delay_us);
    }
  }
  link_up_ = true;
  timeouts_in_a_row_ = 0;
  return true;
}

void ModbusServoBus::drop_link() {
  if (link_up_) modbus_close(ctx_);
  link_up_ = false;
  for (DriverState& d : drivers_) {
    d.enabled = Known::unknown;
    d.watchdog_armed = false;
  }
}

void ModbusServoBus::fail_open(Status& status, const std::string& why) {
  open_failed(why);
  drop_link();
  if (status == Status::ok) status = Status::io_error;
}

Status ModbusServoBus::open_device() {
  if (config_.drivers.empty()) {
    set_open_error("no drivers on the bus");
    return Status::not_open;
  }
  std::string error;
  if (!ctx_ && !create_context(error)) {
    open_failed(error);
    return Status::io_error;
  }
  // A few tries: a board that is just booting, or an emulator that is just starting.
  for (int attempt = 0; attempt < 3 && !link_up_; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(ns(config_.reconnect_min_s) << attempt));
    if (!connect_link(error) && errno == EINVAL) break;  // a configuration problem: no point retrying
  }
  Status st = Status::ok;
  if (!link_up_) {
    st = errno == ETIMEDOUT ? Status::timeout : Status::io_error;
    fail_open(st, error + (config_.transport == Transport::tcp
                               ? ". Fix: check that the board is powered and on the network, and its host and port "
                                 "(or start `papilio emulate modbus --config FILE`)"
                               : ". Fix: check the device path and its permissions (the dialout group)"));
    return st;
  }
  // Outputs off first, then the watchdog armed, then where the servos are.
  StampedFeedback sf;
  sf.fb.count = config_.total_channels();
  std::int64_t now = monotonic_ns();
  for (std::size_t i = 0; i < config_.drivers.size(); ++i) {
    const Driver& d = config_.drivers[i];
    last_errno_ = 0;
    const bool ok = write_enable(i, false) && arm_watchdog(i) && read_feedback(i, sf.fb, now);
    if (!ok) {
      const int err = last_errno_;
      const Fault f = classify(err);
      st = f == Fault::timeout ? Status::timeout : f == Fault::io ? Status::io_error : Status::protocol_error;
      fail_open(st, fmt::format("unit {} on {} did not answer properly ({}: {}). Fix: check its unit_id ({}), "
                                "wiring and line settings, and that its register map matches profile \"{}\"",
                                d.unit_id, name(), to_string(f), error_text(err), d.unit_id, d.profile.name));
      return st;
    }
  }
  sf.stamp_ns = now;
  feedback_.publish(sf);
  feedback_.take(last_feedback_);
  return Status::ok;
}

void ModbusServoBus::disconnect() {
  if (ctx_) {
    if (link_up_) modbus_close(ctx_);
    link_up_ = false;
    modbus_free(ctx_);
    ctx_ = nullptr;
  }
}

Status ModbusServoBus::read(ServoFeedback& feedback) {
  if (!running()) return Status::not_open;
  if (!has_positions_) return Status::unsupported;
  feedback_.take(last_feedback_);
  feedback = last_feedback_.fb;
  feedback.age_ns = monotonic_ns() - last_feedback_.stamp_ns;
  return Status::ok;
}

ServoCapabilities ModbusServoBus::capabilities() const {
  ServoCapabilities c;
  c.channels = config_.total_channels();
  c.max_update_hz = budget_.max_update_hz;
  c.has_feedback = has_positions_;
  c.has_watchdog = config_.watchdog_s > 0.0;
  c.pulse_resolution_us = 0.0;
  for (const Driver& d : config_.drivers) {
    c.pulse_resolution_us = std::max(c.pulse_resolution_us, d.profile.pulse_resolution_us);
    c.has_watchdog = c.has_watchdog && d.profile.has_watchdog();
  }
  return c;
}

void ModbusServoBus::health_counters(BusHealth& h) const {
  h.timeouts = stats_.timeouts.load(std::memory_order_relaxed);
  h.io_errors = stats_.io_errors.load(std::memory_order_relaxed);
  h.protocol_errors = stats_.crc_errors.load(std::memory_order_relaxed) +
                      stats_.bad_replies.load(std::memory_order_relaxed) +
                      stats_.exceptions.load(std::memory_order_relaxed);
}

ModbusStats ModbusServoBus::stats() const {
  ModbusStats s;
  s.frames_ok = counters().frames_ok.load();
  s.requests = stats_.requests.load();
  s.retries = stats_.retries.load();
  s.timeouts = stats_.timeouts.load();
  s.crc_errors = stats_.crc_errors.load();
  s.bad_replies = stats_.bad_replies.load();
  s.exceptions = stats_.exceptions.load();
  s.io_errors = stats_.io_errors.load();
  s.reconnects = counters().reconnects.load();
  s.dropped_frames = counters().dropped_frames.load();
  s.watchdog_trips = stats_.watchdog_trips.load();
  s.stale_heartbeats = stats_.stale_heartbeats.load();
  return s;
}

std::string ModbusServoBus::stats_text() const {
  const ModbusStats s = stats();
  return fmt::format(
      "{} frames ok, {} requests; timeouts {}, CRC errors {}, bad replies {}, exception replies {}, io errors {}, "
      "reconnects {}, dropped frames {}, retries {}, watchdog trips {}, stale heartbeats {}",
      s.frames_ok, s.requests, s.timeouts, s.crc_errors, s.bad_replies, s.exceptions, s.io_errors, s.reconnects,
      s.dropped_frames, s.retries, s.watchdog_trips, s.stale_heartbeats);
}

void ModbusServoBus::count(Fault f, int err, const Driver& d, const char* what) {
  Kind k = Kind::io;
  switch (f) {
    case Fault::timeout: stats_.timeouts.fetch_add(1, std::memory_order_relaxed); k = Kind::timeout; break;
    case Fault::crc: stats_.crc_errors.fetch_add(1, std::memory_order_relaxed); k = Kind::crc; break;
    case Fault::bad_reply: stats_.bad_replies.fetch_add(1, std::memory_order_relaxed); k = Kind::bad_reply; break;
    case Fault::exception: stats_.exceptions.fetch_add(1, std::memory_order_relaxed); k = Kind::exception; break;
    case Fault::io:
    case Fault::none: stats_.io_errors.fetch_add(1, std::memory_order_relaxed); k = Kind::io; break;
  }
  note_failure();
  std::string fix;
  const int code = exception_code(err);
  if (code >= 1 && code <= 3)
    fix = fmt::format(". Fix: the board does not have what profile \"{}\" expects; check its registers against the "
                      "board's manual (docs/modbus.md)",
                      d.profile.name);
  log_limited(k, fmt::format("warning: unit {}: {} ({}): {}{}", d.unit_id, to_string(f), what, error_text(err), fix));
}

void ModbusServoBus::settle_and_flush() {
  // A reply that comes after its timeout must never be taken for the next request's (RTU has no
  // transaction id to tell them apart): wait until the line has been quiet for the settle time,
  // discarding what arrives, then flush.
  const int fd = modbus_get_socket(ctx_);
  const int settle_ms = std::max(1, static_cast<int>(std::lround(config_.settle() * 1e3)));
  const std::int64_t give_up = monotonic_ns() + 4 * ns(config_.settle());
  while (fd >= 0 && !stopping()) {
    pollfd p{fd, POLLIN | POLLRDHUP, 0};
    const int r = ::poll(&p, 1, settle_ms);
    if (r <= 0 || (p.revents & (POLLHUP | POLLERR | POLLNVAL | POLLRDHUP)) != 0) break;
    modbus_flush(ctx_);
    if (monotonic_ns() > give_up) break;
  }
  modbus_flush(ctx_);
}

template <class Op>
bool ModbusServoBus::transact(const Driver& d, const char* what, bool newest_wins, Op&& op) {
  modbus_set_slave(ctx_, d.unit_id);
  const int tries = 1 + std::max(0, config_.retries);
  for (int t = 0; t < tries && link_up_; ++t) {
    if (t > 0) stats_.retries.fetch_add(1, std::memory_order_relaxed);
    stats_.requests.fetch_add(1, std::memory_order_relaxed);
    errno = 0;
    failures().request_started(monotonic_ns());
    const int rc = op();
    const int err = errno;
    failures().request_done();
    if (rc != -1) {
      timeouts_in_a_row_ = 0;
      return true;
    }
    last_errno_ = err;
    const Fault f = classify(err);
    count(f, err, d, what);
    if (f == Fault::io) {
      drop_link();
      link_lost();  // the first reconnect at once, then backing off
      errno = err;
      return false;
    }
    if (f == Fault::timeout || f == Fault::bad_reply || f == Fault::crc) settle_and_flush();
    if (f == Fault::timeout && config_.transport == Transport::tcp && config_.reconnect_after_timeouts > 0 &&
        ++timeouts_in_a_row_ >= config_.reconnect_after_timeouts) {
      // A TCP peer that went away without a reset answers nothing on this connection: renew it.
      log_limited(Kind::reconnect, fmt::format("warning: {} timeouts in a row on {}; renewing the connection",
                                               timeouts_in_a_row_, name()));
      drop_link();
      link_lost();
      errno = err;
      return false;
    }
    const int code = exception_code(err);
    if (code >= 1 && code <= 3) break;  // illegal function, address or value: a retry gets the same
    if (newest_wins && frame_pending()) break;  // a newer frame waits; it wins over a retry
    errno = err;
  }
  return false;
}

bool ModbusServoBus::write_targets(std::size_t i, const ServoFrame& frame) {
  const Driver& d = config_.drivers[i];
  std::array<std::uint16_t, kMaxChannels> regs{};
  const int off = channel_offset_[i];
  for (int c = 0; c < d.channels; ++c) {
    const int bc = off + c;
    regs[static_cast<std::size_t>(c)] =
        encode_target(d.profile, bc < frame.count ? frame.pulse_us[static_cast<std::size_t>(bc)] : 0.0);
  }
  // One write-multiple-registers request (function 16) for all of the board's channels.
  return transact(d, "write targets", true, [&] {
    return modbus_write_registers(ctx_, d.profile.target_register, d.channels, regs.data());
  });
}

bool ModbusServoBus::write_enable(std::size_t i, bool on) {
  const Driver& d = config_.drivers[i];
  DriverState& st = drivers_[i];
  bool ok = true;
  switch (d.profile.enable) {
    case EnableKind::none: break;
    case EnableKind::holding_register:
      ok = transact(d, on ? "enable outputs" : "disable outputs", false, [&] {
        return modbus_write_register(ctx_, d.profile.enable_address, on ? d.profile.enable_on : d.profile.enable_off);
      });
      break;
    case EnableKind::coil:
      ok = transact(d, on ? "enable outputs" : "disable outputs", false,
                    [&] { return modbus_write_bit(ctx_, d.profile.enable_address, on ? 1 : 0); });
      break;
  }
  if (ok) st.enabled = on ? Known::on : Known::off;
  return ok;
}

bool ModbusServoBus::arm_watchdog(std::size_t i) {
  const Driver& d = config_.drivers[i];
  DriverState& st = drivers_[i];
  if (!d.profile.has_watchdog() || config_.watchdog_s <= 0.0) {
    st.watchdog_armed = true;
    return true;
  }
  const auto ms = static_cast<std::uint16_t>(std::clamp<long>(std::lround(config_.watchdog_s * 1e3), 1, 65535));
  const bool ok = transact(d, "arm watchdog", false,
                           [&] { return modbus_write_register(ctx_, d.profile.watchdog_register, ms); });
  st.watchdog_armed = ok;
  return ok;
}

bool ModbusServoBus::read_feedback(std::size_t i, ServoFeedback& fb, std::int64_t& now) {
  const Driver& d = config_.drivers[i];
  const Profile& p = d.profile;
  DriverState& st = drivers_[i];
  const Span span = feedback_span(p, d.channels);
  const auto off = static_cast<std::size_t>(channel_offset_[i]);
  auto invalidate = [&] {
    for (int c = 0; c < d.channels; ++c) fb.valid[off + static_cast<std::size_t>(c)] = false;
  };
  if (span.count == 0) {
    invalidate();
    return true;
  }
  std::array<std::uint16_t, 125> regs{};
  // One read-input-registers request (function 4) for the board's fault bits, heartbeat and positions.
  const bool ok = transact(d, "read feedback", false, [&] {
    return modbus_read_input_registers(ctx_, span.first, span.count, regs.data());
  });
  if (!ok) {
    invalidate();
    return false;
  }
  now = monotonic_ns();  // when the reply came (after any retry): the reading's time
  auto reg = [&](int address) { return regs[static_cast<std::size_t>(address - span.first)]; };
  if (p.fault_register >= 0) {
    const std::uint16_t faults = reg(p.fault_register);
    fb.fault_bits |= faults;
    if ((faults & p.watchdog_fault_bit) != 0) {
      if (!st.tripped) {
        st.tripped = true;
        stats_.watchdog_trips.fetch_add(1, std::memory_order_relaxed);
        log_limited(Kind::watchdog, fmt::format("warning: unit {}: its communication watchdog tripped (outputs off); "
                                                "re-arming it and restoring the outputs",
                                                d.unit_id));
      }
      st.enabled = Known::unknown;  // re-sent in the next frame when power is wanted
      st.watchdog_armed = false;
    } else {
      st.tripped = false;
    }
  }
  if (p.heartbeat_register >= 0) {
    const std::uint16_t hb = reg(p.heartbeat_register);
    if (!st.heartbeat_seen || hb != st.heartbeat) {
      st.heartbeat = hb;
      st.heartbeat_changed_ns = now;
      st.heartbeat_seen = true;
      st.heartbeat_stale = false;
    } else if (now - st.heartbeat_changed_ns > ns(config_.heartbeat_timeout_s) && !st.heartbeat_stale) {
      st.heartbeat_stale = true;
      stats_.stale_heartbeats.fetch_add(1, std::memory_order_relaxed);
      log_limited(Kind::heartbeat, fmt::format("warning: unit {}: its heartbeat stands still; its feedback is not "
                                               "trusted until it moves again",
                                               d.unit_id));
    }
    if (st.heartbeat_stale) fb.fault_bits |= kStaleHeartbeatBit;
  }
  for (int c = 0; c < d.channels; ++c) {
    const auto k = off + static_cast<std::size_t>(c);
    double us = 0.0;
    const bool valid = p.has_position() && !st.heartbeat_stale && decode_position(p, reg(p.position_register + c), us);
    fb.pulse_us[k] = valid ? us : 0.0;
    fb.valid[k] = valid;
  }
  return true;
}

bool ModbusServoBus::connect(std::string& error) {
  if (connect_link(error)) return true;
  if (classify(errno) == Fault::timeout) stats_.timeouts.fetch_add(1, std::memory_order_relaxed);
  else stats_.io_errors.fetch_add(1, std::memory_order_relaxed);
  note_failure();
  return false;
}

void ModbusServoBus::reconnected() { log_limited(Kind::reconnect, reconnected_text()); }

void ModbusServoBus::reconnect_failed(const std::string& error, std::int64_t wait_ns) {
  log_limited(Kind::io, fmt::format("warning: {}; next try in {:.0f} ms", error, static_cast<double>(wait_ns) * 1e-6));
}

bool ModbusServoBus::outputs_stale(bool want) const {
  if (!link_up_) return true;
  for (const DriverState& d : drivers_)
    if (!d.watchdog_armed || d.enabled != (want ? Known::on : Known::off)) return true;
  return false;
}

bool ModbusServoBus::has_work(bool fresh, bool want) {
  // Nothing new, or a failed cycle with nothing new to send: wait for the loop (so a board that
  // refuses a request is asked again once a frame, not in a tight loop).
  return fresh || (outputs_stale(want) && !(link_up_ && !last_cycle_ok_));
}

bool ModbusServoBus::cycle(const ServoFrame& frame, bool fresh, bool want) {
  bool ok = true;
  const std::size_t n = config_.drivers.size();
  for (std::size_t i = 0; i < n && link_up_; ++i)
    if (!drivers_[i].watchdog_armed) ok = arm_watchdog(i) && ok;
  // Power off before new targets; power on only after them, so a board never jumps to stale ones.
  for (std::size_t i = 0; i < n && link_up_; ++i)
    if (!want && drivers_[i].enabled != Known::off) ok = write_enable(i, false) && ok;
  if (fresh)
    for (std::size_t i = 0; i < n && link_up_; ++i) ok = write_targets(i, frame) && ok;
  for (std::size_t i = 0; i < n && link_up_; ++i)
    if (want && drivers_[i].enabled != Known::on) ok = write_enable(i, true) && ok;
  StampedFeedback sf;
  sf.fb.count = config_.total_channels();
  std::int64_t now = monotonic_ns();
  bool read_any = false;
  for (std::size_t i = 0; i < n; ++i) {
    if (feedback_span(config_.drivers[i].profile, config_.drivers[i].channels).count == 0) continue;
    read_any = true;
    if (link_up_) ok = read_feedback(i, sf.fb, now) && ok;
    else for (int c = 0; c < config_.drivers[i].channels; ++c) sf.fb.valid[static_cast<std::size_t>(channel_offset_[i] + c)] = false;
  }
  if (read_any) {
    sf.stamp_ns = now;
    feedback_.publish(sf);
  }
  last_cycle_ok_ = ok && link_up_;
  if (last_cycle_ok_) note_success(fresh);
  return true;
}

void ModbusServoBus::finish(ServoFrame& frame, bool cut_off) {
  ThreadedServoBus::finish(frame, cut_off);
  // Closing: the loop's last frame still reaches the boards, and their outputs go off (nobody
  // commands them from now on; the watchdog would do the same, later).
  const bool fresh = take_frame(frame);
  if (link_up_ && (fresh || outputs_stale(false))) cycle(frame, fresh, false);
}

}  // namespace papilio::hal::modbus
