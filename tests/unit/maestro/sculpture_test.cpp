// The default sculpture (config/maestro-usb.toml: sim.toml's ten joints on a Mini Maestro 12)
// driven end to end through the real config, world builder, control loop and Maestro USB backend,
// with libusb replaced by the fake seam whose device is the sim/ Maestro model: the Maestro's
// targets are the loop's commands, and an unplug mid-run ends in the controlled stop for a lost bus.
#include <gtest/gtest.h>

#include <cmath>

#include "fake_usb.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/hal/maestro/maestro_servo_bus.hpp"

namespace papilio::app {
namespace {

namespace mm = hal::maestro;
using testing::maestro::eventually;
using testing::maestro::FakeUsb;

struct Sculpture {
  FakeUsb usb;
  Settings settings = load_settings(PAPILIO_SOURCE_DIR "/config/maestro-usb.toml");
  std::unique_ptr<Hardware> world;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<control::ControlLoop> loop;
  Sculpture() {
    usb.add(mm::Model::mini12, "00012121");
    // The loop's own stall and overrun guards are not what this tests; a loaded VM trips them.
    settings.safety.stall_s = 2.0;
    settings.safety.max_consecutive_overruns = 100000;
    mm::set_usb_seam_factory([this] { return usb.seam(); });
    world = std::make_unique<Hardware>(settings, false);  // real time, as for any hardware bus
    model = std::make_unique<flight::FlightModel>(settings.flight);
    loop = std::make_unique<control::ControlLoop>(world->sculpture(*model), settings.safety, settings.limiter);
  }
  ~Sculpture() {
    loop.reset();
    world.reset();
    mm::set_usb_seam_factory(nullptr);
  }
  mm::MaestroServoBus& bus() { return dynamic_cast<mm::MaestroServoBus&>(world->bus(0)); }
};

TEST(MaestroSculpture, TheDefaultSculptureFliesThroughTheFakeSeamAndTheTargetsAreTheCommands) {
  Sculpture s;
  ASSERT_EQ(s.settings.joints.size(), 10u);
  std::string error;
  ASSERT_TRUE(s.loop->start(error)) << error;
  ASSERT_TRUE(s.loop->run(100));  // 2 s at 50 Hz: homing, then flying
  const control::TickSample last = s.loop->sample();
  // Once the bus thread has sent the last frame, every joint's channel has its last command, to
  // the nearest quarter-µs.
  ASSERT_TRUE(eventually([&] {
    bool all = true;
    for (std::size_t j = 0; j < s.settings.joints.size(); ++j) {
      const auto& js = s.settings.joints[j];
      const double want = control::to_pulse_us(js, s.settings.calibration[j], last.cmd_deg[j]);
      all = all && std::fabs(s.usb.with(0, [&](auto& m) { return m.target(js.channel); }) / 4.0 - want) <= 0.125;
    }
    return all;
  })) << "the Maestro's targets are not the loop's last commands";
  EXPECT_EQ(s.usb.with(0, [](auto& m) { return m.target(10); }), 0) << "unused channel";
  const hal::BusHealth h = s.bus().health();
  EXPECT_GT(h.frames_ok, 50u);
  EXPECT_EQ(h.timeouts + h.io_errors + h.protocol_errors, 0u) << s.bus().stats_line();
  EXPECT_EQ(s.usb.with(0, [](auto& m) { return m.serial_timeout_units(); }), 50);  // armed: 500 ms
  s.loop->request_stop();
  while (s.loop->run(50)) {
  }
  EXPECT_EQ(s.loop->supervisor().state(), control::SafetyState::parked);
}

TEST(MaestroSculpture, AnUnplugMidRunIsALostBusAndAControlledStop) {
  Sculpture s;
  std::string error;
  ASSERT_TRUE(s.loop->start(error)) << error;
  ASSERT_TRUE(s.loop->run(60)) << "stopped early: " << static_cast<int>(s.loop->supervisor().reason()) << " "
                               << s.bus().stats_line();
  s.usb.set_plugged(0, false);
  // bus_timeout_s (0.25 s) later the loop begins its controlled stop, then parks and ends.
  int ticks = 0;
  while (s.loop->run(10) && ticks < 1000) ticks += 10;
  EXPECT_LT(ticks, 1000) << "the loop never ended";
  EXPECT_EQ(s.loop->supervisor().reason(), control::StopReason::bus_lost);
  EXPECT_EQ(s.loop->supervisor().state(), control::SafetyState::parked);
  EXPECT_GE(s.bus().stats().io_errors, 1u);
}

}  // namespace
}  // namespace papilio::app
