// The [[bus]] types "pca9685-mcp2221" and "pca9685-i2c" (docs/pca9685.md): the keys of a PCA9685
// [[bus]] (the board's address, channels, PWM frame rate and oscillator, and its I2C link, an
// MCP2221A through hidapi or a kernel /dev/i2c-N), read through configfile's bounded getters so
// every error names the file, line, key and a fix, and the factory of its Pca9685ServoBus.
#include "papilio/hal/pca9685/backend.hpp"

#include <fmt/format.h>

#include "papilio/hal/pca9685/bus_config.hpp"
#include "papilio/hal/pca9685/pca9685_servo_bus.hpp"

namespace papilio::hal::pca9685 {

namespace {

using configfile::ConfigSection;
namespace pc = hal::pca9685;

std::shared_ptr<const BusBackendConfig> read_bus(ConfigSection& s, const std::string& bus_name, std::string_view type) {
  const bool hid = type == "pca9685-mcp2221";
  auto c = std::make_shared<pc::BusConfig>();
  c->name = bus_name;
  c->link = hid ? pc::Link::mcp2221 : pc::Link::i2c_dev;
  // 7-bit addresses 0x40..0x7F are the PCA9685's (A5..A0 jumpers); 0x70 is its LED All Call.
  c->address = static_cast<std::uint8_t>(s.get_int("address", pc::kDefaultAddress, 0x40, 0x7F));
  if (c->address == 0x70)
    s.fail("address", "0x70 is the PCA9685's LED All Call address, which every board answers. Fix: set the board's "
                      "A0-A5 jumpers to another address");
  c->channels = static_cast<int>(s.get_int("channels", pc::kChannels, 1, pc::kChannels));
  // 7.3.5: 24 Hz (PRE_SCALE 255) to 1526 Hz (PRE_SCALE 3) at 25 MHz.
  c->pwm_hz = s.get_double("pwm_hz", c->pwm_hz, 24.0, 1526.0, "Hz");
  if (1e6 / c->pwm_hz < 2600.0)
    s.fail("pwm_hz", fmt::format("{:g} Hz leaves a period of {:.0f} µs, too short for a servo pulse of up to 2.5 ms. "
                                 "Fix: 50 for analog servos, up to 333 for digital ones",
                                 c->pwm_hz, 1e6 / c->pwm_hz));
  // The datasheet's internal oscillator is "25 MHz"; real chips sit a few percent off.
  c->oscillator_hz = s.get_double("oscillator_hz", c->oscillator_hz, 20e6, 30e6, "Hz");
  c->max_update_hz = s.get_optional_double("max_update_hz", 1.0, 10000.0, "Hz").value_or(0.0);
  c->reconnect_min_s = s.get_double("reconnect_min_s", c->reconnect_min_s, 0.001, 10.0, "s");
  c->reconnect_max_s = s.get_double("reconnect_max_s", c->reconnect_max_s, c->reconnect_min_s, 60.0, "s");
  if (hid) {
    if (s.has("device"))
      s.fail("device", "is for type \"pca9685-i2c\". Fix: pick the MCP2221A by serial (or hidraw), or set type = "
                       "\"pca9685-i2c\"");
    pc::Mcp2221Settings& m = c->mcp2221;
    m.serial = s.get_string("serial", "");
    m.path = s.get_string("hidraw", "");
    if (!m.serial.empty() && !m.path.empty())
      s.fail("hidraw", "and serial both pick the MCP2221A. Fix: keep one (serial survives re-plugging)");
    // The MCP2221A runs its I2C master at up to 400 kHz (its datasheet's features list).
    m.i2c_hz = s.get_double("i2c_hz", m.i2c_hz, 47e3, 400e3, "Hz");
    m.reply_timeout_s = s.get_double("reply_timeout_s", m.reply_timeout_s, 0.005, 5.0, "s");
    m.transfer_timeout_s = s.get_double("transfer_timeout_s", m.transfer_timeout_s, 0.001, 5.0, "s");
    m.retries = static_cast<int>(s.get_int("retries", m.retries, 0, 10));
    m.busy_retries = static_cast<int>(s.get_int("busy_retries", m.busy_retries, 0, 100));
  } else {
    pc::I2cDevSettings& d = c->i2c_dev;
    if (!s.has("device"))
      s.fail("device", "is missing. Fix: the adapter's node, e.g. device = \"/dev/i2c-1\" (i2cdetect -l lists them)");
    d.device = s.get_string("device", d.device);
    if (d.device.rfind("/dev/", 0) != 0)
      s.fail("device", fmt::format("\"{}\" is not a device path. Fix: e.g. device = \"/dev/i2c-1\"", d.device));
    d.bus_hz = s.get_double("bus_hz", d.bus_hz, 10e3, 1e6, "Hz");
    d.retries = static_cast<int>(s.get_int("retries", d.retries, 0, 10));
  }
  return c;
}

}  // namespace

void register_backends(BusBackendRegistry& registry) {
  const auto make = make_bus_from<Pca9685ServoBus, pc::BusConfig>;
  registry.add({"pca9685-mcp2221", "a PCA9685 servo board on an MCP2221A USB-to-I2C bridge (hidapi)", "PCA9685",
                read_bus, make});
  registry.add({"pca9685-i2c", "a PCA9685 servo board on a kernel I2C adapter (/dev/i2c-N)", "PCA9685", read_bus,
                make});
}

}  // namespace papilio::hal::pca9685
