#pragma once
// A Microchip MCP2221A USB-to-I2C bridge (04D8:00DD) as a pure model: 64-byte HID output reports
// in, 64-byte input reports out, an I2C master engine behind them with the targets attached to its
// bus. No I/O and no clock of its own: the caller advances time (advance_us), so the fake HID seam
// in the unit tests and the uhid emulator in the hardware lab drive the very same model.
//
// The protocol is the datasheet's (Microchip MCP2221A, DS20005565, section 3.1 "USB HID
// Commands/Responses"; the same tables as in the MCP2221's DS20005292):
//   0x10 Status/Set Parameters (3.1.1): cancel the current transfer (byte 2 = 0x10), set the I2C
//        speed (byte 3 = 0x20, byte 4 = divider, speed = 12 MHz / (divider + 3)); the reply carries
//        the engine's state (byte 8), the requested and transferred lengths, the divider.
//   0x90 I2C Write Data (3.1.5), 0x92 Write Data Repeated-START (3.1.6), 0x94 Write Data No STOP
//        (3.1.7): bytes 1-2 the whole transfer's length, byte 3 the 8-bit address, bytes 4-63 up to
//        60 data bytes; a longer transfer continues in further reports of the same command. The
//        reply's byte 1 is 0x00 (accepted) or 0x01 (engine busy, command not completed).
//   0x91 I2C Read Data (3.1.8), 0x93 Read Data Repeated-START (3.1.9): bytes 1-2 length, byte 3
//        the 8-bit (odd) address.
//   0x40 Get I2C Data (3.1.10): byte 1 0x00 or 0x41 (error), byte 3 the count (0-60) or 127 (error).
// The engine states the datasheet leaves untabulated (address NACK, timeouts, read complete) take
// the values the Linux hid-mcp2221 driver decodes (drivers/hid/hid-mcp2221.c), so a host that
// understands the real chip understands the model. As on the chip, a failed transfer (NACK,
// timeout) leaves the engine stuck until the host cancels it; until then I2C commands are busy.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace papilio::sim {

/// A device on the MCP2221A's I2C bus (e.g. Pca9685Model). Called by the bus master, byte by byte.
class I2cTarget {
 public:
  virtual ~I2cTarget() = default;
  /// START (or repeated START) with this 7-bit address; true to acknowledge it.
  virtual bool start(std::uint8_t address7, bool read) = 0;
  /// One byte written by the master; true to acknowledge it.
  virtual bool write(std::uint8_t byte) = 0;
  /// One byte the master reads.
  virtual std::uint8_t read() = 0;
  /// STOP: the transfer is over.
  virtual void stop() = 0;
};

namespace mcp2221 {

inline constexpr std::uint16_t kVendorId = 0x04D8;
inline constexpr std::uint16_t kProductId = 0x00DD;
inline constexpr std::size_t kReportSize = 64;  ///< every report, both ways (3.0)
inline constexpr std::size_t kMaxChunk = 60;    ///< data bytes per write report / Get I2C Data reply
inline constexpr double kClockHz = 12e6;        ///< speed = kClockHz / (divider + 3)

// Command codes (3.1).
inline constexpr std::uint8_t kStatusSetParameters = 0x10;
inline constexpr std::uint8_t kI2cWrite = 0x90;
inline constexpr std::uint8_t kI2cRead = 0x91;
inline constexpr std::uint8_t kI2cWriteRepeatedStart = 0x92;
inline constexpr std::uint8_t kI2cReadRepeatedStart = 0x93;
inline constexpr std::uint8_t kI2cWriteNoStop = 0x94;
inline constexpr std::uint8_t kGetI2cData = 0x40;

// Sub-commands of Status/Set Parameters (3.1.1, Table 3-1) and their replies (Table 3-2).
inline constexpr std::uint8_t kCancelTransfer = 0x10;     ///< byte 2
inline constexpr std::uint8_t kSetSpeed = 0x20;           ///< byte 3, divider in byte 4
inline constexpr std::uint8_t kCancelMarked = 0x10;       ///< reply byte 2: transfer marked for cancellation
inline constexpr std::uint8_t kCancelAlreadyIdle = 0x11;  ///< reply byte 2: engine was idle
inline constexpr std::uint8_t kSpeedSet = 0x20;           ///< reply byte 3: new speed considered
inline constexpr std::uint8_t kSpeedNotSet = 0x21;        ///< reply byte 3: transfer in progress

// Reply byte 1.
inline constexpr std::uint8_t kOk = 0x00;
inline constexpr std::uint8_t kBusy = 0x01;              ///< I2C engine busy, command not completed
inline constexpr std::uint8_t kGetDataError = 0x41;      ///< Get I2C Data: error reading the engine's data
inline constexpr std::uint8_t kGetDataErrorCount = 127;  ///< Get I2C Data byte 3 on error

// Status reply byte indices (Table 3-2).
inline constexpr std::size_t kStatusState = 8;           ///< internal I2C state machine value
inline constexpr std::size_t kStatusRequestedLo = 9;     ///< requested transfer length, 16 bits LE
inline constexpr std::size_t kStatusTransferredLo = 11;  ///< bytes already transferred, 16 bits LE
inline constexpr std::size_t kStatusBufferCount = 13;    ///< internal data buffer counter
inline constexpr std::size_t kStatusDivider = 14;        ///< current speed divider
inline constexpr std::size_t kStatusTimeout = 15;        ///< current I2C timeout value
inline constexpr std::size_t kStatusAddressLo = 16;      ///< address being used, 16 bits LE
inline constexpr std::size_t kStatusAck = 20;            ///< bit 6 set: the target did not acknowledge
inline constexpr std::uint8_t kAckFailMask = 0x40;
inline constexpr std::size_t kStatusScl = 22;
inline constexpr std::size_t kStatusSda = 23;
inline constexpr std::size_t kStatusReadPending = 25;

// Engine states (status byte 8, and byte 2 of the I2C replies), as hid-mcp2221.c decodes them.
inline constexpr std::uint8_t kStateIdle = 0x00;
inline constexpr std::uint8_t kStateStartTimeout = 0x12;
inline constexpr std::uint8_t kStateAddressTimeout = 0x23;
inline constexpr std::uint8_t kStateAddressNack = 0x25;
inline constexpr std::uint8_t kStateWriteDataTimeout = 0x44;
inline constexpr std::uint8_t kStateReadPartial = 0x54;
inline constexpr std::uint8_t kStateReadComplete = 0x55;
inline constexpr std::uint8_t kStateStopTimeout = 0x62;
/// The model's own value while a transfer is on the bus (the chip reports various internal ones).
inline constexpr std::uint8_t kStateTransferring = 0x41;

/// The speed divider for `hz` (Table 3-1, byte 4): 12 MHz / hz - 3, e.g. 117 for 100 kHz.
std::uint8_t divider_for(double hz);
/// True for the engine states that mean the transfer failed with a timeout.
bool is_timeout_state(std::uint8_t state);

}  // namespace mcp2221

