// The two I2C transports behind their seams: the MCP2221A one against a fake hidapi port backed by
// the MCP2221A + PCA9685 models (byte-exact reports, status polling, busy / NACK / timeout ->
// cancel, retry, then a clear error; an unplug), and the i2c-dev one against a fake ioctl.
#include <gtest/gtest.h>

#include <cerrno>
#include <vector>

#include "fake_mcp2221.hpp"
#include "papilio/hal/pca9685/i2c_dev_transport.hpp"
#include "papilio/hal/pca9685/mcp2221_transport.hpp"

namespace papilio::hal::pca9685 {
namespace {

using testing::hid::FakeHidPort;
using testing::hid::FakeMcp2221;
using Bytes = std::vector<std::uint8_t>;

struct Rig {
  std::shared_ptr<FakeMcp2221> dev = std::make_shared<FakeMcp2221>();
  Mcp2221Settings settings;
  std::unique_ptr<Mcp2221Transport> t;
  explicit Rig(Mcp2221Settings s = {}) : settings(std::move(s)) {
    t = std::make_unique<Mcp2221Transport>(settings, std::make_unique<FakeHidPort>(dev));
  }
  /// The command byte of each report sent since the last clear.
  std::vector<std::uint8_t> commands() {
    std::vector<std::uint8_t> c;
    for (const auto& r : dev->sent()) c.push_back(r[0]);
    return c;
  }
};

TEST(Mcp2221Transport, OpenFindsTheChipReadsItsStatusAndSetsTheSpeed) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok) << rig.t->last_error();
  const auto sent = rig.dev->sent();
  ASSERT_EQ(sent.size(), 2u);
  EXPECT_EQ(Bytes(sent[0].begin(), sent[0].begin() + 5), (Bytes{0x10, 0, 0, 0, 0}));      // status
  EXPECT_EQ(Bytes(sent[1].begin(), sent[1].begin() + 5), (Bytes{0x10, 0, 0, 0x20, 27}));  // 400 kHz
  EXPECT_NEAR(rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { return m.i2c_speed_hz(); }), 400e3, 1.0);
  EXPECT_EQ(rig.t->describe(), "MCP2221A 04D8:00DD serial FAKE0001 (/dev/hidraw-fake)");
}

TEST(Mcp2221Transport, AWriteIsChunkedThenPolledUntilTheEngineIsIdle) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->clear_sent();
  Bytes frame(65, 0);
  frame[0] = 0x06;
  ASSERT_EQ(rig.t->write(0x40, frame), I2cResult::ok) << rig.t->last_error();
  const auto sent = rig.dev->sent();
  ASSERT_GE(sent.size(), 3u);
  EXPECT_EQ(Bytes(sent[0].begin(), sent[0].begin() + 5), (Bytes{0x90, 65, 0, 0x80, 0x06}));
  EXPECT_EQ(Bytes(sent[1].begin(), sent[1].begin() + 4), (Bytes{0x90, 65, 0, 0x80}));
  for (std::size_t i = 2; i < sent.size(); ++i) EXPECT_EQ(sent[i][0], 0x10) << "then status polls only";
  EXPECT_EQ(rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { return m.stats().transfers_ok; }), 1u);
  EXPECT_EQ(rig.t->stats().cancels, 0u);
}

TEST(Mcp2221Transport, ARegisterReadIsNoStopWriteRepeatedStartReadAndGetData) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->clear_sent();
  const Bytes reg{0xFE};
  std::array<std::uint8_t, 1> in{};
  ASSERT_EQ(rig.t->write_read(0x40, reg, in), I2cResult::ok) << rig.t->last_error();
  EXPECT_EQ(in[0], 0x1E);  // PRE_SCALE's reset value
  const auto c = rig.commands();
  ASSERT_GE(c.size(), 4u);
  EXPECT_EQ(c.front(), 0x94);
  EXPECT_EQ(c[1], 0x93);
  EXPECT_EQ(c.back(), 0x40);
}

