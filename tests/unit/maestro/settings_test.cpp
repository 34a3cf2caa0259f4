// The keys of a Maestro [[bus]] (hal/maestro/src/backend.cpp): what they become, and errors that name the
// file, line, key and a fix.
#include <gtest/gtest.h>

#include <fstream>

#include "papilio/app/config/settings.hpp"
#include "papilio/hal/maestro/bus_config.hpp"
#include "process.hpp"

namespace mm = papilio::hal::maestro;
using papilio::app::ConfigError;
using papilio::app::load_settings;

namespace {

// config/maestro-serial.toml with its [[bus]] table's lines replaced by `bus`.
std::string with_bus(const std::string& example, const std::string& bus) {
  const std::string text = papilio::testing::read_file(std::string(PAPILIO_SOURCE_DIR) + "/config/" + example);
  const auto start = text.find("\n[[bus]]\n") + 1;
  const auto end = text.find("\n[[joint]]\n") + 1;
  return text.substr(0, start) + bus + "\n" + text.substr(end);
}

std::string error_of(const std::string& text) {
  papilio::testing::TempDir dir;
  const auto p = dir / "m.toml";
  std::ofstream(p) << text;
  try {
    load_settings(p.string());
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(MaestroSettings, TheExamplesLoad) {
  const auto usb = load_settings(PAPILIO_SOURCE_DIR "/config/maestro-usb.toml");
  ASSERT_EQ(usb.buses.size(), 1u);
  ASSERT_TRUE(usb.buses[0].config_as<mm::BusConfig>());
  const mm::BusConfig& u = *usb.buses[0].config_as<mm::BusConfig>();
  EXPECT_EQ(u.link, mm::Link::usb);
  EXPECT_EQ(u.model, mm::Model::mini12);
  EXPECT_EQ(u.channels, 10);
  EXPECT_DOUBLE_EQ(u.serial_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(usb.buses[0].config->frame_rate_bound_hz(), 50.0);  // the rate `papilio check` shows
  const auto ser = load_settings(PAPILIO_SOURCE_DIR "/config/maestro-serial.toml");
  const mm::BusConfig& s = *ser.buses[0].config_as<mm::BusConfig>();
  EXPECT_EQ(s.link, mm::Link::serial);
  EXPECT_EQ(s.device, "/dev/ttyACM0");
  EXPECT_EQ(s.device_number, -1);  // compact protocol
  EXPECT_EQ(s.baud, 115200);
}

TEST(MaestroSettings, ErrorsNameTheKeyAndTheFix) {
  struct Row {
    const char* bus;
    const char* want;
  };
  const Row rows[] = {
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-serial\"\ndevice = \"/dev/ttyACM0\"\nchannels = 10\n",
       "[bus \"servos\"] model: is missing: the serial port cannot tell which Maestro it is. Fix: model = one of micro6"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-usb\"\nmodel = \"micro6\"\nchannels = 10\n", "channels"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-usb\"\nmodel = \"mini16\"\nchannels = 10\n", "model"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-serial\"\nmodel = \"mini12\"\nchannels = 10\n",
       "device: is missing. Fix: the Maestro's command port"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-serial\"\nmodel = \"mini12\"\nchannels = 10\ndevice = \"/dev/x\"\n"
       "device_number = 3\n",
       "device_number: is set, but protocol is \"compact\""},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-usb\"\nchannels = 10\nserial_timeout_ms = 40\n",
       "serial_timeout_ms: 40 ms would trip on a single lost reply (2 tries of response_timeout_ms plus a servo period = 120 ms). Fix: serial_timeout_ms = 250"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-usb\"\nchannels = 10\nacceleration = 300\n", "acceleration"},
      {"[[bus]]\nname = \"servos\"\ntype = \"maestro-usb\"\nchannels = 10\nserial_numbr = \"1\"\n",
       "did you mean \"serial_number\""},
  };
  for (const Row& r : rows) {
    const std::string e = error_of(with_bus("maestro-usb.toml", r.bus));
    EXPECT_NE(e.find(r.want), std::string::npos) << "want \"" << r.want << "\" in: " << e;
    EXPECT_NE(e.find("m.toml:"), std::string::npos) << e;  // the file and line
  }
}
