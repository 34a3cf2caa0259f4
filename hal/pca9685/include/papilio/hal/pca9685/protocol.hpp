#pragma once
// The bytes papilio sends: PCA9685 register writes (NXP PCA9685 product data sheet, Rev. 4) and
// MCP2221A HID reports (Microchip MCP2221A data sheet DS20005565, section 3.1). Pure functions, no
// I/O, so every byte is pinned by tests against the datasheets' tables. (The device models in
// sim/ define the same numbers on their own, from the device's side, so a wrong constant here is
// not mirrored there.)
#include <array>
#include <cstdint>
#include <span>

#include "papilio/hal/servo_bus.hpp"

namespace papilio::hal::pca9685 {

inline constexpr int kChannels = 16;
inline constexpr int kCounts = 4096;  ///< steps per PWM period
inline constexpr double kNominalOscillatorHz = 25e6;
inline constexpr std::uint8_t kDefaultAddress = 0x40;

// Registers (Table 4) and bits (Tables 5-7).
inline constexpr std::uint8_t kMode1 = 0x00, kMode2 = 0x01, kLed0OnL = 0x06, kAllLedOnL = 0xFA, kPreScale = 0xFE;
inline constexpr std::uint8_t kRestart = 0x80, kAutoIncrement = 0x20, kSleep = 0x10;
inline constexpr std::uint8_t kOutDrv = 0x04;   ///< MODE2: totem-pole outputs
inline constexpr std::uint8_t kFullOff = 0x10;  ///< bit 4 of LEDn_OFF_H
inline constexpr int kPreScaleMin = 3, kPreScaleMax = 255;
inline constexpr double kWakeSeconds = 500e-6;  ///< oscillator start-up before RESTART (7.3.1.1)

/// PRE_SCALE for a PWM frame rate: round(oscillator / (4096 x rate)) - 1 (7.3.5, Equation 1),
/// limited to the 3..255 the chip takes.
int prescale_for(double oscillator_hz, double pwm_hz);
/// The frame rate a PRE_SCALE gives: oscillator / (4096 x (prescale + 1)).
double pwm_hz_for(double oscillator_hz, int prescale);
/// One count of the 4096-step period, in µs.
double count_us(double oscillator_hz, int prescale);
/// A pulse width as OFF counts (ON at 0): round(pulse / count), limited to 1..4095.
int counts_for(double pulse_us, double oscillator_hz, int prescale);

/// One register write of the init sequence, and how long to wait after it.
struct InitWrite {
  std::array<std::uint8_t, 2> bytes{};  ///< register, value
  double wait_s = 0.0;
};
/// The init sequence: MODE1 = SLEEP | AI (the oscillator off, so PRE_SCALE may be written),
/// PRE_SCALE, MODE2 = OUTDRV (totem pole, outputs change on STOP), MODE1 = AI (wake), 500 µs,
/// MODE1 = RESTART | AI (restart outputs that were running before the sleep).
std::array<InitWrite, 5> init_sequence(int prescale);

/// The register pointer plus all 16 channels' LEDn_ON_L..LEDn_OFF_H: one I2C write of 65 bytes.
using FrameBytes = std::array<std::uint8_t, 1 + 4 * kChannels>;
/// Encodes `frame`'s first `channels` pulses (ON at count 0, OFF at the pulse's counts); a pulse
/// <= 0, and every channel from `channels` on, is full OFF (no pulse: the servo goes limp).
/// `enabled` false: every channel full OFF.
void encode_frame(const ServoFrame& frame, int channels, double oscillator_hz, int prescale, bool enabled,
                  FrameBytes& out);
/// ALL_LED_OFF_H full OFF, through ALL_LED_ON_L .. ALL_LED_OFF_H (7.3.4): every output off at once.
std::array<std::uint8_t, 5> all_off();

}  // namespace papilio::hal::pca9685

namespace papilio::hal::mcp2221 {

inline constexpr std::uint16_t kVendorId = 0x04D8, kProductId = 0x00DD;
inline constexpr std::size_t kReportSize = 64;  ///< every report, both ways
inline constexpr std::size_t kMaxChunk = 60;    ///< data bytes per I2C write report

// Commands (3.1) and sub-commands of Status/Set Parameters (Table 3-1).
inline constexpr std::uint8_t kStatus = 0x10, kWrite = 0x90, kReadRepeatedStart = 0x93, kWriteNoStop = 0x94,
                              kGetData = 0x40;
inline constexpr std::uint8_t kCancel = 0x10, kSetSpeed = 0x20;
// Replies: byte 1 (Tables 3-2, 3-21), status bytes (Table 3-2), Get I2C Data (Table 3-31).
inline constexpr std::uint8_t kOk = 0x00, kBusy = 0x01, kSpeedSet = 0x20, kGetDataErrorCount = 127;
inline constexpr std::size_t kStateByte = 8, kAckByte = 20;
inline constexpr std::uint8_t kAckFailMask = 0x40;
// Engine states the datasheet leaves untabulated, as the Linux hid-mcp2221 driver decodes them.
inline constexpr std::uint8_t kStateIdle = 0x00, kStateAddressNack = 0x25, kStateReadComplete = 0x55;
/// True for the states hid-mcp2221.c reads as a timeout (start, address, data, stop).
bool is_timeout_state(std::uint8_t state);

using Report = std::array<std::uint8_t, kReportSize>;
/// Status/Set Parameters, optionally cancelling the transfer and setting the speed divider.
Report status_report(bool cancel = false, int divider = -1);
/// The speed divider for `hz`: 12 MHz / hz - 3 (Table 3-1 byte 4), 27 for 400 kHz.
int divider_for(double hz);
/// I2C Write Data (or No STOP): the chunk of `data` from `offset`, at most 60 bytes, with the
/// whole transfer's length (Table 3-20: every chunk carries it) and the 8-bit write address.
Report write_report(std::uint8_t command, std::uint8_t address7, std::span<const std::uint8_t> data,
                    std::size_t offset);
/// I2C Read Data Repeated-START for `length` bytes from the 8-bit read address (Table 3-28).
Report read_report(std::uint8_t address7, std::size_t length);

}  // namespace papilio::hal::mcp2221
