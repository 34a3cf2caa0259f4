#include "modbus_link.hpp"

#include <poll.h>

#include <cmath>
#include <utility>

namespace papilio::hal::modbus {

namespace {

void set_link_timeout(modbus_t* ctx, double s, int (*setter)(modbus_t*, std::uint32_t, std::uint32_t)) {
  const auto us = static_cast<std::uint64_t>(std::llround(std::max(s, 1e-4) * 1e6));
  setter(ctx, static_cast<std::uint32_t>(us / 1000000), static_cast<std::uint32_t>(us % 1000000));
}

std::int64_t link_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

ModbusLink::ModbusLink(const BusConfig& config, FailureTracker& failures, Hooks hooks)
    : config_(config), failures_(failures), hooks_(std::move(hooks)) {}

ModbusLink::~ModbusLink() { release(); }

bool ModbusLink::create(std::string& error) {
  if (ctx_) return true;
  if (config_.transport == Transport::tcp) {
    const std::string port = std::to_string(config_.tcp.port);
    ctx_ = modbus_new_tcp_pi(config_.tcp.host.c_str(), port.c_str());
  } else {
    ctx_ = modbus_new_rtu(config_.rtu.device.c_str(), config_.rtu.baud, config_.rtu.parity, config_.rtu.data_bits,
                          config_.rtu.stop_bits);
  }
  if (!ctx_) {
    error = fmt::format("cannot set up {}: {}", describe(config_), error_text(errno));
    return false;
  }
  set_link_timeout(ctx_, config_.response_timeout_s, modbus_set_response_timeout);
  set_link_timeout(ctx_, config_.byte_timeout_s, modbus_set_byte_timeout);
  // papilio recovers by itself (flush, settle, reconnect), counting each step.
  modbus_set_error_recovery(ctx_, MODBUS_ERROR_RECOVERY_NONE);
  return true;
}

bool ModbusLink::connect(std::string& error) {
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
        hooks_.warn(fmt::format("warning: {} has no kernel RS-485 mode (TIOCSRS485: {}); carrying on as a plain serial "
                                "line. On a pty or an adapter that switches direction by itself that is right; on a "
                                "half-duplex transceiver wired to RTS, set rts = \"up\" (or \"down\")",
                                r.device, error_text(err)));
      }
    }
    if (r.rts != RtsMode::none) {
      const int mode = r.rts == RtsMode::up ? MODBUS_RTU_RTS_UP : MODBUS_RTU_RTS_DOWN;
      if (modbus_rtu_set_rts(ctx_, mode) == -1)
        hooks_.warn(fmt::format("warning: cannot drive RTS on {}: {}", r.device, error_text(errno)));
      if (r.rts_delay_us >= 0) modbus_rtu_set_rts_delay(ctx_, r.rts_delay_us);
    }
  }
  up_ = true;
  timeouts_in_a_row_ = 0;
  return true;
}

bool ModbusLink::reconnect(std::string& error) {
  if (connect(error)) return true;
  if (classify(errno) == Fault::timeout) counters_.add<&ModbusStats::timeouts>();
  else counters_.add<&ModbusStats::io_errors>();
  failures_.note_failure(monotonic_ns());
  return false;
}

void ModbusLink::drop() {
  if (up_) modbus_close(ctx_);
  up_ = false;
}

void ModbusLink::release() {
  if (ctx_) {
    if (up_) modbus_close(ctx_);
    up_ = false;
    modbus_free(ctx_);
    ctx_ = nullptr;
  }
}

void ModbusLink::count(Fault f, int err, const Driver& d, const char* what) {
  Warning k = Warning::io;
  switch (f) {
    case Fault::timeout:
      counters_.add<&ModbusStats::timeouts>();
      k = Warning::timeout;
      break;
    case Fault::crc:
      counters_.add<&ModbusStats::crc_errors>();
      k = Warning::crc;
      break;
    case Fault::bad_reply:
      counters_.add<&ModbusStats::bad_replies>();
      k = Warning::bad_reply;
      break;
    case Fault::exception:
      counters_.add<&ModbusStats::exceptions>();
      k = Warning::exception;
      break;
    case Fault::io:
    case Fault::none:
      counters_.add<&ModbusStats::io_errors>();
      k = Warning::io;
      break;
  }
  failures_.note_failure(monotonic_ns());
  std::string fix;
  const int code = exception_code(err);
  if (code >= 1 && code <= 3)
    fix = fmt::format(". Fix: the board does not have what profile \"{}\" expects; check its registers against the "
                      "board's manual (docs/modbus.md)",
                      d.profile.name);
  hooks_.warn_limited(k, fmt::format("warning: unit {}: {} ({}): {}{}", d.unit_id, to_string(f), what, error_text(err),
                                     fix));
}

void ModbusLink::settle_and_flush() {
  // A reply that comes after its timeout must never be taken for the next request's (RTU has no
  // transaction id to tell them apart): wait until the line has been quiet for the settle time,
  // discarding what arrives, then flush.
  const int fd = modbus_get_socket(ctx_);
  const int settle_ms = std::max(1, static_cast<int>(std::lround(config_.settle() * 1e3)));
  const std::int64_t give_up = monotonic_ns() + 4 * link_ns(config_.settle());
  while (fd >= 0 && !hooks_.stopping()) {
    pollfd p{fd, POLLIN | POLLRDHUP, 0};
    const int r = ::poll(&p, 1, settle_ms);
    if (r <= 0 || (p.revents & (POLLHUP | POLLERR | POLLNVAL | POLLRDHUP)) != 0) break;
    modbus_flush(ctx_);
    if (monotonic_ns() > give_up) break;
  }
  modbus_flush(ctx_);
}

}  // namespace papilio::hal::modbus
