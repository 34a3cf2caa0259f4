#pragma once
// An NXP PCA9685 16-channel 12-bit PWM controller as an I2C register model (NXP PCA9685 product
// data sheet, Rev. 4, section 7.3 "Register definitions"), and the servo pulse each output makes.
//
// - Registers (Table 4): MODE1 00h, MODE2 01h, SUBADR1..3 02h-04h, ALLCALLADR 05h, LEDn_ON_L/H and
//   LEDn_OFF_L/H at 06h + 4n, ALL_LED_ON/OFF_L/H FAh-FDh (write only, read as zero), PRE_SCALE FEh,
//   TestMode FFh. Addresses 46h-F9h are reserved and not acknowledged.
// - The first byte after the address is the control register (7.2); with MODE1 AI set the pointer
//   moves on after each byte: past 45h (LED15_OFF_H) to 00h, and FAh-FEh on to 00h (Table 4 remark).
// - PRE_SCALE is writable only while MODE1 SLEEP is 1 (Table 4 note [1]); the hardware forces a
//   minimum of 3 (7.3.5). Frame rate = oscillator / (4096 x (PRE_SCALE + 1)) (7.3.5, Equation 1).
// - Restart (7.3.1.1): going to SLEEP with outputs running sets RESTART; after SLEEP is cleared
//   the outputs stay off until RESTART is written with 1 (at least 500 µs after waking) or a PWM
//   register is written and a STOP follows (OCH = 0), and the PWM registers keep their contents.
// - Outputs (7.3.3): a pulse from count LEDn_ON to LEDn_OFF of the 4096-count period; bit 4 of
//   LEDn_ON_H is full ON, bit 4 of LEDn_OFF_H full OFF (full OFF wins). With MODE2 OCH = 0 (the
//   default) new values take effect at the STOP, else when all four registers are written.
// - The oscillator frequency is a parameter: a real chip's internal one is "25 MHz" within a few
//   percent, which is why papilio's driver lets the user calibrate it.
#include <array>
#include <cstdint>

#include "papilio/sim/mcp2221_model.hpp"

namespace papilio::sim {

namespace pca9685 {

inline constexpr int kChannels = 16;
inline constexpr int kCounts = 4096;  ///< steps per PWM period (12 bits)

// Registers (Table 4).
inline constexpr std::uint8_t kMode1 = 0x00;
inline constexpr std::uint8_t kMode2 = 0x01;
inline constexpr std::uint8_t kSubAdr1 = 0x02;
inline constexpr std::uint8_t kAllCallAdr = 0x05;
inline constexpr std::uint8_t kLed0OnL = 0x06;  ///< LEDn_ON_L at kLed0OnL + 4n, then ON_H, OFF_L, OFF_H
inline constexpr std::uint8_t kLed15OffH = 0x45;
inline constexpr std::uint8_t kAllLedOnL = 0xFA;
inline constexpr std::uint8_t kAllLedOffH = 0xFD;
inline constexpr std::uint8_t kPreScale = 0xFE;
inline constexpr std::uint8_t kTestMode = 0xFF;

// MODE1 bits (Table 5).
inline constexpr std::uint8_t kRestart = 0x80;
inline constexpr std::uint8_t kExtClk = 0x40;
inline constexpr std::uint8_t kAutoIncrement = 0x20;
inline constexpr std::uint8_t kSleep = 0x10;
inline constexpr std::uint8_t kAllCall = 0x01;
// MODE2 bits (Table 6).
inline constexpr std::uint8_t kInvert = 0x10;
inline constexpr std::uint8_t kOch = 0x08;     ///< 1: outputs change on ACK; 0: on STOP
inline constexpr std::uint8_t kOutDrv = 0x04;  ///< 1: totem pole; 0: open drain
// LEDn_ON_H / LEDn_OFF_H bit 4 (Table 7).
inline constexpr std::uint8_t kFullOnOff = 0x10;

inline constexpr std::uint8_t kMode1Default = kSleep | kAllCall;  ///< 11h after power-up
inline constexpr std::uint8_t kMode2Default = kOutDrv;            ///< 04h
inline constexpr std::uint8_t kPreScaleDefault = 0x1E;            ///< 200 Hz at 25 MHz
inline constexpr std::uint8_t kPreScaleMin = 3;
inline constexpr double kOscillatorHz = 25e6;  ///< the nominal internal oscillator
inline constexpr double kWakeUs = 500.0;       ///< oscillator start-up before RESTART (7.3.1.1)

}  // namespace pca9685

struct Pca9685ModelParams {
  std::uint8_t address = 0x40;  ///< 7-bit; 0x40 with A0..A5 low
  double oscillator_hz = pca9685::kOscillatorHz;
};

/// What the model counts, for tests.
struct Pca9685Stats {
  std::uint64_t transactions = 0;      ///< addressed transfers that ended (STOP)
  std::uint64_t prescale_blocked = 0;  ///< PRE_SCALE writes refused because SLEEP was 0
  std::uint64_t early_restarts = 0;    ///< RESTART written less than 500 µs after waking (ignored)
  std::uint64_t reserved_nacks = 0;    ///< writes to reserved registers, not acknowledged
  std::uint64_t output_updates = 0;    ///< times the outputs took new PWM values
};

class Pca9685Model final : public I2cTarget {
 public:
  explicit Pca9685Model(Pca9685ModelParams params = {});

