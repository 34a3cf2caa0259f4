// Pca9685ServoBus behind the fake hidapi seam (the MCP2221A + PCA9685 models of sim/) and the fake
// i2c-dev seam: the chip's init, the PCA9685 prescale for 50, 200 and 333 Hz, one I2C write per
// frame with the right pulses, outputs off when disabled and at close, an unplug mid-run (the bus
// reports failing, so the loop stops) and the reconnect that initialises the fresh chip again.
#include <gtest/gtest.h>

#include <cmath>

#include "fake_mcp2221.hpp"
#include "papilio/hal/pca9685/pca9685_servo_bus.hpp"

namespace papilio::hal::pca9685 {
namespace {

using testing::hid::eventually;
using testing::hid::FakeHidPort;
using testing::hid::FakeMcp2221;

struct BusRig {
  std::shared_ptr<FakeMcp2221> dev;
  BusConfig cfg;
  std::unique_ptr<Pca9685ServoBus> bus;
  explicit BusRig(double pwm_hz = 50.0, double oscillator_hz = 25e6)
      : dev(std::make_shared<FakeMcp2221>("FAKE0001", oscillator_hz)) {
    cfg.name = "servos";
    cfg.pwm_hz = pwm_hz;
    cfg.oscillator_hz = oscillator_hz;
    cfg.reconnect_min_s = 0.01;
    cfg.reconnect_max_s = 0.05;
    bus =
        std::make_unique<Pca9685ServoBus>(cfg, std::make_unique<Mcp2221Transport>(cfg.mcp2221,
                                                                                  std::make_unique<FakeHidPort>(dev)));
  }
  template <class F>
  auto pca(F&& f) {
    return dev->with([&](sim::Mcp2221Model&, sim::Pca9685Model& p) { return f(p); });
  }
};

ServoFrame frame_of(int n, double base_us, double step_us) {
  ServoFrame f;
  f.count = n;
  for (int i = 0; i < n; ++i) f.pulse_us[static_cast<std::size_t>(i)] = base_us + step_us * i;
  return f;
}

// Within half a count (4.88 µs at 50 Hz): the pulse is the nearest step of the period.
constexpr double kHalfCount = 2.45;

TEST(Pca9685ServoBus, OpenInitialisesTheChipAsTheDatasheetSays) {
  BusRig rig;
  ASSERT_EQ(rig.bus->open(), Status::ok) << rig.bus->open_error();
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.reg(0xFE); }), 121);          // 50 Hz
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.reg(0x00) & 0x30; }), 0x20);  // awake, auto-increment
  EXPECT_TRUE(rig.pca([](sim::Pca9685Model& p) { return p.totem_pole(); }));
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.stats().early_restarts; }), 0u) << "waited 500 µs to restart";
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.stats().prescale_blocked; }), 0u);
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.pulse_us(0); }), 0.0) << "no pulses before a frame";
}

TEST(Pca9685ServoBus, ThePrescaleFollowsTheFrameRate) {
  for (const auto& [hz, prescale] : {std::pair{50.0, 121}, std::pair{200.0, 30}, std::pair{333.0, 17}}) {
    BusRig rig(hz);
    ASSERT_EQ(rig.bus->open(), Status::ok) << rig.bus->open_error();
    EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.reg(0xFE); }), prescale) << hz;
    EXPECT_NEAR(rig.pca([](sim::Pca9685Model& p) { return p.frame_hz(); }), pwm_hz_for(25e6, prescale), 1e-9);
  }
}

TEST(Pca9685ServoBus, EveryFrameIsOneI2cWriteAndMakesThePulsesAsked) {
  BusRig rig;
  ASSERT_EQ(rig.bus->open(), Status::ok);
  ASSERT_EQ(rig.bus->set_enabled(true), Status::ok);
  const auto transfers = [&] {
    return rig.dev->with([](sim::Mcp2221Model& m, sim::Pca9685Model&) { return m.stats().transfers_ok; });
  };
  const std::uint64_t before = transfers();
  for (int k = 1; k <= 5; ++k) {
    ASSERT_EQ(rig.bus->write(frame_of(10, 1000.0 + 20.0 * k, 100.0)), Status::ok);
    ASSERT_TRUE(eventually([&] { return rig.bus->stats().frames_ok >= static_cast<std::uint64_t>(k); }));
  }
  EXPECT_EQ(transfers() - before, 5u) << "one I2C transaction per frame, all channels in it";
  for (int ch = 0; ch < 10; ++ch) EXPECT_NEAR(rig.dev->pulse_us(ch), 1100.0 + 100.0 * ch, kHalfCount) << ch;
  for (int ch = 10; ch < 16; ++ch) EXPECT_EQ(rig.dev->pulse_us(ch), 0.0) << "channels without a target stay off";
  const BusHealth h = rig.bus->health();
  EXPECT_EQ(h.failing_for_ns, 0);
  EXPECT_EQ(h.frames_ok, 5u);
}

TEST(Pca9685ServoBus, ACalibratedOscillatorKeepsThePulsesRight) {
  // A chip whose oscillator runs at 26.2 MHz, calibrated as such: the pulses come out as asked.
  BusRig rig(50.0, 26.2e6);
  ASSERT_EQ(rig.bus->open(), Status::ok);
  rig.bus->set_enabled(true);
  rig.bus->write(frame_of(2, 1500.0, 500.0));
  ASSERT_TRUE(eventually([&] { return rig.bus->stats().frames_ok >= 1; }));
  EXPECT_NEAR(rig.dev->pulse_us(0), 1500.0, kHalfCount);
  EXPECT_NEAR(rig.dev->pulse_us(1), 2000.0, kHalfCount);
}

