#include "papilio/sim/pca9685_model.hpp"

#include <algorithm>

namespace papilio::sim {

using namespace pca9685;

namespace {
bool is_pwm(std::uint8_t a) { return (a >= kLed0OnL && a <= kLed15OffH) || (a >= kAllLedOnL && a <= kAllLedOffH); }
bool is_reserved(std::uint8_t a) { return a > kLed15OffH && a < kAllLedOnL; }
// Bits 7:5 of the _H registers are reserved and read as zero (Table 7).
std::uint8_t mask_for(std::size_t index, std::uint8_t v) {
  return (index % 2 == 1) ? static_cast<std::uint8_t>(v & 0x1F) : v;
}
}  // namespace

Pca9685Model::Pca9685Model(Pca9685ModelParams params) : params_(params) {
  // Power-up: every output full OFF (LEDn_OFF_H bit 4 = 1, Table 7).
  for (int ch = 0; ch < kChannels; ++ch) led_[static_cast<std::size_t>(4 * ch + 3)] = kFullOnOff;
  live_ = led_;
}

bool Pca9685Model::start(std::uint8_t address7, bool read) {
  const bool all_call = (mode1_ & kAllCall) != 0 && address7 == (addrs_[3] >> 1);
  if (address7 != params_.address && !all_call) {
    selected_ = false;  // a START for someone else ends our part in any transfer
    return false;
  }
  selected_ = true;
  reading_ = read;
  if (!read) have_pointer_ = false;  // the first byte written is the control register (7.2)
  return true;
}

std::uint8_t Pca9685Model::next(std::uint8_t p) const {
  if ((mode1_ & kAutoIncrement) == 0) return p;
  if (p == kLed15OffH || p >= kPreScale) return 0;  // Table 4 remark: roll over to MODE1
  return static_cast<std::uint8_t>(p + 1);
}

bool Pca9685Model::write(std::uint8_t byte) {
  if (!selected_ || reading_) return false;
  if (!have_pointer_) {
    if (is_reserved(byte)) {
      ++stats_.reserved_nacks;
      return false;
    }
    pointer_ = byte;
    have_pointer_ = true;
    return true;
  }
  const bool ok = store(pointer_, byte);
  pointer_ = next(pointer_);
  return ok;
}

std::uint8_t Pca9685Model::read() {
  if (!selected_) return 0xFF;  // nobody drives SDA
  const std::uint8_t v = reg(pointer_);
  pointer_ = next(pointer_);
  return v;
}

void Pca9685Model::stop() {
  if (!selected_) return;
  ++stats_.transactions;
  // OCH = 0: the outputs change at the STOP (Table 6), and a PWM write plus STOP ends a restart hold.
  if (pwm_written_ && (mode2_ & kOch) == 0) latch_outputs();
  selected_ = false;
  pwm_written_ = false;
  written_mask_.fill(0);
}

void Pca9685Model::latch_outputs() {
  live_ = led_;
  held_ = false;
  mode1_ = static_cast<std::uint8_t>(mode1_ & ~kRestart);
  ++stats_.output_updates;
}

bool Pca9685Model::store(std::uint8_t a, std::uint8_t v) {
  if (a == kMode1) {
    const bool was_asleep = (mode1_ & kSleep) != 0;
    const bool asleep = (v & kSleep) != 0;
    std::uint8_t restart = mode1_ & kRestart;
    if (!was_asleep && asleep) {
      // Going to sleep with outputs running arms a restart; either way the outputs stop (7.3.1.1).
      bool active = false;
      for (int ch = 0; ch < kChannels; ++ch) active = active || high_counts(ch) > 0;
      if (active && !held_) restart = kRestart;
      held_ = true;
    }
    if (was_asleep && !asleep) woke_us_ = now_us_;
    if ((v & kRestart) != 0 && !asleep) {
      if (now_us_ - woke_us_ < kWakeUs) {
        ++stats_.early_restarts;  // the oscillator has not settled: the chip ignores it
      } else if (restart != 0) {
        restart = 0;  // writing 1 clears RESTART and the held outputs run again
        held_ = false;
      }
    }
    // EXTCLK is sticky: only a power cycle or software reset clears it (Table 5).
    mode1_ = static_cast<std::uint8_t>((v & ~kRestart) | (mode1_ & kExtClk) | restart);
    return true;
  }
  if (a == kMode2) {
    mode2_ = static_cast<std::uint8_t>(v & 0x1F);
    return true;
  }
  if (a >= kSubAdr1 && a <= kAllCallAdr) {
    addrs_[static_cast<std::size_t>(a - kSubAdr1)] = v;
    return true;
  }
  if (is_pwm(a)) {
    pwm_written_ = true;
    if (a <= kLed15OffH) {
      const auto i = static_cast<std::size_t>(a - kLed0OnL);
      led_[i] = mask_for(i, v);
      if ((mode2_ & kOch) != 0) {
        // OCH = 1: a channel changes once all four of its registers are written.
        auto& m = written_mask_[i / 4];
        m = static_cast<std::uint8_t>(m | (1u << (i % 4)));
        if (m == 0x0F) {
          for (std::size_t k = 0; k < 4; ++k) live_[i / 4 * 4 + k] = led_[i / 4 * 4 + k];
          m = 0;
          held_ = false;
          mode1_ = static_cast<std::uint8_t>(mode1_ & ~kRestart);
          ++stats_.output_updates;
        }
      }
    } else {
      // ALL_LED_*: loads the same byte into every channel's register (7.3.4).
      const auto k = static_cast<std::size_t>(a - kAllLedOnL);
      for (int ch = 0; ch < kChannels; ++ch) led_[static_cast<std::size_t>(4 * ch) + k] = mask_for(k, v);
      if ((mode2_ & kOch) != 0 && k == 3) latch_outputs();
    }
    return true;
  }
  if (a == kPreScale) {
    if ((mode1_ & kSleep) == 0) {
      ++stats_.prescale_blocked;  // writes are blocked while the oscillator runs (Table 4 note [1])
    } else {
      prescale_ = std::max(v, kPreScaleMin);
    }
    return true;
  }
  if (a == kTestMode) {
    test_mode_ = v;
    return true;
  }
  ++stats_.reserved_nacks;
  return false;
}

std::uint8_t Pca9685Model::reg(std::uint8_t a) const {
  if (a == kMode1) return mode1_;
  if (a == kMode2) return mode2_;
  if (a >= kSubAdr1 && a <= kAllCallAdr) return addrs_[static_cast<std::size_t>(a - kSubAdr1)];
  if (a >= kLed0OnL && a <= kLed15OffH) return led_[static_cast<std::size_t>(a - kLed0OnL)];
  if (a == kPreScale) return prescale_;
  if (a == kTestMode) return test_mode_;
  return 0;  // ALL_LED_* read as zero; reserved registers
}

bool Pca9685Model::running() const { return (mode1_ & kSleep) == 0 && !held_; }

double Pca9685Model::frame_hz() const {
  return params_.oscillator_hz / (static_cast<double>(kCounts) * (static_cast<double>(prescale_) + 1.0));
}

int Pca9685Model::high_counts(int ch) const {
  if (ch < 0 || ch >= kChannels || !running()) return 0;
  const auto b = static_cast<std::size_t>(4 * ch);
  const int on = live_[b] | ((live_[b + 1] & 0x0F) << 8);
  const int off = live_[b + 2] | ((live_[b + 3] & 0x0F) << 8);
  int counts = 0;
  if ((live_[b + 3] & kFullOnOff) != 0) counts = 0;  // full OFF wins over full ON (Table 7)
  else if ((live_[b + 1] & kFullOnOff) != 0) counts = kCounts;
  else counts = ((off - on) % kCounts + kCounts) % kCounts;  // ON == OFF: no pulse
  if ((mode2_ & kInvert) != 0) counts = kCounts - counts;
  return counts;
}

double Pca9685Model::pulse_us(int ch) const {
  return static_cast<double>(high_counts(ch)) * (static_cast<double>(prescale_) + 1.0) / params_.oscillator_hz * 1e6;
}

}  // namespace papilio::sim