  bool start(std::uint8_t address7, bool read) override;
  bool write(std::uint8_t byte) override;
  std::uint8_t read() override;
  void stop() override;

  /// Lets time pass (the oscillator start-up after SLEEP is cleared needs 500 µs).
  void advance_us(double us) { now_us_ += us; }

  /// A register as the master would read it.
  std::uint8_t reg(std::uint8_t address) const;
  /// True while the oscillator runs and the outputs are not held for a restart.
  bool running() const;
  /// The output period's frequency: oscillator / (4096 x (PRE_SCALE + 1)).
  double frame_hz() const;
  /// The pulse on channel `ch` in µs: 0 when off, full off, asleep or held; the whole period when
  /// full on. Uses the values the outputs have taken (after the STOP, with OCH = 0).
  double pulse_us(int ch) const;
  /// The high time of channel `ch` in counts (0..4096), as above.
  int high_counts(int ch) const;
  /// MODE2 OUTDRV: totem-pole outputs (what servo boards need).
  bool totem_pole() const { return (mode2_ & pca9685::kOutDrv) != 0; }
  const Pca9685ModelParams& params() const { return params_; }
  const Pca9685Stats& stats() const { return stats_; }

 private:
  bool store(std::uint8_t address, std::uint8_t value);
  void latch_outputs();
  std::uint8_t next(std::uint8_t pointer) const;

  Pca9685ModelParams params_;
  std::uint8_t mode1_ = pca9685::kMode1Default;
  std::uint8_t mode2_ = pca9685::kMode2Default;
  std::array<std::uint8_t, 4> addrs_{0xE2, 0xE4, 0xE8, 0xE0};  ///< SUBADR1..3, ALLCALLADR (Table 4)
  std::array<std::uint8_t, 4 * pca9685::kChannels> led_{};     ///< LEDn_ON_L .. LEDn_OFF_H
  std::array<std::uint8_t, 4 * pca9685::kChannels> live_{};    ///< what the outputs run on
  std::uint8_t prescale_ = pca9685::kPreScaleDefault;
  std::uint8_t test_mode_ = 0;
  bool held_ = false;       ///< outputs held off after SLEEP until a restart or a PWM write
  double woke_us_ = -1e12;  ///< when SLEEP was last cleared
  double now_us_ = 0.0;
  // The I2C transaction in progress.
  bool selected_ = false;
  bool reading_ = false;
  bool have_pointer_ = false;
  std::uint8_t pointer_ = 0;
  bool pwm_written_ = false;                                     ///< a PWM register was written in this transaction
  std::array<std::uint8_t, pca9685::kChannels> written_mask_{};  ///< OCH = 1: registers written per channel
  Pca9685Stats stats_{};
};

}  // namespace papilio::sim
