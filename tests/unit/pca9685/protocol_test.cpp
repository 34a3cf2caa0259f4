// Byte-exact encodings of what papilio sends to a PCA9685 (NXP PCA9685 product data sheet Rev. 4)
// and to an MCP2221A (Microchip MCP2221A data sheet DS20005565 section 3.1; table numbers as in
// DS20005292B). Every expected byte below is written out from the datasheets' tables.
#include <gtest/gtest.h>

#include <vector>

#include "papilio/hal/pca9685/protocol.hpp"

namespace papilio::hal {
namespace {

using Bytes = std::vector<std::uint8_t>;

TEST(Pca9685Protocol, PrescaleForFiftyTwoHundredAndThreeHundredThirtyThreeHertz) {
  // 7.3.5, Equation 1: prescale = round(osc / (4096 x rate)) - 1, with the 25 MHz oscillator.
  // 50 Hz: 25e6 / 204800 = 122.07 -> 121 (79h).
  EXPECT_EQ(pca9685::prescale_for(25e6, 50.0), 121);
  // 200 Hz: 30.52 -> 30 (1Eh): the datasheet's own example (Equation 2) and the reset value.
  EXPECT_EQ(pca9685::prescale_for(25e6, 200.0), 30);
  // 333 Hz: 18.33 -> 17 (11h).
  EXPECT_EQ(pca9685::prescale_for(25e6, 333.0), 17);
  // The frame rates they really give.
  EXPECT_NEAR(pca9685::pwm_hz_for(25e6, 121), 50.0288, 1e-4);
  EXPECT_NEAR(pca9685::pwm_hz_for(25e6, 30), 196.8876, 1e-4);
  EXPECT_NEAR(pca9685::pwm_hz_for(25e6, 17), 339.0842, 1e-4);
  // The chip takes 3..255 (7.3.5: "the hardware forces a minimum value ... at 3").
  EXPECT_EQ(pca9685::prescale_for(25e6, 5000.0), 3);
  EXPECT_EQ(pca9685::prescale_for(25e6, 10.0), 255);
  // A calibrated oscillator moves the prescale: 26.5 MHz at 50 Hz -> 128.4 -> 128.
  EXPECT_EQ(pca9685::prescale_for(26.5e6, 50.0), 128);
}

TEST(Pca9685Protocol, PulseCountsRoundToTheNearestStepOfThePeriod) {
  // One count at prescale 121 is 122 / 25 MHz = 4.88 µs; 1500 µs is 307.4 -> 307.
  EXPECT_NEAR(pca9685::count_us(25e6, 121), 4.88, 1e-12);
  EXPECT_EQ(pca9685::counts_for(1500.0, 25e6, 121), 307);
  EXPECT_EQ(pca9685::counts_for(1000.0, 25e6, 121), 205);
  EXPECT_EQ(pca9685::counts_for(2000.0, 25e6, 121), 410);
  EXPECT_EQ(pca9685::counts_for(1e6, 25e6, 121), 4095) << "never a full period";
}

TEST(Pca9685Protocol, InitSequenceIsSleepPrescaleTotemPoleWakeRestart) {
  const auto seq = pca9685::init_sequence(121);
  // MODE1 (00h) = SLEEP | AI (Table 5: bit 4, bit 5), so PRE_SCALE may be written (Table 4 note 1).
  EXPECT_EQ(Bytes(seq[0].bytes.begin(), seq[0].bytes.end()), (Bytes{0x00, 0x30}));
  EXPECT_EQ(Bytes(seq[1].bytes.begin(), seq[1].bytes.end()), (Bytes{0xFE, 0x79}));  // PRE_SCALE = 121
  EXPECT_EQ(Bytes(seq[2].bytes.begin(), seq[2].bytes.end()), (Bytes{0x01, 0x04}));  // MODE2: OUTDRV, OCH = 0
  EXPECT_EQ(Bytes(seq[3].bytes.begin(), seq[3].bytes.end()), (Bytes{0x00, 0x20}));  // wake, AI kept
  EXPECT_GE(seq[3].wait_s, 500e-6) << "7.3.1.1: SLEEP 0 for at least 500 µs before RESTART";
  EXPECT_EQ(Bytes(seq[4].bytes.begin(), seq[4].bytes.end()), (Bytes{0x00, 0xA0}));  // RESTART | AI
}

TEST(Pca9685Protocol, AFrameIsOneWriteFromLed0OnLOfAllSixteenChannels) {
  ServoFrame f;
  f.count = 3;
  f.pulse_us[0] = 1500.0;  // 307 = 0x133
  f.pulse_us[1] = 1000.0;  // 205 = 0xCD
  f.pulse_us[2] = 0.0;     // no pulse
  pca9685::FrameBytes b{};
  pca9685::encode_frame(f, 16, 25e6, 121, true, b);
  ASSERT_EQ(b.size(), 65u);
  // Register pointer LED0_ON_L (06h), then per channel ON_L, ON_H, OFF_L, OFF_H (Table 4).
  const Bytes head(b.begin(), b.begin() + 13);
  EXPECT_EQ(head, (Bytes{0x06, 0x00, 0x00, 0x33, 0x01, 0x00, 0x00, 0xCD, 0x00, 0x00, 0x00, 0x00, 0x10}));
  // Channels without a target: full OFF (LEDn_OFF_H bit 4, Table 7).
  for (int ch = 3; ch < 16; ++ch) EXPECT_EQ(b[static_cast<std::size_t>(4 + 4 * ch)], 0x10) << ch;
  // Fewer channels configured: the rest are off even with a target.
  pca9685::encode_frame(f, 1, 25e6, 121, true, b);
  EXPECT_EQ(b[8], 0x10);
  // Disabled: every channel off.
  pca9685::encode_frame(f, 16, 25e6, 121, false, b);
  EXPECT_EQ(b[4], 0x10);
  EXPECT_EQ(b[3], 0x00);
}

TEST(Pca9685Protocol, AllOffIsAllLedOffHFullOff) {
  const auto b = pca9685::all_off();  // ALL_LED_ON_L (FAh) .. ALL_LED_OFF_H (FDh) bit 4 (7.3.4)
  EXPECT_EQ(Bytes(b.begin(), b.end()), (Bytes{0xFA, 0x00, 0x00, 0x00, 0x10}));
}

TEST(Mcp2221Protocol, StatusCancelAndSpeedReports) {
  // Table 3-1: 10h; byte 2 = 10h cancels; byte 3 = 20h sets the speed, byte 4 the divider.
  const auto s = mcp2221::status_report();
  EXPECT_EQ(s[0], 0x10);
  for (std::size_t i = 1; i < 64; ++i) EXPECT_EQ(s[i], 0) << i;
  const auto c = mcp2221::status_report(true);
  EXPECT_EQ(Bytes(c.begin(), c.begin() + 5), (Bytes{0x10, 0x00, 0x10, 0x00, 0x00}));
  const auto sp = mcp2221::status_report(false, mcp2221::divider_for(400e3));
  EXPECT_EQ(Bytes(sp.begin(), sp.begin() + 5), (Bytes{0x10, 0x00, 0x00, 0x20, 0x1B}));  // 12 MHz / 400 kHz - 3 = 27
  EXPECT_EQ(mcp2221::divider_for(100e3), 0x75);
}

TEST(Mcp2221Protocol, AWriteLongerThanSixtyBytesCarriesTheWholeLengthInEveryChunk) {
  Bytes data(65);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::uint8_t>(0x80 + i);
  // Table 3-20: 90h, length low, length high, 8-bit address (0x40 << 1 = 80h), up to 60 bytes.
  const auto a = mcp2221::write_report(mcp2221::kWrite, 0x40, data, 0);
  EXPECT_EQ(Bytes(a.begin(), a.begin() + 6), (Bytes{0x90, 0x41, 0x00, 0x80, 0x80, 0x81}));
  EXPECT_EQ(a[63], 0x80 + 59);
  const auto b = mcp2221::write_report(mcp2221::kWrite, 0x40, data, 60);
  EXPECT_EQ(Bytes(b.begin(), b.begin() + 10), (Bytes{0x90, 0x41, 0x00, 0x80, 0xBC, 0xBD, 0xBE, 0xBF, 0xC0, 0x00}));
  // 3.1.7: the no-STOP write has the same layout with 94h.
  const Bytes reg{0xFE};
  const auto n = mcp2221::write_report(mcp2221::kWriteNoStop, 0x40, reg, 0);
  EXPECT_EQ(Bytes(n.begin(), n.begin() + 6), (Bytes{0x94, 0x01, 0x00, 0x80, 0xFE, 0x00}));
}

TEST(Mcp2221Protocol, ARepeatedStartReadUsesTheOddAddress) {
  // Table 3-28: 93h, length, 8-bit address with the read bit (0x40 << 1 | 1 = 81h).
  const auto r = mcp2221::read_report(0x40, 1);
  EXPECT_EQ(Bytes(r.begin(), r.begin() + 5), (Bytes{0x93, 0x01, 0x00, 0x81, 0x00}));
  // Timeout states as hid-mcp2221.c reads them; NACK and idle are not timeouts.
  EXPECT_TRUE(mcp2221::is_timeout_state(0x12));
  EXPECT_TRUE(mcp2221::is_timeout_state(0x23));
  EXPECT_TRUE(mcp2221::is_timeout_state(0x44));
  EXPECT_TRUE(mcp2221::is_timeout_state(0x62));
  EXPECT_FALSE(mcp2221::is_timeout_state(0x25));
  EXPECT_FALSE(mcp2221::is_timeout_state(0x00));
}

}  // namespace
}  // namespace papilio::hal
