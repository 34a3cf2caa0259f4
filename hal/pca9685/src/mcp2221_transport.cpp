#include "papilio/hal/pca9685/mcp2221_transport.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <thread>

namespace papilio::hal::pca9685 {

using namespace mcp2221;
using Clock = std::chrono::steady_clock;

const char* to_string(I2cResult r) {
  switch (r) {
    case I2cResult::ok: return "ok";
    case I2cResult::nack: return "not acknowledged";
    case I2cResult::timeout: return "timeout";
    case I2cResult::busy: return "busy";
    case I2cResult::gone: return "device gone";
    case I2cResult::io_error: return "I/O error";
  }
  return "?";
}

namespace {

HidPortFactory& hid_factory_slot() {
  static HidPortFactory factory;
  return factory;
}

void pause_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

// What the user can do about a failure of each kind.
const char* fix_for(I2cResult r) {
  switch (r) {
    case I2cResult::nack:
      return "Fix: check the PCA9685's wiring (SDA, SCL, GND, VCC) and power, and its address (the A0-A5 "
             "jumpers; address in the [[bus]])";
    case I2cResult::timeout:
      return "Fix: check SDA and SCL for a short or a missing pull-up, and keep the I2C cable short";
    case I2cResult::busy: return "Fix: unplug the MCP2221A and plug it in again";
    default: return "";
  }
}

}  // namespace

void set_hid_port_factory(HidPortFactory factory) { hid_factory_slot() = std::move(factory); }

HidPortFactory hid_port_factory() {
  if (hid_factory_slot()) return hid_factory_slot();
  return [] { return make_hidapi_port(); };
}

Mcp2221Transport::Mcp2221Transport(Mcp2221Settings settings, std::unique_ptr<HidPort> port)
    : settings_(std::move(settings)), port_(port ? std::move(port) : hid_port_factory()()) {}

Mcp2221Transport::~Mcp2221Transport() { close(); }

void Mcp2221Transport::close() {
  if (port_) port_->close();
  open_ = false;
}

std::string Mcp2221Transport::describe() const {
  std::string s = "MCP2221A 04D8:00DD";
  const std::string serial = opened_serial_.empty() ? settings_.serial : opened_serial_;
  if (!serial.empty()) s += " serial " + serial;
  const std::string path = opened_path_.empty() ? settings_.path : opened_path_;
  if (!path.empty()) s += " (" + path + ")";
  return s;
}

double mcp2221_write_seconds(const Mcp2221Settings& settings, std::size_t bytes) {
  const std::size_t chunks = (std::max<std::size_t>(bytes, 1) + kMaxChunk - 1) / kMaxChunk;  // rounded up
  const auto reports = static_cast<double>(chunks);
  // Every chunk is an exchange, and so is the status poll that sees the transfer done; the bytes
  // themselves take 9 clocks each (plus the address byte) on the bus.
  return (reports + 1.0) * settings.exchange_s + static_cast<double>(bytes + 1) * 9.0 / settings.i2c_hz;
}

I2cResult Mcp2221Transport::fail(I2cResult r, std::string why) {
  error_ = std::move(why);
  return r;
}

I2cResult Mcp2221Transport::open() {
  close();
  opened_path_.clear();
  opened_serial_.clear();
  std::string path = settings_.path;
  if (path.empty()) {
    const std::vector<HidDeviceInfo> found = port_->enumerate(kVendorId, kProductId);
    std::vector<const HidDeviceInfo*> matches;
    std::string serials;
    for (const HidDeviceInfo& d : found) {
      serials += fmt::format("{}\"{}\"", serials.empty() ? "" : ", ", d.serial);
      if (settings_.serial.empty() || d.serial == settings_.serial) matches.push_back(&d);
    }
    if (matches.empty() && found.empty())
      return fail(I2cResult::gone,
                  "no MCP2221A (USB 04D8:00DD) found through hidraw. Fix: plug it in; on Linux 5.7 and later the "
                  "kernel's hid-mcp2221 driver claims the chip and hides its hidraw node: install "
                  "packaging/udev/60-papilio-mcp2221.rules (or blacklist hid_mcp2221), or use type = "
                  "\"pca9685-i2c\" with the /dev/i2c-N that driver makes (docs/pca9685.md)");
    if (matches.empty())
      return fail(I2cResult::gone, fmt::format("no MCP2221A with serial \"{}\" found (found {}). Fix: set serial to "
                                               "one of those",
                                               settings_.serial, serials));
    if (matches.size() > 1)
      return fail(I2cResult::io_error, fmt::format("{} MCP2221As found (serials {}). Fix: set serial = \"...\" in "
                                                   "the [[bus]] to pick one",
                                                   matches.size(), serials));
    path = matches.front()->path;
    opened_serial_ = matches.front()->serial;
  }
  if (!port_->open(path))
    return fail(I2cResult::io_error,
                fmt::format("cannot open {}: {}. Fix: let your user read and write it: install "
                            "packaging/udev/60-papilio-mcp2221.rules and plug the MCP2221A in again (docs/pca9685.md)",
                            path, port_->error()));
  open_ = true;
  opened_path_ = path;
  // A previous program may have left a transfer hanging: cancel it, then set the speed.
  Report reply{};
  I2cResult r = exchange(status_report(), reply);
  if (r != I2cResult::ok) return r;
  if (reply[kStateByte] != kStateIdle || (reply[kAckByte] & kAckFailMask) != 0) cancel();
  for (int attempt = 0; attempt < 3; ++attempt) {
    r = exchange(status_report(false, divider_for(settings_.i2c_hz)), reply);
    if (r != I2cResult::ok) return r;
    if (reply[3] == kSpeedSet) return I2cResult::ok;
    cancel();  // 0x21: "not set, a transfer in progress" (Table 3-2)
  }
  return fail(I2cResult::busy, fmt::format("the MCP2221A at {} would not take the I2C speed (a transfer kept it "
                                           "busy). {}",
                                           path, fix_for(I2cResult::busy)));
}

I2cResult Mcp2221Transport::exchange(const Report& report, Report& reply) {
  if (!open_) return fail(I2cResult::gone, "the MCP2221A is not open");
  std::array<std::uint8_t, kReportSize + 1> out{};  // report ID 0: the chip has no numbered reports
  std::copy(report.begin(), report.end(), out.begin() + 1);
  ++stats_.reports;
  if (port_->write(out.data(), out.size()) < 0) {
    open_ = false;
    return fail(I2cResult::gone,
                fmt::format("writing to {} failed ({}): the MCP2221A is gone", opened_path_, port_->error()));
  }
  const auto deadline = Clock::now() + std::chrono::duration<double>(settings_.reply_timeout_s);
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0)
      return fail(I2cResult::timeout, fmt::format("the MCP2221A did not answer command 0x{:02X} within {:.0f} ms",
                                                  report[0], settings_.reply_timeout_s * 1e3));
    const int n = port_->read(reply.data(), reply.size(), static_cast<int>(left));
    if (n < 0) {
      open_ = false;
      return fail(I2cResult::gone,
                  fmt::format("reading from {} failed ({}): the MCP2221A is gone", opened_path_, port_->error()));
    }
    if (n > 0 && reply[0] == report[0]) return I2cResult::ok;
    // n == 0: nothing yet. Another echo: a late reply to a command that timed out; skip it.
  }
}

