// The Maestro's serial backend over a real pty against the serial emulator (the sim/ model behind
// the pty): one Set Multiple Targets per frame on a Mini, one Set Target per channel on the Micro,
// positions and errors read back and cleared, the serial timeout tripping once papilio stops, and
// the port going away and coming back.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "fake_usb.hpp"  // eventually()
#include "papilio/hal/maestro/maestro_servo_bus.hpp"
#include "papilio/sim/maestro_serial_emulator.hpp"
#include "process.hpp"  // TempDir

namespace mm = papilio::hal::maestro;
namespace hal = papilio::hal;
namespace sim = papilio::sim;
using papilio::testing::maestro::eventually;

namespace {

// An emulator serving in a thread of its own until destroyed.
class Emulator {
 public:
  explicit Emulator(sim::MaestroSerialEmulatorOptions o) : emu_(std::move(o)) {
    std::string error;
    ok_ = emu_.start(error);
    EXPECT_TRUE(ok_) << error;
    if (ok_) thread_ = std::thread([this] { emu_.run(stop_); });
  }
  ~Emulator() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  sim::MaestroSerialEmulator& operator*() { return emu_; }
  sim::MaestroSerialEmulator* operator->() { return &emu_; }

 private:
  sim::MaestroSerialEmulator emu_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  bool ok_ = false;
};

sim::MaestroSerialEmulatorOptions emulator_options(mm::Model m, const std::string& link) {
  sim::MaestroSerialEmulatorOptions o;
  o.model = m;
  o.link = link;
  o.log = [](const std::string&) {};
  return o;
}

mm::BusConfig serial_config(mm::Model m, int channels, const std::string& device) {
  mm::BusConfig c;
  c.name = "wings";
  c.link = mm::Link::serial;
  c.model = m;
  c.channels = channels;
  c.device = device;
  c.serial_timeout_s = 0.2;
  c.response_timeout_s = 0.2;  // generous: a pty on a busy VM
  c.reconnect_min_s = 0.005;
  c.reconnect_max_s = 0.02;
  return c;
}

hal::ServoFrame frame_of(int n, double us) {
  hal::ServoFrame f;
  f.count = n;
  for (int i = 0; i < n; ++i) f.pulse_us[static_cast<std::size_t>(i)] = us + 10.0 * i;
  return f;
}

}  // namespace

TEST(MaestroSerialBus, MiniTakesOneSetMultipleTargetsPerFrame) {
  papilio::testing::TempDir dir;
  const std::string tty = (dir / "maestro").string();
  Emulator emu(emulator_options(mm::Model::mini12, tty));
  mm::BusConfig c = serial_config(mm::Model::mini12, 10, tty);
  c.speed = 200;
  c.acceleration = 3;
  mm::MaestroServoBus bus(c);
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.set_enabled(true);
  for (int i = 0; i < 20; ++i) {
    bus.write(frame_of(10, 1200.0 + i));
    const auto want = static_cast<std::uint64_t>(i + 1);
    ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok >= want + 1; })) << i;  // + the off frame of open()
  }
  ASSERT_TRUE(eventually([&] { return emu->target(9) == mm::to_quarter_us(1219.0 + 90.0); }));
  hal::ServoFeedback fb;
  ASSERT_TRUE(eventually([&] {
    bus.read(fb);
    return fb.valid[0] && fb.valid[9];
  }));
  EXPECT_EQ(fb.count, 10);
  EXPECT_GT(fb.pulse_us[9], 1200.0);  // the Maestro ramps at its speed limit toward 1309 µs
  EXPECT_LE(fb.pulse_us[9], 1309.0);
  bus.close();
  const sim::MaestroDeviceStats s = emu->stats();
  // open (off) + 20 frames + close (off): one 0x9F each, never a single Set Target.
  EXPECT_EQ(s.set_multiple_targets, 22u);
  EXPECT_EQ(s.set_target, 0u);
  EXPECT_EQ(s.set_speed, 10u);
  EXPECT_EQ(s.set_acceleration, 10u);
  EXPECT_EQ(s.get_position, 10u * 22u);
  EXPECT_EQ(s.get_errors, 1u + 22u);  // connect, then once a frame
  EXPECT_EQ(s.protocol_errors, 0u);
  EXPECT_FALSE(emu->pulsing(0));  // close switched the outputs off
}

