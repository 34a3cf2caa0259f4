#pragma once
// An I2C master the PCA9685 driver talks through: an MCP2221A over hidapi, or the kernel's
// /dev/i2c-N. Whole transactions only (START ... STOP), so a transport can retry one as a unit.
#include <cstdint>
#include <span>
#include <string>

namespace papilio::hal::pca9685 {

enum class I2cResult {
  ok,
  nack,      ///< the address (or a byte) was not acknowledged: wiring, power or the address
  timeout,   ///< the bus or the adapter did not finish in time (SCL held, no reply)
  busy,      ///< the adapter stayed busy (arbitration lost, engine stuck)
  gone,      ///< the adapter disappeared (unplugged): reopen it
  io_error,  ///< anything else the adapter reported
};

/// A short name for logs.
const char* to_string(I2cResult r);

/// Counters of what a transport had to do, beyond its results.
struct I2cTransportStats {
  std::uint64_t transactions = 0;  ///< whole transactions attempted, retries included
  std::uint64_t retries = 0;       ///< transactions repeated after a failure
  std::uint64_t busy_replies = 0;  ///< MCP2221A: commands answered "engine busy" (then repeated)
  std::uint64_t cancels = 0;       ///< MCP2221A: transfers cancelled after a failure
  std::uint64_t status_polls = 0;  ///< MCP2221A: status reports read while waiting for the bus
  std::uint64_t reports = 0;       ///< MCP2221A: HID reports exchanged
};

class I2cTransport {
 public:
  virtual ~I2cTransport() = default;
  /// Finds and opens the adapter and sets it up. Not in the tick. On failure last_error() says
  /// why and how to fix it.
  virtual I2cResult open() = 0;
  /// Closes the adapter. Safe to call twice.
  virtual void close() = 0;
  /// One write transaction to the 7-bit `address`: START, address, `data`, STOP.
  virtual I2cResult write(std::uint8_t address, std::span<const std::uint8_t> data) = 0;
  /// Writes `out` without a STOP, then reads `in` after a repeated START (a register read).
  virtual I2cResult write_read(std::uint8_t address, std::span<const std::uint8_t> out, std::span<std::uint8_t> in) = 0;
  /// The last failure in words, with a fix where there is one.
  virtual std::string last_error() const = 0;
  /// "MCP2221A 04D8:00DD serial 0001234 (/dev/hidraw3)" or "/dev/i2c-1".
  virtual std::string describe() const = 0;
  /// How long one write of `bytes` takes on this adapter, for the update-rate estimate.
  virtual double write_seconds(std::size_t bytes) const = 0;
  virtual I2cTransportStats stats() const = 0;
};

}  // namespace papilio::hal::pca9685
