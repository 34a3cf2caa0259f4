#pragma once
// I2C through an MCP2221A USB-HID bridge (04D8:00DD), over hidapi's hidraw backend.
//
// Every exchange is one 64-byte output report (sent as 65 bytes, report ID 0 first) and the
// 64-byte input report that answers it (MCP2221A data sheet, 3.0). A write is one I2C Write Data
// command per 60 bytes (3.1.5), then Status/Set Parameters (3.1.1) polled until the engine is idle
// again; a NACK or timeout in the status, or a command answered "busy" too often, cancels the
// transfer (which frees the bus: the chip stays stuck otherwise), and the transaction is retried;
// then the result is a clear error. A failed hid_write or hid_read means the device is gone.
//
// hidapi sits behind HidPort, a seam of one method per hidapi call, so the protocol above is
// tested byte for byte with a fake port (backed by the MCP2221A model of sim/ in the tests).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "papilio/hal/pca9685/i2c_transport.hpp"
#include "papilio/hal/pca9685/protocol.hpp"

namespace papilio::hal::pca9685 {

/// One HID device hidapi enumerated.
struct HidDeviceInfo {
  std::string path;
  std::string serial;
  std::string product;
  unsigned short usage_page = 0;
};

/// The hidapi calls the transport makes; HidapiPort forwards each to hidapi (a few lines each).
class HidPort {
 public:
  virtual ~HidPort() = default;
  /// hid_enumerate(vid, pid).
  virtual std::vector<HidDeviceInfo> enumerate(std::uint16_t vid, std::uint16_t pid) = 0;
  /// hid_open_path; false on failure (error() says why).
  virtual bool open(const std::string& path) = 0;
  /// hid_write: `data` starts with the report ID. Bytes written, or -1.
  virtual int write(const std::uint8_t* data, std::size_t length) = 0;
  /// hid_read_timeout: bytes read, 0 on timeout, -1 on error.
  virtual int read(std::uint8_t* data, std::size_t length, int timeout_ms) = 0;
  /// hid_close. Safe to call when not open.
  virtual void close() = 0;
  /// hid_error of the open device (or of the last enumerate/open).
  virtual std::string error() = 0;
};

/// The real seam: hidapi's hidraw backend.
std::unique_ptr<HidPort> make_hidapi_port();
/// What the transport uses to make its port: make_hidapi_port unless a test replaced it.
using HidPortFactory = std::function<std::unique_ptr<HidPort>()>;
void set_hid_port_factory(HidPortFactory factory);  ///< nullptr: back to make_hidapi_port
HidPortFactory hid_port_factory();

struct Mcp2221Settings {
  std::string serial;                ///< the USB serial number; empty: the only MCP2221A found
  std::string path;                  ///< a hidraw path instead of the serial (e.g. /dev/hidraw3)
  double i2c_hz = 400e3;             ///< the bus speed set at open (the PCA9685 runs up to 1 MHz)
  double reply_timeout_s = 0.1;      ///< an input report that does not come this long: timeout
  double transfer_timeout_s = 0.02;  ///< the engine not idle this long after a write: timeout
  int busy_retries = 5;              ///< a command answered "busy" is sent again this often
  int retries = 2;                   ///< a failed transaction is cancelled and tried again this often
  double exchange_s = 0.002;         ///< a report out and its reply in (full-speed USB), for the rate estimate
};

/// How long one write of `bytes` takes through an MCP2221A: a report per 60 bytes and a status
/// poll, `exchange_s` each, and 9 clocks a byte on the bus.
double mcp2221_write_seconds(const Mcp2221Settings& settings, std::size_t bytes);

class Mcp2221Transport final : public I2cTransport {
 public:
  explicit Mcp2221Transport(Mcp2221Settings settings, std::unique_ptr<HidPort> port = nullptr);
  ~Mcp2221Transport() override;

  I2cResult open() override;
  void close() override;
  I2cResult write(std::uint8_t address, std::span<const std::uint8_t> data) override;
  I2cResult write_read(std::uint8_t address, std::span<const std::uint8_t> out, std::span<std::uint8_t> in) override;
  std::string last_error() const override { return error_; }
  std::string describe() const override;
  double write_seconds(std::size_t bytes) const override { return mcp2221_write_seconds(settings_, bytes); }
  I2cTransportStats stats() const override { return stats_; }

 private:
  /// Sends `report` and reads the reply that echoes its command.
  I2cResult exchange(const mcp2221::Report& report, mcp2221::Report& reply);
  /// Sends an I2C command until the chip accepts it (byte 1 = 0x00), at most busy_retries more times.
  I2cResult send_accepted(const mcp2221::Report& report);
  I2cResult write_once(std::uint8_t command, std::uint8_t address, std::span<const std::uint8_t> data, bool poll);
  I2cResult read_once(std::uint8_t address, std::span<std::uint8_t> in);
  I2cResult wait_idle(std::uint8_t address, std::size_t bytes, std::uint8_t want_state);
  /// Cancels whatever the engine is doing (Table 3-1 byte 2), which also frees the bus.
  void cancel();
  I2cResult fail(I2cResult r, std::string why);
  template <class Once>
  I2cResult with_retries(std::uint8_t address, const char* what, Once&& once);

  Mcp2221Settings settings_;
  std::unique_ptr<HidPort> port_;
  bool open_ = false;
  std::string opened_path_;
  std::string opened_serial_;
  std::string error_;
  I2cTransportStats stats_{};
};

}  // namespace papilio::hal::pca9685
