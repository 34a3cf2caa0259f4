// The default sculpture (config/sim.toml's joints, in config/pca9685-mcp2221.toml) driven end to
// end through the real config, world builder, control loop and pca9685 backend, with the hidapi
// seam faked by the MCP2221A + PCA9685 models: the servos' pulses are the loop's commands, and
// an unplug mid-run ends in the controlled stop for a lost bus.
#include <gtest/gtest.h>

#include <cmath>

#include "fake_mcp2221.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/hal/pca9685/pca9685_servo_bus.hpp"

namespace papilio::app {
namespace {

using testing::hid::eventually;
using testing::hid::FakeHidPort;
using testing::hid::FakeMcp2221;

struct Sculpture {
  std::shared_ptr<FakeMcp2221> dev = std::make_shared<FakeMcp2221>();
  Settings settings = load_settings(PAPILIO_SOURCE_DIR "/config/pca9685-mcp2221.toml");
  std::unique_ptr<Hardware> world;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<control::ControlLoop> loop;
  Sculpture() {
    hal::pca9685::set_hid_port_factory([d = dev] { return std::make_unique<FakeHidPort>(d); });
    world = std::make_unique<Hardware>(settings, false);  // real time, as for any hardware bus
    model = std::make_unique<flight::FlightModel>(settings.flight);
    loop = std::make_unique<control::ControlLoop>(world->sculpture(*model), settings.safety, settings.limiter);
  }
  ~Sculpture() {
    loop.reset();
    world.reset();
    hal::pca9685::set_hid_port_factory(nullptr);
  }
  hal::pca9685::Pca9685ServoBus& bus() { return dynamic_cast<hal::pca9685::Pca9685ServoBus&>(world->bus(0)); }
};

TEST(Pca9685Sculpture, TheDefaultSculptureFliesThroughTheFakeSeamAndItsPulsesAreTheCommands) {
  Sculpture s;
  ASSERT_EQ(s.settings.buses.size(), 1u);
  ASSERT_EQ(s.settings.joints.size(), 10u);
  std::string error;
  ASSERT_TRUE(s.loop->start(error)) << error;
  // 1.5 s: homing, then flying.
  ASSERT_TRUE(s.loop->run(150));
  const control::TickSample last = s.loop->sample();
  EXPECT_TRUE(last.state == control::SafetyState::running || last.state == control::SafetyState::homing)
      << to_string(last.state);
  // The loop has stopped ticking: once the bus thread has sent the last frame, every joint's
  // channel carries exactly its last command (to the nearest 4.88 µs step).
  ASSERT_TRUE(eventually([&] {
    bool all = true;
    for (std::size_t j = 0; j < s.settings.joints.size(); ++j) {
      const auto& js = s.settings.joints[j];
      const double want = control::to_pulse_us(js, s.settings.calibration[j], last.cmd_deg[j]);
      all = all && std::fabs(s.dev->pulse_us(js.channel) - want) < 2.45;
    }
    return all;
  })) << "the PCA9685's pulses are not the loop's last commands";
  for (int ch = 10; ch < 16; ++ch) EXPECT_EQ(s.dev->pulse_us(ch), 0.0) << "unused channel " << ch;
  const hal::BusHealth h = s.bus().health();
  EXPECT_GT(h.frames_ok, 50u);
  EXPECT_EQ(h.timeouts + h.io_errors + h.protocol_errors, 0u) << s.bus().stats_line();
  // A controlled stop parks the sculpture and switches the outputs off.
  s.loop->request_stop();
  while (s.loop->run(50)) {
  }
  EXPECT_EQ(s.loop->supervisor().state(), control::SafetyState::parked);
  ASSERT_TRUE(eventually([&] { return s.dev->pulse_us(1) == 0.0; }));
}

TEST(Pca9685Sculpture, AnUnplugMidRunIsALostBusAndAControlledStop) {
  Sculpture s;
  std::string error;
  ASSERT_TRUE(s.loop->start(error)) << error;
  ASSERT_TRUE(s.loop->run(100));
  s.dev->unplug();
  // bus_timeout_s (0.25 s) later the loop begins its controlled stop, then parks and ends.
  int ticks = 0;
  while (s.loop->run(10) && ticks < 1000) ticks += 10;
  EXPECT_LT(ticks, 1000) << "the loop never ended";
  EXPECT_EQ(s.loop->supervisor().reason(), control::StopReason::bus_lost);
  EXPECT_EQ(s.loop->lost_bus(), 0);
  EXPECT_EQ(s.loop->supervisor().state(), control::SafetyState::parked);
  EXPECT_GE(s.bus().stats().gone, 1u);
}

}  // namespace
}  // namespace papilio::app
