#include "papilio/hal/pca9685/protocol.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::hal::pca9685 {

int prescale_for(double oscillator_hz, double pwm_hz) {
  const long p = std::lround(oscillator_hz / (static_cast<double>(kCounts) * pwm_hz)) - 1;
  return static_cast<int>(std::clamp<long>(p, kPreScaleMin, kPreScaleMax));
}

double pwm_hz_for(double oscillator_hz, int prescale) {
  return oscillator_hz / (static_cast<double>(kCounts) * (static_cast<double>(prescale) + 1.0));
}

double count_us(double oscillator_hz, int prescale) {
  return (static_cast<double>(prescale) + 1.0) / oscillator_hz * 1e6;
}

int counts_for(double pulse_us, double oscillator_hz, int prescale) {
  const long c = std::lround(pulse_us / count_us(oscillator_hz, prescale));
  return static_cast<int>(std::clamp<long>(c, 1, kCounts - 1));
}

std::array<InitWrite, 5> init_sequence(int prescale) {
  return {{{{kMode1, kSleep | kAutoIncrement}, 0.0},
           {{kPreScale, static_cast<std::uint8_t>(std::clamp(prescale, kPreScaleMin, kPreScaleMax))}, 0.0},
           {{kMode2, kOutDrv}, 0.0},
           {{kMode1, kAutoIncrement}, 2.0 * kWakeSeconds},  // twice the datasheet's 500 µs, to be sure
           {{kMode1, kRestart | kAutoIncrement}, 0.0}}};
}

void encode_frame(const ServoFrame& frame, int channels, double oscillator_hz, int prescale, bool enabled,
                  FrameBytes& out) {
  out[0] = kLed0OnL;
  for (int ch = 0; ch < kChannels; ++ch) {
    const auto b = static_cast<std::size_t>(1 + 4 * ch);
    const double us = ch < channels && ch < frame.count ? frame.pulse_us[static_cast<std::size_t>(ch)] : 0.0;
    out[b] = 0;      // LEDn_ON_L: the pulse starts at count 0
    out[b + 1] = 0;  // LEDn_ON_H
    if (!enabled || !(us > 0.0)) {
      out[b + 2] = 0;
      out[b + 3] = kFullOff;
      continue;
    }
    const int off = counts_for(us, oscillator_hz, prescale);
    out[b + 2] = static_cast<std::uint8_t>(off & 0xFF);
    out[b + 3] = static_cast<std::uint8_t>(off >> 8);
  }
}

std::array<std::uint8_t, 5> all_off() { return {kAllLedOnL, 0x00, 0x00, 0x00, kFullOff}; }

}  // namespace papilio::hal::pca9685

namespace papilio::hal::mcp2221 {

bool is_timeout_state(std::uint8_t s) { return s == 0x12 || s == 0x23 || s == 0x44 || s == 0x62; }

int divider_for(double hz) { return std::clamp(static_cast<int>(std::lround(12e6 / hz)) - 3, 0, 255); }

Report status_report(bool cancel, int divider) {
  Report r{};
  r[0] = kStatus;
  if (cancel) r[2] = kCancel;
  if (divider >= 0) {
    r[3] = kSetSpeed;
    r[4] = static_cast<std::uint8_t>(divider);
  }
  return r;
}

Report write_report(std::uint8_t command, std::uint8_t address7, std::span<const std::uint8_t> data,
                    std::size_t offset) {
  Report r{};
  r[0] = command;
  r[1] = static_cast<std::uint8_t>(data.size() & 0xFF);
  r[2] = static_cast<std::uint8_t>((data.size() >> 8) & 0xFF);
  r[3] = static_cast<std::uint8_t>(address7 << 1);
  const std::size_t n = std::min(kMaxChunk, data.size() - std::min(offset, data.size()));
  std::copy_n(data.begin() + static_cast<std::ptrdiff_t>(offset), n, r.begin() + 4);
  return r;
}

Report read_report(std::uint8_t address7, std::size_t length) {
  Report r{};
  r[0] = kReadRepeatedStart;
  r[1] = static_cast<std::uint8_t>(length & 0xFF);
  r[2] = static_cast<std::uint8_t>((length >> 8) & 0xFF);
  r[3] = static_cast<std::uint8_t>((address7 << 1) | 1);
  return r;
}

}  // namespace papilio::hal::mcp2221
