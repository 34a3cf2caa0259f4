// The PCA9685 register model against the NXP PCA9685 product data sheet (Rev. 4): register map and
// reset values (7.3, Table 4, Tables 5-7), auto-increment and its roll-over (Table 4 remark),
// PRE_SCALE writable only in SLEEP and its formula (7.3.5), restart mode (7.3.1.1), LED output
// and PWM control (7.3.3), ALL_LED (7.3.4), output change on STOP (Table 6, OCH).
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "papilio/sim/pca9685_model.hpp"

namespace papilio::sim {
namespace {

using namespace pca9685;
using Bytes = std::vector<std::uint8_t>;

// One I2C write transaction: START, address, control register + data, STOP. True when all ACKed.
bool i2c_write(Pca9685Model& m, const Bytes& bytes, std::uint8_t address = 0x40) {
  bool ok = m.start(address, false);
  for (std::uint8_t b : bytes) ok = ok && m.write(b);
  m.stop();
  return ok;
}

std::uint8_t i2c_read(Pca9685Model& m, std::uint8_t reg) {
  m.start(0x40, false);
  m.write(reg);
  m.start(0x40, true);  // repeated START
  const std::uint8_t v = m.read();
  m.stop();
  return v;
}

// Channel ch: ON at `on`, OFF at `off` (12-bit counts), via auto-increment from LEDn_ON_L.
Bytes channel(int ch, int on, int off) {
  return {static_cast<std::uint8_t>(kLed0OnL + 4 * ch), static_cast<std::uint8_t>(on & 0xFF),
          static_cast<std::uint8_t>(on >> 8), static_cast<std::uint8_t>(off & 0xFF),
          static_cast<std::uint8_t>(off >> 8)};
}

// Awake at 50 Hz (prescale 121), auto-increment, totem pole, as papilio's driver leaves it.
void init_50hz(Pca9685Model& m) {
  i2c_write(m, {kMode1, kSleep | kAutoIncrement});
  i2c_write(m, {kPreScale, 121});
  i2c_write(m, {kMode1, kAutoIncrement});
  m.advance_us(600);
  i2c_write(m, {kMode1, kRestart | kAutoIncrement});
}

TEST(Pca9685Model, PowerUpValuesAreTheDatasheets) {
  Pca9685Model m;
  EXPECT_EQ(m.reg(kMode1), 0x11);     // Table 5: SLEEP and ALLCALL set
  EXPECT_EQ(m.reg(kMode2), 0x04);     // Table 6: OUTDRV (totem pole)
  EXPECT_EQ(m.reg(kPreScale), 0x1E);  // Table 4: 1Eh, 200 Hz
  EXPECT_EQ(m.reg(kAllCallAdr), 0xE0);
  EXPECT_EQ(m.reg(kLed0OnL + 3), 0x10);  // Table 7: LEDn full OFF
  EXPECT_FALSE(m.running());
  EXPECT_EQ(m.pulse_us(0), 0.0);
  EXPECT_NEAR(m.frame_hz(), 25e6 / (4096.0 * 31.0), 1e-9);  // 196.9 Hz (7.3.5)
}

TEST(Pca9685Model, PrescaleIsWritableOnlyInSleepAndNeverBelowThree) {
  Pca9685Model m;
  EXPECT_TRUE(i2c_write(m, {kPreScale, 121}));  // asleep at power-up
  EXPECT_EQ(m.reg(kPreScale), 121);
  EXPECT_TRUE(i2c_write(m, {kPreScale, 1}));
  EXPECT_EQ(m.reg(kPreScale), kPreScaleMin) << "the hardware forces a minimum of 3 (7.3.5)";
  i2c_write(m, {kMode1, 0x00});  // wake
  EXPECT_TRUE(i2c_write(m, {kPreScale, 30}));
  EXPECT_EQ(m.reg(kPreScale), kPreScaleMin) << "writes are blocked while SLEEP is 0 (Table 4 note [1])";
  EXPECT_EQ(m.stats().prescale_blocked, 1u);
}

TEST(Pca9685Model, AutoIncrementWalksTheRegistersAndRollsOverAfterLed15ToMode1) {
  Pca9685Model m;
  i2c_write(m, {kMode1, kSleep | kAutoIncrement});
  Bytes frame{kLed0OnL};
  for (int i = 0; i < 64; ++i) frame.push_back(static_cast<std::uint8_t>(i));
  frame.push_back(kSleep | kAutoIncrement | kAllCall);  // past 45h: MODE1
  ASSERT_TRUE(i2c_write(m, frame));
  EXPECT_EQ(m.reg(kLed0OnL), 0);
  EXPECT_EQ(m.reg(kLed0OnL + 1), 1);
  EXPECT_EQ(m.reg(kLed15OffH), 63 & 0x1F);  // bits 7:5 of _H registers are read-only zero
  EXPECT_EQ(m.reg(kMode1), kSleep | kAutoIncrement | kAllCall);
  // ALL_LED_ON_L .. PRE_SCALE auto-increments too, then rolls over to MODE1.
  ASSERT_TRUE(i2c_write(m, {kAllLedOnL, 0x00, 0x00, 0x00, 0x10, 100, kSleep | kAutoIncrement}));
  EXPECT_EQ(m.reg(kPreScale), 100);
  EXPECT_EQ(m.reg(kMode1), kSleep | kAutoIncrement);
}

TEST(Pca9685Model, WithoutAutoIncrementEveryByteGoesToTheSameRegister) {
  Pca9685Model m;
  i2c_write(m, {kLed0OnL, 1, 2, 3});
  EXPECT_EQ(m.reg(kLed0OnL), 3);
  EXPECT_EQ(m.reg(kLed0OnL + 1), 0);
}

TEST(Pca9685Model, ReservedRegistersAreNotAcknowledged) {
  Pca9685Model m;
  EXPECT_FALSE(i2c_write(m, {0x46, 0x00}));
  EXPECT_FALSE(m.start(0x41, false)) << "another address";
  EXPECT_EQ(m.stats().reserved_nacks, 1u);
}

TEST(Pca9685Model, APulseLastsItsCountsOfTheOscillatorOverPrescalePlusOne) {
  Pca9685Model m;
  init_50hz(m);
  ASSERT_TRUE(i2c_write(m, channel(3, 0, 307)));
  EXPECT_TRUE(m.running());
  EXPECT_NEAR(m.frame_hz(), 25e6 / (4096.0 * 122.0), 1e-9);      // 50.03 Hz
  EXPECT_NEAR(m.pulse_us(3), 307.0 * 122.0 / 25e6 * 1e6, 1e-9);  // 1498.2 µs
  // The pulse is OFF - ON, also across the period's end.
  i2c_write(m, channel(4, 4000, 211));
  EXPECT_EQ(m.high_counts(4), 307);
  // A calibrated oscillator changes the pulse for the same counts.
  Pca9685Model fast({0x40, 26e6});
  init_50hz(fast);
  i2c_write(fast, channel(3, 0, 307));
  EXPECT_NEAR(fast.pulse_us(3), 307.0 * 122.0 / 26e6 * 1e6, 1e-9);
}

TEST(Pca9685Model, FullOffWinsOverFullOnAndInvertFlipsThePulse) {
  Pca9685Model m;
  init_50hz(m);
  i2c_write(m, {static_cast<std::uint8_t>(kLed0OnL), 0, kFullOnOff, 0, 0});
  EXPECT_EQ(m.high_counts(0), kCounts);
  i2c_write(m, {static_cast<std::uint8_t>(kLed0OnL), 0, kFullOnOff, 0, kFullOnOff});
  EXPECT_EQ(m.high_counts(0), 0);
  i2c_write(m, channel(0, 0, 100));
  i2c_write(m, {kMode2, kOutDrv | kInvert});
  EXPECT_EQ(m.high_counts(0), kCounts - 100);
}

TEST(Pca9685Model, AllLedLoadsEveryChannelAndReadsAsZero) {
  Pca9685Model m;
  init_50hz(m);
  ASSERT_TRUE(i2c_write(m, {kAllLedOnL, 0, 0, 0x33, 0x01}));
  for (int ch = 0; ch < kChannels; ++ch) EXPECT_EQ(m.high_counts(ch), 0x133) << ch;
  EXPECT_EQ(i2c_read(m, kAllLedOffH), 0);
  EXPECT_EQ(i2c_read(m, kLed15OffH), 0x01);
}

TEST(Pca9685Model, OutputsChangeAtTheStopUnlessOchIsSet) {
  Pca9685Model m;
  init_50hz(m);
  m.start(0x40, false);
  for (std::uint8_t b : channel(0, 0, 300)) m.write(b);
  EXPECT_EQ(m.high_counts(0), 0) << "OCH = 0: not before the STOP";
  m.stop();
  EXPECT_EQ(m.high_counts(0), 300);
  i2c_write(m, {kMode2, kOutDrv | kOch});
  m.start(0x40, false);
  for (std::uint8_t b : channel(0, 0, 200)) m.write(b);
  EXPECT_EQ(m.high_counts(0), 200) << "OCH = 1: once all four registers are written";
  m.stop();
}

TEST(Pca9685Model, SleepWithOutputsRunningArmsRestartWhichBringsThemBackAfter500us) {
  Pca9685Model m;
  init_50hz(m);
  i2c_write(m, channel(0, 0, 307));
  ASSERT_GT(m.pulse_us(0), 0.0);
  i2c_write(m, {kMode1, kSleep | kAutoIncrement});
  EXPECT_EQ(m.reg(kMode1) & kRestart, kRestart) << "7.3.1.1: RESTART set when sleeping with outputs on";
  EXPECT_EQ(m.pulse_us(0), 0.0);
  i2c_write(m, {kMode1, kAutoIncrement});  // wake: the outputs stay held
  EXPECT_EQ(m.pulse_us(0), 0.0);
  m.advance_us(100);
  i2c_write(m, {kMode1, kRestart | kAutoIncrement});  // too early: ignored
  EXPECT_EQ(m.stats().early_restarts, 1u);
  EXPECT_EQ(m.pulse_us(0), 0.0);
  m.advance_us(500);
  i2c_write(m, {kMode1, kRestart | kAutoIncrement});
  EXPECT_EQ(m.reg(kMode1) & kRestart, 0) << "writing 1 clears RESTART";
  EXPECT_EQ(m.high_counts(0), 307) << "the PWM registers kept their contents";
}

TEST(Pca9685Model, APwmWriteAndStopAlsoEndsTheRestartHold) {
  Pca9685Model m;
  init_50hz(m);
  i2c_write(m, channel(0, 0, 307));
  i2c_write(m, {kMode1, kSleep | kAutoIncrement});
  i2c_write(m, {kMode1, kAutoIncrement});
  i2c_write(m, channel(0, 0, 250));
  EXPECT_EQ(m.reg(kMode1) & kRestart, 0);
  EXPECT_EQ(m.high_counts(0), 250);
}

}  // namespace
}  // namespace papilio::sim
