// The MCP2221A model against the datasheet's HID command tables (Microchip MCP2221A data sheet
// DS20005565 / MCP2221 DS20005292, section 3.1; table numbers as in DS20005292B), with a PCA9685
// model on its I2C bus. Engine-state values the datasheet does not tabulate are those the Linux
// hid-mcp2221 driver decodes (drivers/hid/hid-mcp2221.c).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "papilio/sim/mcp2221_model.hpp"
#include "papilio/sim/pca9685_model.hpp"

namespace papilio::sim {
namespace {

using namespace mcp2221;
using Bytes = std::vector<std::uint8_t>;

struct Bench {
  Mcp2221Model mcp;
  Pca9685Model pca;
  Bench() { mcp.attach(pca); }
  std::array<std::uint8_t, 64> send(const Bytes& report) {
    auto r = mcp.handle(report);
    EXPECT_TRUE(r.has_value());
    return r.value_or(std::array<std::uint8_t, 64>{});
  }
  std::array<std::uint8_t, 64> status() { return send({kStatusSetParameters}); }
  void wait_us(double us) {
    mcp.advance_us(us);
    pca.advance_us(us);
  }
};

// A write report: command, length LE, 8-bit address, data (Table 3-20).
Bytes write_report(std::uint8_t cmd, std::uint16_t total, std::uint8_t address7, const Bytes& data) {
  Bytes r(4 + data.size());
  r[0] = cmd;
  r[1] = static_cast<std::uint8_t>(total & 0xFF);
  r[2] = static_cast<std::uint8_t>(total >> 8);
  r[3] = static_cast<std::uint8_t>(address7 << 1);
  std::copy(data.begin(), data.end(), r.begin() + 4);
  return r;
}

TEST(Mcp2221Model, SpeedDividerIsTwelveMegahertzOverSpeedMinusThree) {
  // Table 3-1 byte 4: the system clock divider; hid-mcp2221.c: 12000000 / speed - 3.
  EXPECT_EQ(divider_for(100e3), 117);
  EXPECT_EQ(divider_for(400e3), 27);
  Bench b;
  const auto r = b.send({kStatusSetParameters, 0x00, 0x00, kSetSpeed, 27});
  // Table 3-2: echo, 0x00 completed, byte 3 0x20 "new speed considered", byte 4 the divider.
  EXPECT_EQ(r[0], 0x10);
  EXPECT_EQ(r[1], 0x00);
  EXPECT_EQ(r[2], 0x00);
  EXPECT_EQ(r[3], 0x20);
  EXPECT_EQ(r[4], 27);
  EXPECT_EQ(r[kStatusDivider], 27);
  EXPECT_NEAR(b.mcp.i2c_speed_hz(), 400e3, 1.0);
}

TEST(Mcp2221Model, CancelWhenIdleSaysSoAndWhenStuckFreesTheEngine) {
  Bench b;
  // Table 3-2 byte 2: 0x11 "the I2C engine was already in Idle mode".
  EXPECT_EQ(b.send({kStatusSetParameters, 0x00, kCancelTransfer})[2], 0x11);
  b.send(write_report(kI2cWrite, 1, 0x41, {0x00}));  // nobody at 0x41
  b.wait_us(1000);
  EXPECT_EQ(b.status()[kStatusState], kStateAddressNack);
  // 0x10: "the current transfer was marked for cancellation".
  const auto c = b.send({kStatusSetParameters, 0x00, kCancelTransfer});
  EXPECT_EQ(c[2], 0x10);
  EXPECT_EQ(b.status()[kStatusState], kStateIdle);
  EXPECT_EQ(b.mcp.stats().cancels, 1u);
}

TEST(Mcp2221Model, WriteDataReachesTheTargetAndStatusShowsTheTransfer) {
  Bench b;
  const auto r = b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}));
  // Table 3-21: echo 0x90, 0x00 completed.
  EXPECT_EQ(r[0], 0x90);
  EXPECT_EQ(r[1], 0x00);
  auto s = b.status();
  EXPECT_EQ(s[kStatusState], kStateTransferring);
  EXPECT_EQ(s[kStatusRequestedLo], 2);
  EXPECT_EQ(s[kStatusAddressLo], 0x80);  // the 8-bit address being used
  b.wait_us(1000);                       // 3 bytes at 100 kHz: 270 µs
  s = b.status();
  EXPECT_EQ(s[kStatusState], kStateIdle);
  EXPECT_EQ(s[kStatusTransferredLo], 2);
  EXPECT_EQ(s[kStatusAck] & kAckFailMask, 0);
  EXPECT_EQ(b.pca.reg(pca9685::kMode1), 0x31);
  EXPECT_EQ(b.mcp.stats().transfers_ok, 1u);
}