/// What the model counts, for tests.
struct Mcp2221Stats {
  std::uint64_t reports = 0;       ///< output reports handled
  std::uint64_t busy_replies = 0;  ///< commands answered "engine busy"
  std::uint64_t transfers_ok = 0;  ///< transfers that ended with a STOP (or held the bus as asked)
  std::uint64_t nacks = 0;         ///< transfers whose address (or a data byte) was not acknowledged
  std::uint64_t timeouts = 0;      ///< transfers that ended in a timeout state
  std::uint64_t cancels = 0;       ///< cancel sub-commands that found something to cancel
  std::uint64_t speed_changes = 0;
};

class Mcp2221Model {
 public:
  Mcp2221Model();

  /// Puts `target` on the I2C bus (it answers the addresses it acknowledges). Not owned.
  void attach(I2cTarget& target);
  /// Takes every target off the bus: all addresses NACK, as with the board unwired.
  void detach_all();

  /// Handles one 64-byte output report (report-ID byte not included; shorter reports are padded
  /// with zeros, as the HID layer does). Returns the 64-byte input report the chip answers with, or
  /// nothing for a command the model does not implement (the host then waits in vain, as it would
  /// for an unknown command on the chip).
  std::optional<std::array<std::uint8_t, mcp2221::kReportSize>> handle(std::span<const std::uint8_t> report);

  /// Lets `us` microseconds pass: the engine clocks bytes out at its I2C speed.
  void advance_us(double us);

  // Fault injection (bench and tests).
  /// The next `n` I2C commands (writes, reads, Get I2C Data) are answered "engine busy".
  void inject_busy(int n) { inject_busy_ = n; }
  /// The next `n` transfers hang on the bus (SCL held) and end in a write-data timeout.
  void inject_timeout(int n) { inject_timeout_ = n; }
  /// The next `n` transfers see their address not acknowledged (a glitch, or a loose wire).
  void inject_nack(int n) { inject_nack_ = n; }

  /// The engine's state byte (status byte 8).
  std::uint8_t state() const { return state_; }
  /// The current I2C speed in Hz.
  double i2c_speed_hz() const;
  const Mcp2221Stats& stats() const { return stats_; }

 private:
  using Reply = std::array<std::uint8_t, mcp2221::kReportSize>;
  enum class Phase { idle, collecting, transferring, done_read, failed };

  Reply status(std::span<const std::uint8_t> r);
  Reply write(std::span<const std::uint8_t> r);
  Reply read(std::span<const std::uint8_t> r);
  Reply get_data();
  /// Takes a write or read command's length and address for a new transfer.
  void begin(std::span<const std::uint8_t> r);
  void start_transfer();
  void finish_transfer();
  double byte_time_us() const;
  I2cTarget* find(std::uint8_t address7, bool read);

  std::vector<I2cTarget*> targets_;
  I2cTarget* held_ = nullptr;    ///< a target addressed by a no-STOP write, waiting for a repeated START
  I2cTarget* active_ = nullptr;  ///< the target of the transfer on the bus
  bool hang_ = false;            ///< the transfer on the bus hangs until the engine times out
  bool nacked_ = false;          ///< the transfer on the bus was not acknowledged
  double started_us_ = 0.0;
  Phase phase_ = Phase::idle;
  std::uint8_t state_ = mcp2221::kStateIdle;
  bool ack_failed_ = false;
  std::uint8_t command_ = 0;  ///< the command of the transfer in progress
  std::uint8_t address8_ = 0;
  std::uint16_t requested_ = 0;
  std::uint16_t transferred_ = 0;
  std::vector<std::uint8_t> buffer_;  ///< write data collected, or read data not yet fetched
  std::size_t fetched_ = 0;
  double busy_until_us_ = 0.0;
  double now_us_ = 0.0;
  std::uint8_t divider_ = mcp2221::divider_for(100e3);  ///< the chip's power-up speed is 100 kHz
  int inject_busy_ = 0;
  int inject_timeout_ = 0;
  int inject_nack_ = 0;
  Mcp2221Stats stats_{};
};

}  // namespace papilio::sim