void Mcp2221Transport::cancel() {
  Report reply{};
  if (exchange(status_report(true), reply) == I2cResult::ok) ++stats_.cancels;
  pause_s(500e-6);  // "a few hundreds of microseconds" to release the bus (Table 3-2, byte 2)
}

I2cResult Mcp2221Transport::wait_idle(std::uint8_t address, std::size_t bytes, std::uint8_t want) {
  // The bytes need 9 clocks each, and the address byte; look no earlier.
  pause_s(static_cast<double>(bytes + 1) * 9.0 / settings_.i2c_hz);
  const auto deadline = Clock::now() + std::chrono::duration<double>(settings_.transfer_timeout_s);
  Report reply{};
  for (;;) {
    ++stats_.status_polls;
    const I2cResult r = exchange(status_report(), reply);
    if (r != I2cResult::ok) return r;
    const std::uint8_t state = reply[kStateByte];
    if ((reply[kAckByte] & kAckFailMask) != 0 || state == kStateAddressNack)
      return fail(I2cResult::nack, fmt::format("the device at 0x{:02X} did not acknowledge", address));
    if (is_timeout_state(state))
      return fail(I2cResult::timeout, fmt::format("the I2C bus timed out talking to 0x{:02X} (MCP2221A engine state "
                                                  "0x{:02X})",
                                                  address, state));
    if (state == want) return I2cResult::ok;
    if (Clock::now() > deadline)
      return fail(I2cResult::timeout, fmt::format("the transfer to 0x{:02X} did not finish within {:.0f} ms "
                                                  "(MCP2221A engine state 0x{:02X})",
                                                  address, settings_.transfer_timeout_s * 1e3, state));
    pause_s(100e-6);
  }
}