TEST(MaestroSerialBus, MicroTakesOneSetTargetPerChannelInThePololuProtocol) {
  papilio::testing::TempDir dir;
  const std::string tty = (dir / "maestro").string();
  sim::MaestroSerialEmulatorOptions o = emulator_options(mm::Model::micro6, tty);
  o.device.device_number = 7;
  Emulator emu(o);
  mm::BusConfig c = serial_config(mm::Model::micro6, 6, tty);
  c.device_number = 7;
  mm::MaestroServoBus bus(c);
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.set_enabled(true);
  bus.write(frame_of(6, 1500.0));
  ASSERT_TRUE(eventually([&] { return emu->target(5) == 6200; }));
  bus.close();
  const sim::MaestroDeviceStats s = emu->stats();
  EXPECT_EQ(s.set_multiple_targets, 0u);
  EXPECT_EQ(s.set_target % 6, 0u);
  EXPECT_GE(s.set_target, 18u);  // open, the frame, close
  EXPECT_EQ(s.protocol_errors, 0u);
}

TEST(MaestroSerialBus, ErrorsAreReadClearedAndTheServosSetAgain) {
  papilio::testing::TempDir dir;
  const std::string tty = (dir / "maestro").string();
  sim::MaestroSerialEmulatorOptions o = emulator_options(mm::Model::mini12, tty);
  o.error_at_s = 0.05;
  o.error_bits = mm::error::serial_overrun;
  Emulator emu(o);
  mm::MaestroServoBus bus(serial_config(mm::Model::mini12, 4, tty));
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.set_enabled(true);
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of(4, 1500.0));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return bus.stats().device_errors == 1;
  }));
  EXPECT_EQ(emu->errors(), 0);  // Get Errors cleared them
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of(4, 1500.0));
    return emu->pulsing(3);
  }));
  EXPECT_EQ(bus.stats().serial_timeouts, 0u);
  bus.close();
}

// [UG] 4.e: with the serial timeout set, no command for that long is the serial-timeout error and
// the servos go home: what keeps a sculpture safe when papilio dies or stops.
TEST(MaestroSerialBus, SerialTimeoutTripsWhenPapilioStops) {
  papilio::testing::TempDir dir;
  const std::string tty = (dir / "maestro").string();
  sim::MaestroSerialEmulatorOptions o = emulator_options(mm::Model::mini12, tty);
  o.device.serial_timeout_units = 20;  // 200 ms, as set in the Maestro Control Center
  Emulator emu(o);
  mm::MaestroServoBus bus(serial_config(mm::Model::mini12, 2, tty));
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.set_enabled(true);
  for (int i = 0; i < 30; ++i) {  // frames every 10 ms: the timeout never trips
    bus.write(frame_of(2, 1500.0));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(emu->stats().serial_timeouts, 0u);
  EXPECT_EQ(bus.stats().serial_timeouts, 0u);
  EXPECT_TRUE(emu->pulsing(1));
  bus.close();  // papilio stops
  ASSERT_TRUE(eventually([&] { return (emu->errors() & mm::error::serial_timeout) != 0; }));
  EXPECT_FALSE(emu->pulsing(0));
}

TEST(MaestroSerialBus, PortGoneThenBack) {
  papilio::testing::TempDir dir;
  const std::string tty = (dir / "maestro").string();
  auto emu = std::make_unique<Emulator>(emulator_options(mm::Model::mini12, tty));
  mm::MaestroServoBus bus(serial_config(mm::Model::mini12, 2, tty));
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.set_enabled(true);
  bus.write(frame_of(2, 1500.0));
  ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok >= 2; }));
  emu.reset();  // the Maestro unplugged: the pty's master closes
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of(2, 1500.0));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return bus.health().failing_for_ns > 0 && bus.stats().io_errors >= 1;
  }));
  emu = std::make_unique<Emulator>(emulator_options(mm::Model::mini12, tty));  // plugged in again
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of(2, 1600.0));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return bus.stats().reconnects >= 1 && (**emu).target(0) == 6400;
  }));
  ASSERT_TRUE(eventually([&] { return bus.health().failing_for_ns == 0; }));
  bus.close();
}

TEST(MaestroSerialBus, NoSuchPortSaysHowToFindOne) {
  mm::BusConfig c = serial_config(mm::Model::mini12, 2, "/dev/nonexistent-maestro");
  c.reconnect_min_s = 0.001;
  mm::MaestroServoBus bus(c);
  EXPECT_EQ(bus.open(), hal::Status::io_error);
  EXPECT_NE(bus.open_error().find("papilio devices"), std::string::npos) << bus.open_error();
}