TEST(Mcp2221Transport, BusyRepliesAreRepeated) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { m.inject_busy(3); });
  const Bytes mode1{0x00, 0x31};
  ASSERT_EQ(rig.t->write(0x40, mode1), I2cResult::ok) << rig.t->last_error();
  EXPECT_EQ(rig.t->stats().busy_replies, 3u);
  EXPECT_EQ(rig.dev->with([](sim::Mcp2221Model&, sim::Pca9685Model& p) { return p.reg(0x00); }), 0x31);
}

TEST(Mcp2221Transport, AChipThatStaysBusyIsCancelledRetriedThenAClearError) {
  Mcp2221Settings s;
  s.busy_retries = 2;
  s.retries = 1;
  Rig rig(s);
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { m.inject_busy(100); });
  const Bytes mode1{0x00, 0x31};
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::busy);
  EXPECT_EQ(rig.t->stats().busy_replies, 6u);  // 3 tries x 2 transactions
  EXPECT_EQ(rig.t->stats().cancels, 2u);
  EXPECT_NE(rig.t->last_error().find("failed 2 times"), std::string::npos) << rig.t->last_error();
  EXPECT_NE(rig.t->last_error().find("Fix:"), std::string::npos);
}

TEST(Mcp2221Transport, ANackIsCancelledAndRetriedAndAGlitchPasses) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { m.inject_nack(1); });
  const Bytes mode1{0x00, 0x31};
  ASSERT_EQ(rig.t->write(0x40, mode1), I2cResult::ok) << rig.t->last_error();
  EXPECT_EQ(rig.t->stats().cancels, 1u) << "the stuck engine was freed before the retry";
  EXPECT_EQ(rig.t->stats().retries, 1u);
}

TEST(Mcp2221Transport, APersistentNackEndsInAnErrorThatNamesTheAddressAndTheWiring) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  const Bytes mode1{0x00, 0x31};
  EXPECT_EQ(rig.t->write(0x41, mode1), I2cResult::nack);  // nobody at 0x41
  EXPECT_EQ(rig.t->stats().cancels, 3u);                  // 1 try + 2 retries, each cancelled
  const std::string e = rig.t->last_error();
  EXPECT_NE(e.find("0x41"), std::string::npos) << e;
  EXPECT_NE(e.find("did not acknowledge"), std::string::npos) << e;
  EXPECT_NE(e.find("wiring"), std::string::npos) << e;
  // The engine is usable again afterwards.
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::ok) << rig.t->last_error();
}

TEST(Mcp2221Transport, AHungBusTimesOutIsCancelledAndRetried) {
  Mcp2221Settings s;
  s.transfer_timeout_s = 0.002;
  Rig rig(s);
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { m.inject_timeout(3); });
  const Bytes mode1{0x00, 0x31};
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::timeout);
  EXPECT_EQ(rig.t->stats().cancels, 3u);
  EXPECT_NE(rig.t->last_error().find("SDA and SCL"), std::string::npos) << rig.t->last_error();
  rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { m.inject_timeout(1); });
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::ok) << "one hang, then the retry passes";
}

TEST(Mcp2221Transport, AnUnplugIsGoneAtOnce) {
  Rig rig;
  ASSERT_EQ(rig.t->open(), I2cResult::ok);
  rig.dev->unplug();
  const Bytes mode1{0x00, 0x31};
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::gone);
  EXPECT_EQ(rig.t->stats().retries, 0u) << "no retries into a missing device";
  EXPECT_NE(rig.t->last_error().find("gone"), std::string::npos);
  EXPECT_EQ(rig.t->open(), I2cResult::gone);
  EXPECT_NE(rig.t->last_error().find("hid-mcp2221"), std::string::npos) << "the hint about the kernel driver";
  EXPECT_NE(rig.t->last_error().find("60-papilio-mcp2221.rules"), std::string::npos);
  rig.dev->replug();
  EXPECT_EQ(rig.t->open(), I2cResult::ok);
  EXPECT_EQ(rig.t->write(0x40, mode1), I2cResult::ok);
}