I2cResult Mcp2221Transport::send_accepted(const Report& report) {
  Report reply{};
  for (int busy = 0;; ++busy) {
    const I2cResult r = exchange(report, reply);
    if (r != I2cResult::ok) return r;
    if (reply[1] == kOk) return I2cResult::ok;
    ++stats_.busy_replies;
    if (busy >= settings_.busy_retries)
      return fail(I2cResult::busy, fmt::format("the MCP2221A answered \"engine busy\" {} times in a row", busy + 1));
    pause_s(200e-6 * (busy + 1));
  }
}

I2cResult Mcp2221Transport::write_once(std::uint8_t command, std::uint8_t address, std::span<const std::uint8_t> data,
                                       bool poll) {
  std::size_t offset = 0;
  do {
    const I2cResult r = send_accepted(write_report(command, address, data, offset));
    if (r != I2cResult::ok) return r;
    offset += kMaxChunk;
  } while (offset < data.size());
  return poll ? wait_idle(address, data.size(), kStateIdle) : I2cResult::ok;
}

I2cResult Mcp2221Transport::read_once(std::uint8_t address, std::span<std::uint8_t> in) {
  // Busy at first is normal: the no-STOP write before it may still be on the bus.
  I2cResult r = send_accepted(read_report(address, in.size()));
  if (r != I2cResult::ok) return r;
  r = wait_idle(address, in.size(), kStateReadComplete);
  if (r != I2cResult::ok) return r;
  std::size_t got = 0;
  Report reply{};
  Report get{};
  get[0] = kGetData;
  while (got < in.size()) {
    r = exchange(get, reply);
    if (r != I2cResult::ok) return r;
    if (reply[1] != kOk || reply[3] == kGetDataErrorCount || reply[3] == 0 || reply[3] > kMaxChunk)
      return fail(I2cResult::io_error, fmt::format("Get I2C Data from 0x{:02X} failed (reply 0x{:02X}, count {})",
                                                   address, reply[1], reply[3]));
    const std::size_t n = std::min<std::size_t>(reply[3], in.size() - got);
    std::copy_n(reply.begin() + 4, n, in.begin() + static_cast<std::ptrdiff_t>(got));
    got += n;
  }
  return I2cResult::ok;
}

template <class Once>
I2cResult Mcp2221Transport::with_retries(std::uint8_t address, const char* what, Once&& once) {
  I2cResult r = I2cResult::ok;
  for (int attempt = 0; attempt <= settings_.retries; ++attempt) {
    if (attempt > 0) ++stats_.retries;
    ++stats_.transactions;
    r = once();
    if (r == I2cResult::ok || r == I2cResult::gone) return r;
    cancel();  // a failed transfer leaves the engine stuck until cancelled
    if (!open_) return I2cResult::gone;
  }
  const char* fix = fix_for(r);
  error_ = fmt::format("{} to 0x{:02X} through {} failed {} time{}: {}{}{}", what, address, describe(),
                       settings_.retries + 1, settings_.retries ? "s" : "", error_, *fix ? ". " : "", fix);
  return r;
}

I2cResult Mcp2221Transport::write(std::uint8_t address, std::span<const std::uint8_t> data) {
  return with_retries(address, "I2C write", [&] { return write_once(kWrite, address, data, true); });
}

I2cResult Mcp2221Transport::write_read(std::uint8_t address, std::span<const std::uint8_t> out,
                                       std::span<std::uint8_t> in) {
  return with_retries(address, "I2C register read", [&] {
    const I2cResult r = write_once(kWriteNoStop, address, out, false);
    return r == I2cResult::ok ? read_once(address, in) : r;
  });
}

}  // namespace papilio::hal::pca9685