TEST(Mcp2221Model, ATransferLongerThanSixtyBytesComesInSeveralReportsAndGoesOutAsOne) {
  Bench b;
  b.send(write_report(kI2cWrite, 2, 0x40, {0x00, pca9685::kAutoIncrement}));
  b.wait_us(1000);
  Bytes all{pca9685::kLed0OnL};
  for (int i = 0; i < 64; ++i) all.push_back(static_cast<std::uint8_t>(i));
  // Table 3-20 note 1: the remainder follows in further "I2C Write Data" commands, each with the
  // whole length in bytes 1-2.
  const Bytes first(all.begin(), all.begin() + 60), second(all.begin() + 60, all.end());
  EXPECT_EQ(b.send(write_report(kI2cWrite, 65, 0x40, first))[1], kOk);
  EXPECT_EQ(b.status()[kStatusState], kStateIdle) << "nothing goes on the bus before the last chunk";
  EXPECT_EQ(b.send(write_report(kI2cWrite, 65, 0x40, second))[1], kOk);
  // 66 bytes of 9 clocks at 100 kHz: 5.94 ms on the bus.
  b.wait_us(5000);
  EXPECT_EQ(b.status()[kStatusState], kStateTransferring);
  b.wait_us(1000);
  EXPECT_EQ(b.status()[kStatusState], kStateIdle);
  EXPECT_EQ(b.pca.reg(pca9685::kLed0OnL), 0);
  EXPECT_EQ(b.pca.reg(pca9685::kLed15OffH), 63 & 0x1F);
  EXPECT_EQ(b.pca.stats().transactions, 2u);
}

TEST(Mcp2221Model, ACommandWhileTheEngineWorksIsAnsweredBusy) {
  Bench b;
  b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}));
  const auto r = b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x21}));
  EXPECT_EQ(r[1], kBusy);  // Table 3-21: 0x01 "I2C engine is busy (command not completed)"
  b.wait_us(1000);
  EXPECT_EQ(b.pca.reg(pca9685::kMode1), 0x31) << "the refused command must not have reached the bus";
  b.mcp.inject_busy(2);
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x21}))[1], kBusy);
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x21}))[1], kBusy);
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x21}))[1], kOk);
  EXPECT_EQ(b.mcp.stats().busy_replies, 3u);
}

TEST(Mcp2221Model, AnAddressNackShowsInTheStatusAndKeepsTheEngineBusyUntilCancelled) {
  Bench b;
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x41, {0x00, 0x31}))[1], kOk);  // accepted ...
  b.wait_us(1000);
  const auto s = b.status();  // ... and the NACK shows in the status
  EXPECT_EQ(s[kStatusState], kStateAddressNack);
  EXPECT_NE(s[kStatusAck] & kAckFailMask, 0);
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}))[1], kBusy);
  b.send({kStatusSetParameters, 0x00, kCancelTransfer});
  EXPECT_EQ(b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}))[1], kOk);
  b.wait_us(1000);
  EXPECT_EQ(b.pca.reg(pca9685::kMode1), 0x31);
  EXPECT_EQ(b.mcp.stats().nacks, 1u);
}

