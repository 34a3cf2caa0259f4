#include "papilio/hal/pca9685/bus_config.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace papilio::hal::pca9685 {

std::unique_ptr<I2cTransport> make_transport(const BusConfig& config) {
  if (config.link == Link::i2c_dev) return std::make_unique<I2cDevTransport>(config.i2c_dev);
  return std::make_unique<Mcp2221Transport>(config.mcp2221);
}

double BusConfig::frame_rate_bound_hz() const { return pca9685::max_update_hz(*this); }

int BusConfig::frame_bytes() const { return static_cast<int>(sizeof(FrameBytes)); }

double max_update_hz(const BusConfig& config) {
  const std::size_t bytes = sizeof(FrameBytes);
  const double frame_s = config.link == Link::i2c_dev ? i2c_dev_write_seconds(config.i2c_dev, bytes)
                                                      : mcp2221_write_seconds(config.mcp2221, bytes);
  const double hz = 1.0 / frame_s;
  return config.max_update_hz > 0.0 ? std::min(hz, config.max_update_hz) : hz;
}

std::string describe(const BusConfig& config) {
  std::string link;
  if (config.link == Link::i2c_dev) {
    link = config.i2c_dev.device;
  } else {
    link = "MCP2221A";
    if (!config.mcp2221.serial.empty()) link += " serial " + config.mcp2221.serial;
    if (!config.mcp2221.path.empty()) link += " " + config.mcp2221.path;
  }
  return fmt::format("pca9685 0x{:02X} on {}, {:.1f} Hz PWM", config.address, link, config.actual_pwm_hz());
}

}  // namespace papilio::hal::pca9685