TEST(Pca9685ServoBus, DisabledMeansNoPulsesAndCloseSwitchesThemOff) {
  BusRig rig;
  ASSERT_EQ(rig.bus->open(), Status::ok);
  rig.bus->set_enabled(true);
  rig.bus->write(frame_of(4, 1500.0, 0.0));
  ASSERT_TRUE(eventually([&] { return rig.dev->pulse_us(3) > 0.0; }));
  rig.bus->set_enabled(false);  // the same frame again, every channel off
  ASSERT_TRUE(eventually([&] { return rig.dev->pulse_us(3) == 0.0; }));
  rig.bus->set_enabled(true);
  ASSERT_TRUE(eventually([&] { return rig.dev->pulse_us(3) > 0.0; }));
  rig.bus->close();
  EXPECT_EQ(rig.dev->pulse_us(3), 0.0);
  EXPECT_EQ(rig.bus->write(frame_of(4, 1500.0, 0.0)), Status::not_open);
}

TEST(Pca9685ServoBus, CapabilitiesAndNoFeedback) {
  BusRig rig;
  const ServoCapabilities c = rig.bus->capabilities();
  EXPECT_EQ(c.channels, 16);
  EXPECT_NEAR(c.pulse_resolution_us, 4.88, 1e-9);
  EXPECT_NEAR(c.max_update_hz, 1.0 / 0.007485, 1e-6);
  EXPECT_FALSE(c.has_feedback);
  EXPECT_FALSE(c.has_watchdog);
  ASSERT_EQ(rig.bus->open(), Status::ok);
  ServoFeedback fb;
  EXPECT_EQ(rig.bus->read(fb), Status::unsupported);
}

TEST(Pca9685ServoBus, OpenWithoutTheDeviceSaysWhatToDo) {
  BusRig rig;
  rig.dev->unplug();
  EXPECT_EQ(rig.bus->open(), Status::io_error);
  EXPECT_NE(rig.bus->open_error().find("no MCP2221A"), std::string::npos) << rig.bus->open_error();
  EXPECT_NE(rig.bus->open_error().find("docs/pca9685.md"), std::string::npos);
}

TEST(Pca9685ServoBus, AnUnplugMidRunFailsTheBusAndAReplugInitialisesTheFreshChip) {
  BusRig rig;
  ASSERT_EQ(rig.bus->open(), Status::ok);
  rig.bus->set_enabled(true);
  double base = 1000.0;
  auto tick = [&] {
    base = base >= 1900.0 ? 1000.0 : base + 10.0;
    rig.bus->write(frame_of(8, base, 50.0));
  };
  for (int i = 0; i < 20; ++i) {
    tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_TRUE(eventually([&] { return rig.bus->stats().frames_ok > 0; }));
  rig.dev->unplug();
  // The loop keeps ticking; the bus reports failing for as long as the chip is gone.
  ASSERT_TRUE(eventually([&] {
    tick();
    return rig.bus->health().failing_for_ns > 100000000 && rig.bus->stats().gone >= 1;
  }));
  EXPECT_GE(rig.bus->health().io_errors, 1u);
  const std::uint64_t ok_before = rig.bus->stats().frames_ok;
  rig.dev->replug();  // a fresh PCA9685 at power-up: asleep, 200 Hz, all off
  ASSERT_TRUE(eventually([&] {
    tick();
    return rig.bus->stats().reconnects == 1 && rig.bus->stats().frames_ok > ok_before + 3;
  }));
  EXPECT_EQ(rig.pca([](sim::Pca9685Model& p) { return p.reg(0xFE); }), 121) << "initialised again";
  EXPECT_TRUE(rig.pca([](sim::Pca9685Model& p) { return p.running(); }));
  ASSERT_TRUE(eventually([&] { return rig.bus->health().failing_for_ns == 0; }));
  rig.bus->write(frame_of(8, 1234.0, 0.0));
  ASSERT_TRUE(eventually([&] { return std::fabs(rig.dev->pulse_us(7) - 1234.0) < kHalfCount; }));
  EXPECT_GE(rig.dev->opens(), 2);
  EXPECT_NE(rig.bus->stats_line().find("reconnects 1"), std::string::npos) << rig.bus->stats_line();
}

// --- the same bus on a kernel i2c-dev adapter ---

using testing::hid::FakeI2cBus;
using testing::hid::FakeI2cDevPort;

TEST(Pca9685ServoBus, OnI2cDevAFrameIsOneSixtyFiveByteMessage) {
  auto wire = std::make_shared<FakeI2cBus>();
  BusConfig cfg;
  cfg.name = "servos";
  cfg.link = Link::i2c_dev;
  cfg.i2c_dev.device = "/dev/i2c-7";
  Pca9685ServoBus bus(cfg, std::make_unique<I2cDevTransport>(cfg.i2c_dev, std::make_unique<FakeI2cDevPort>(wire)));
  ASSERT_EQ(bus.open(), Status::ok) << bus.open_error();
  bus.set_enabled(true);
  bus.write(frame_of(3, 1500.0, 250.0));
  ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok >= 1; }));
  EXPECT_NEAR(wire->pulse_us(0), 1500.0, kHalfCount);
  EXPECT_NEAR(wire->pulse_us(2), 2000.0, kHalfCount);
  const auto log = wire->log();
  ASSERT_FALSE(log.empty());
  EXPECT_EQ(log.back().addr, 0x40);
  ASSERT_EQ(log.back().bytes.size(), 65u);
  EXPECT_EQ(log.back().bytes[0], 0x06);
  bus.close();
  EXPECT_EQ(wire->pulse_us(0), 0.0);
}

}  // namespace
}  // namespace papilio::hal::pca9685