TEST(Mcp2221Model, AHungBusEndsInATimeoutState) {
  Bench b;
  b.mcp.inject_timeout(1);
  b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}));
  b.wait_us(1000);
  auto s = b.status();
  EXPECT_EQ(s[kStatusState], kStateTransferring);
  EXPECT_EQ(s[kStatusScl], 0) << "a hung target holds SCL low";
  b.wait_us(10000);
  s = b.status();
  EXPECT_TRUE(is_timeout_state(s[kStatusState]));
  EXPECT_EQ(b.pca.reg(pca9685::kMode1), pca9685::kMode1Default);
  // The speed cannot be changed while a transfer is in progress (Table 3-2 byte 3 = 0x21) ...
  b.mcp.inject_timeout(1);
  b.send({kStatusSetParameters, 0x00, kCancelTransfer});
  b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}));
  EXPECT_EQ(b.send({kStatusSetParameters, 0x00, 0x00, kSetSpeed, 27})[3], kSpeedNotSet);
  EXPECT_EQ(b.mcp.stats().timeouts, 1u);
}

TEST(Mcp2221Model, ARegisterReadIsAWriteWithoutStopThenARepeatedStartReadThenGetData) {
  Bench b;
  // Select PRE_SCALE without a STOP (3.1.7), read one byte with a repeated START (3.1.9).
  b.send(write_report(kI2cWriteNoStop, 1, 0x40, {pca9685::kPreScale}));
  b.wait_us(1000);
  EXPECT_EQ(b.pca.stats().transactions, 0u) << "no STOP yet";
  Bytes rd{kI2cReadRepeatedStart, 1, 0, static_cast<std::uint8_t>((0x40 << 1) | 1)};
  EXPECT_EQ(b.send(rd)[1], kOk);
  b.wait_us(1000);
  EXPECT_EQ(b.status()[kStatusState], kStateReadComplete);
  // Table 3-31: 0x00, the state, byte 3 the count, then the data.
  auto g = b.send({kGetI2cData});
  EXPECT_EQ(g[0], 0x40);
  EXPECT_EQ(g[1], 0x00);
  EXPECT_EQ(g[3], 1);
  EXPECT_EQ(g[4], pca9685::kPreScaleDefault);
  // Nothing left: 0x41 "error reading", count 127.
  g = b.send({kGetI2cData});
  EXPECT_EQ(g[1], kGetDataError);
  EXPECT_EQ(g[3], kGetDataErrorCount);
  EXPECT_EQ(b.pca.stats().transactions, 1u);
}

TEST(Mcp2221Model, TheBusTakesNineClocksPerByteAtTheConfiguredSpeed) {
  Bench b;
  b.send({kStatusSetParameters, 0x00, 0x00, kSetSpeed, divider_for(400e3)});
  b.send(write_report(kI2cWrite, 2, 0x40, {0x00, 0x31}));  // 3 bytes x 9 clocks / 400 kHz = 67.5 µs
  b.wait_us(60);
  EXPECT_EQ(b.status()[kStatusState], kStateTransferring);
  b.wait_us(10);
  EXPECT_EQ(b.status()[kStatusState], kStateIdle);
}

TEST(Mcp2221Model, UnknownCommandsGetNoReplyAndShortReportsArePadded) {
  Bench b;
  EXPECT_FALSE(b.mcp.handle(Bytes{0xB0, 0x00}).has_value());  // Read Flash Data: not modelled
  EXPECT_EQ(b.send({kStatusSetParameters})[1], 0x00);         // one byte is a whole (zero-padded) report
}

TEST(Mcp2221Model, DetachedTargetsNack) {
  Bench b;
  b.mcp.detach_all();
  b.send(write_report(kI2cWrite, 1, 0x40, {0x00}));
  b.wait_us(1000);
  EXPECT_EQ(b.status()[kStatusState], kStateAddressNack);
}

}  // namespace
}  // namespace papilio::sim
