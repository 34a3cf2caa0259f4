// The [[bus]] keys of types "pca9685-mcp2221" and "pca9685-i2c": values reach the backend's
// config, and bad input is an error that names the file, line, key and a fix.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <string>

#include "papilio/app/config/settings.hpp"
#include "papilio/hal/pca9685/bus_config.hpp"

namespace papilio::app {
namespace {

// config/pca9685-mcp2221.toml with its [[bus]] replaced by `bus`, in a temporary file.
class Config {
 public:
  explicit Config(const std::string& bus) {
    std::ifstream in(PAPILIO_SOURCE_DIR "/config/pca9685-mcp2221.toml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    // The table at the start of a line (the header comment names [[bus]] too), up to the next one.
    const auto from = text.find("\n[[bus]]");
    const auto to = text.find("\n[", from + 1);
    text.replace(from, to - from, "\n" + bus + "\n");
    path_ = std::filesystem::temp_directory_path() / ("papilio-pca9685-" + std::to_string(::getpid()) + ".toml");
    std::ofstream(path_) << text;
  }
  ~Config() { std::filesystem::remove(path_); }
  std::string path() const { return path_.string(); }
  /// The ConfigError's message, or "" when the config loads.
  std::string error() const {
    try {
      load_settings(path());
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  }

 private:
  std::filesystem::path path_;
};

TEST(Pca9685Settings, TheKeysReachTheBackend) {
  Config c("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\naddress = 0x41\nchannels = 12\npwm_hz = 200\n"
           "oscillator_hz = 25600000\nserial = \"0001234\"\ni2c_hz = 200000\nretries = 4");
  const Settings s = load_settings(c.path());
  ASSERT_EQ(s.buses.size(), 1u);
  const BusSettings& b = s.buses[0];
  const auto* pc = b.config_as<hal::pca9685::BusConfig>();
  ASSERT_TRUE(pc) << "the pca9685 backend read it";
  EXPECT_EQ(b.channels, 12);
  EXPECT_EQ(pc->link, hal::pca9685::Link::mcp2221);
  EXPECT_EQ(pc->address, 0x41);
  EXPECT_EQ(pc->prescale(), 30);  // round(25.6 MHz / (4096 x 200)) - 1
  EXPECT_EQ(pc->mcp2221.serial, "0001234");
  EXPECT_EQ(pc->mcp2221.i2c_hz, 200000.0);
  EXPECT_EQ(pc->mcp2221.retries, 4);
  EXPECT_NEAR(b.config->frame_rate_bound_hz(), hal::pca9685::max_update_hz(*pc), 1e-9) << "what papilio check shows";
  Config i("[[bus]]\nname = \"servos\"\ntype = \"pca9685-i2c\"\ndevice = \"/dev/i2c-3\"\nbus_hz = 400000");
  const Settings t = load_settings(i.path());
  const auto* ti = t.buses[0].config_as<hal::pca9685::BusConfig>();
  ASSERT_TRUE(ti);
  EXPECT_EQ(ti->link, hal::pca9685::Link::i2c_dev);
  EXPECT_EQ(ti->i2c_dev.device, "/dev/i2c-3");
}

TEST(Pca9685Settings, BadInputNamesTheFileTheLineTheKeyAndAFix) {
  Config wrong_link("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\ndevice = \"/dev/i2c-1\"");
  std::string e = wrong_link.error();
  EXPECT_NE(e.find(wrong_link.path()), std::string::npos) << e;
  EXPECT_NE(e.find("device"), std::string::npos) << e;
  EXPECT_NE(e.find("Fix:"), std::string::npos) << e;
  const std::string at_line = wrong_link.path() + ":";
  EXPECT_TRUE(e.size() > at_line.size() && e.find(at_line) != std::string::npos &&
              std::isdigit(static_cast<unsigned char>(e[e.find(at_line) + at_line.size()])))
      << "a line number after the file: " << e;

  Config no_device("[[bus]]\nname = \"servos\"\ntype = \"pca9685-i2c\"");
  e = no_device.error();
  EXPECT_NE(e.find("is missing"), std::string::npos) << e;
  EXPECT_NE(e.find("/dev/i2c-1"), std::string::npos) << e;

  Config too_fast("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\npwm_hz = 500");
  e = too_fast.error();
  EXPECT_NE(e.find("pwm_hz"), std::string::npos) << e;
  EXPECT_NE(e.find("333"), std::string::npos) << e;

  Config all_call("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\naddress = 0x70");
  EXPECT_NE(all_call.error().find("All Call"), std::string::npos) << all_call.error();

  Config typo("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\noscilator_hz = 25000000");
  e = typo.error();
  EXPECT_NE(e.find("did you mean \"oscillator_hz\""), std::string::npos) << e;

  Config too_many("[[bus]]\nname = \"servos\"\ntype = \"pca9685-mcp2221\"\nchannels = 17");
  EXPECT_NE(too_many.error().find("channels"), std::string::npos) << too_many.error();
}

}  // namespace
}  // namespace papilio::app