TEST(Mcp2221Transport, ASerialThatIsNotThereIsNamed) {
  Mcp2221Settings s;
  s.serial = "OTHER";
  Rig rig(s);
  EXPECT_EQ(rig.t->open(), I2cResult::gone);
  EXPECT_NE(rig.t->last_error().find("\"FAKE0001\""), std::string::npos) << rig.t->last_error();
}

TEST(Mcp2221Transport, TheUpdateRateEstimateCountsReportsAndBusTime) {
  Mcp2221Settings s;  // 2 ms per exchange, 400 kHz
  // 65 bytes: 2 reports + 1 status poll = 6 ms, 66 x 9 / 400 kHz = 1.485 ms.
  EXPECT_NEAR(mcp2221_write_seconds(s, 65), 0.007485, 1e-9);
}

// --- i2c-dev ---

using testing::hid::FakeI2cBus;
using testing::hid::FakeI2cDevPort;

TEST(I2cDevTransport, AWriteIsOneI2cRdwrMessageAndAReadTwo) {
  auto bus = std::make_shared<FakeI2cBus>();
  I2cDevSettings s;
  s.device = "/dev/i2c-7";
  I2cDevTransport t(s, std::make_unique<FakeI2cDevPort>(bus));
  ASSERT_EQ(t.open(), I2cResult::ok);
  const Bytes mode1{0x00, 0x30};
  ASSERT_EQ(t.write(0x40, mode1), I2cResult::ok);
  const Bytes reg{0x00};
  std::array<std::uint8_t, 1> in{};
  ASSERT_EQ(t.write_read(0x40, reg, in), I2cResult::ok);
  EXPECT_EQ(in[0], 0x30);
  const auto log = bus->log();
  ASSERT_EQ(log.size(), 3u);
  EXPECT_EQ(log[0].addr, 0x40);
  EXPECT_EQ(log[0].flags, 0);
  EXPECT_EQ(log[0].bytes, mode1);
  EXPECT_EQ(log[1].flags, 0);
  EXPECT_EQ(log[2].flags, I2C_M_RD);
}

TEST(I2cDevTransport, ErrnoSaysWhatFailed) {
  EXPECT_EQ(classify_i2c_errno(ENXIO), I2cResult::nack);
  EXPECT_EQ(classify_i2c_errno(EREMOTEIO), I2cResult::nack);
  EXPECT_EQ(classify_i2c_errno(ETIMEDOUT), I2cResult::timeout);
  EXPECT_EQ(classify_i2c_errno(EAGAIN), I2cResult::busy);
  EXPECT_EQ(classify_i2c_errno(ENODEV), I2cResult::gone);
  EXPECT_EQ(classify_i2c_errno(EIO), I2cResult::io_error);
  auto bus = std::make_shared<FakeI2cBus>();
  I2cDevSettings s;
  s.device = "/dev/i2c-7";
  I2cDevTransport t(s, std::make_unique<FakeI2cDevPort>(bus));
  ASSERT_EQ(t.open(), I2cResult::ok);
  bus->fail(2, ETIMEDOUT);
  const Bytes mode1{0x00, 0x30};
  EXPECT_EQ(t.write(0x40, mode1), I2cResult::ok) << "two failures, and the second retry passes";
  EXPECT_EQ(t.stats().retries, 2u);
  EXPECT_EQ(t.write(0x41, mode1), I2cResult::nack);
  EXPECT_NE(t.last_error().find("0x41"), std::string::npos);
  bus->set_plugged(false);
  EXPECT_EQ(t.write(0x40, mode1), I2cResult::gone);
  I2cDevSettings missing;
  missing.device = "/dev/i2c-99";
  I2cDevTransport m(missing, std::make_unique<FakeI2cDevPort>(bus));
  EXPECT_EQ(m.open(), I2cResult::gone);
  EXPECT_NE(m.last_error().find("i2cdetect"), std::string::npos) << m.last_error();
}

}  // namespace
}  // namespace papilio::hal::pca9685
