#pragma once
// A PCA9685 servo bus as the config describes it ([[bus]] type "pca9685-mcp2221" or
// "pca9685-i2c"): the I2C link, the board's address, its PWM frame rate and oscillator.
#include <cstdint>
#include <memory>
#include <string>

#include "papilio/hal/bus_backend.hpp"
#include "papilio/hal/pca9685/i2c_dev_transport.hpp"
#include "papilio/hal/pca9685/mcp2221_transport.hpp"
#include "papilio/hal/pca9685/protocol.hpp"

namespace papilio::hal::pca9685 {

enum class Link { mcp2221, i2c_dev };

struct BusConfig final : BusBackendConfig {
  std::string name;  ///< the [[bus]] name, for logs
  Link link = Link::mcp2221;
  Mcp2221Settings mcp2221;                 ///< link mcp2221
  I2cDevSettings i2c_dev;                  ///< link i2c_dev
  std::uint8_t address = kDefaultAddress;  ///< 7-bit, 0x40 with the A0..A5 jumpers open
  int channels = kChannels;                ///< channels used, from 0
  double pwm_hz = 50.0;                    ///< the servo frame rate (analog servos 50 Hz; digital ones take up to 333)
  double oscillator_hz = kNominalOscillatorHz;  ///< the chip's oscillator, calibrated (docs/pca9685.md)
  double max_update_hz = 0.0;                   ///< a cap from config; 0: what the link sustains
  double reconnect_min_s = 0.05;                ///< back-off after a lost adapter: doubles from here ...
  double reconnect_max_s = 1.0;                 ///< ... up to here

  int prescale() const { return prescale_for(oscillator_hz, pwm_hz); }
  /// The frame rate the prescale really gives (within one prescale step of pwm_hz).
  double actual_pwm_hz() const { return pwm_hz_for(oscillator_hz, prescale()); }

  // BusBackendConfig
  int channel_count() const override { return channels; }
  /// pca9685::max_update_hz()'s rate.
  double frame_rate_bound_hz() const override;
  /// The frame write's bytes (its register address and four per channel).
  int frame_bytes() const override;
};

/// The transport for `config`'s link (through the port factories, so tests can fake them).
std::unique_ptr<I2cTransport> make_transport(const BusConfig& config);
/// Frames per second the link sustains for one 65-byte frame write, or the config's cap.
double max_update_hz(const BusConfig& config);
/// "pca9685 0x40 on MCP2221A serial 123, 50.0 Hz".
std::string describe(const BusConfig& config);

}  // namespace papilio::hal::pca9685
