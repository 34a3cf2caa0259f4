// The Maestro's USB backend behind the seam: the exact requests it makes (against the encodings
// protocol_test.cpp pins to Pololu's documents), feedback and errors, and the faults libusb
// reports: access denied, several devices, a timeout (counted, retried), the device gone mid-run
// (health shows the failure, so the loop's controlled stop follows) and back again (reconnect).
#include <gtest/gtest.h>

#include "fake_usb.hpp"
#include "papilio/hal/maestro/maestro_servo_bus.hpp"

namespace mm = papilio::hal::maestro;
namespace hal = papilio::hal;
using papilio::testing::maestro::eventually;
using papilio::testing::maestro::FakeUsb;

namespace {

mm::BusConfig usb_config(int channels, const std::string& serial = "") {
  mm::BusConfig c;
  c.name = "wings";
  c.link = mm::Link::usb;
  c.channels = channels;
  c.serial_number = serial;
  c.serial_timeout_s = 0.5;
  c.reconnect_min_s = 0.005;
  c.reconnect_max_s = 0.02;
  return c;
}

hal::ServoFrame frame_of(std::initializer_list<double> us) {
  hal::ServoFrame f;
  for (double u : us) f.pulse_us[static_cast<std::size_t>(f.count++)] = u;
  return f;
}

}  // namespace

TEST(MaestroUsbBus, OpenSendsLimitsArmsTheSerialTimeoutAndSwitchesOutputsOff) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00011111");
  mm::BusConfig c = usb_config(2);
  c.speed = 140;
  c.acceleration = 4;
  mm::MaestroServoBus bus(c, usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  bus.close();
  const std::vector<mm::ControlSetup> want{
      mm::usb_get_variables(mm::Model::micro6),  // connect: it answers (no errors, so no clear)
      mm::usb_set_speed(0, 140),
      mm::usb_set_acceleration(0, 4),
      mm::usb_set_speed(1, 140),
      mm::usb_set_acceleration(1, 4),
      mm::usb_get_parameter(mm::parameter::serial_timeout, 2),
      mm::usb_set_parameter(mm::parameter::serial_timeout, 50, 2),  // 0.5 s in 10 ms units
      mm::usb_reinitialize(),
      mm::usb_set_target(0, 0),  // outputs off
      mm::usb_set_target(1, 0),
      mm::usb_get_variables(mm::Model::micro6),  // positions and errors
      mm::usb_set_target(0, 0),                  // close: outputs off again
      mm::usb_set_target(1, 0),
      mm::usb_get_variables(mm::Model::micro6),
  };
  EXPECT_EQ(usb.take_log(), want);
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.serial_timeout_units(); }), 50);
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.speed(1); }), 140);
  // A second open finds the timeout already armed: the flash is not written again.
  mm::MaestroServoBus again(c, usb.seam());
  ASSERT_EQ(again.open(), hal::Status::ok);
  again.close();
  const auto log = usb.take_log();
  EXPECT_EQ(std::count_if(log.begin(), log.end(),
                          [](const mm::ControlSetup& s) { return s.request == mm::request::set_parameter; }),
            0);
}

TEST(MaestroUsbBus, FramesBecomeTargetsAndPositionsComeBack) {
  FakeUsb usb;
  usb.add(mm::Model::mini12, "00022222");
  mm::MaestroServoBus bus(usb_config(3), usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  EXPECT_EQ(bus.model(), mm::Model::mini12);
  usb.take_log();
  ASSERT_EQ(bus.set_enabled(true), hal::Status::ok);
  ASSERT_EQ(bus.write(frame_of({1500.0, 1000.25, 2000.0})), hal::Status::ok);
  ASSERT_TRUE(eventually([&] { return usb.with(0, [](auto& m) { return m.target(2); }) == 8000; }));
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.target(0); }), 6000);
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.target(1); }), 4001);
  hal::ServoFeedback fb;
  ASSERT_TRUE(eventually([&] {
    bus.read(fb);
    return fb.valid[2] && fb.pulse_us[2] == 2000.0;
  }));
  EXPECT_EQ(fb.count, 3);
  EXPECT_DOUBLE_EQ(fb.pulse_us[0], 1500.0);
  EXPECT_DOUBLE_EQ(fb.pulse_us[1], 1000.25);
  EXPECT_EQ(fb.fault_bits, 0u);
  bus.close();
  // Each frame: one Set Target per channel, then Get Variables and Get Servo Settings (a Mini).
  const auto log = usb.take_log();
  const std::vector<mm::ControlSetup> frame{mm::usb_set_target(0, 6000), mm::usb_set_target(1, 4001),
                                            mm::usb_set_target(2, 8000), mm::usb_get_variables(mm::Model::mini12),
                                            mm::usb_get_servo_settings(mm::Model::mini12)};
  EXPECT_TRUE(std::search(log.begin(), log.end(), frame.begin(), frame.end()) != log.end());
  const auto caps = bus.capabilities();
  EXPECT_EQ(caps.channels, 3);
  EXPECT_DOUBLE_EQ(caps.pulse_resolution_us, 0.25);
  EXPECT_TRUE(caps.has_feedback);
  EXPECT_TRUE(caps.has_watchdog);
  EXPECT_DOUBLE_EQ(caps.max_update_hz, 50.0);  // the 20 ms servo period: 5 transfers take at most 5 ms
}

TEST(MaestroUsbBus, DeviceErrorsAreReportedCountedAndCleared) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00033333");
  mm::MaestroServoBus bus(usb_config(1), usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok);
  bus.set_enabled(true);
  bus.write(frame_of({1500.0}));
  ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok >= 2; }));
  usb.with(0, [](auto& m) {
    m.raise_errors(mm::error::serial_timeout);
    return 0;
  });  // it tripped: servos off
  usb.take_log();
  // The bus reads the error and clears it, and newer readings (error register 0) follow before this
  // reader looks: it still gets the error, once.
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of({1500.0}));  // the bus works frame by frame
    return usb.with(0, [](auto& m) { return m.errors(); }) == 0;
  }));
  const auto frames = bus.stats().frames_ok;
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of({1500.0}));
    return bus.stats().frames_ok >= frames + 3;
  }));
  hal::ServoFeedback fb;
  ASSERT_EQ(bus.read(fb), hal::Status::ok);
  EXPECT_EQ(fb.fault_bits, mm::error::serial_timeout);
  ASSERT_EQ(bus.read(fb), hal::Status::ok);
  EXPECT_EQ(fb.fault_bits, 0u) << "reported once, not for ever";
  const auto log = usb.take_log();
  EXPECT_NE(std::find(log.begin(), log.end(), mm::usb_clear_errors()), log.end());
  EXPECT_EQ(bus.stats().device_errors, 1u);
  EXPECT_EQ(bus.stats().serial_timeouts, 1u);
  // The next frame sets the servos again.
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of({1500.0}));
    return usb.with(0, [](auto& m) { return m.target(0); }) == 6000;
  }));
  bus.close();
}

TEST(MaestroUsbBus, TimeoutIsCountedAndRetried) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00044444");
  mm::MaestroServoBus bus(usb_config(1), usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok);
  bus.set_enabled(true);
  const auto before = bus.stats().frames_ok;
  usb.fail_next_with_timeout(1);
  bus.write(frame_of({1600.0}));
  ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok > before; }));
  EXPECT_EQ(bus.stats().timeouts, 1u);
  EXPECT_EQ(bus.stats().retries, 1u);
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.target(0); }), 6400);
  EXPECT_EQ(bus.health().failing_for_ns, 0);
  bus.close();
}

TEST(MaestroUsbBus, UnplugMidRunFailsTheBusThenReconnects) {
  FakeUsb usb;
  usb.add(mm::Model::mini12, "00055555");
  mm::BusConfig c = usb_config(2);
  c.speed = 100;
  mm::MaestroServoBus bus(c, usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok);
  bus.set_enabled(true);
  bus.write(frame_of({1500.0, 1500.0}));
  ASSERT_TRUE(eventually([&] { return bus.stats().frames_ok >= 2; }));
  usb.set_plugged(0, false);
  // The loop keeps writing (never blocked); the bus reports the failure while it lasts.
  ASSERT_TRUE(eventually([&] {
    EXPECT_EQ(bus.write(frame_of({1500.0, 1500.0})), hal::Status::ok);
    return bus.health().failing_for_ns > 0 && bus.health().consecutive_failures >= 2;
  }));
  EXPECT_GE(bus.stats().io_errors, 2u);  // the transfer that found it gone, then failed reconnects
  EXPECT_EQ(bus.stats().reconnects, 0u);
  usb.with(0, [](auto& m) {
    m.control(mm::usb_set_speed(0, 0));
    return 0;
  });  // a power cycle forgets the limits
  usb.set_plugged(0, true);
  ASSERT_TRUE(eventually([&] {
    bus.write(frame_of({1700.0, 1500.0}));
    return bus.stats().reconnects == 1 && usb.with(0, [](auto& m) { return m.target(0); }) == 6800;
  }));
  EXPECT_EQ(usb.with(0, [](auto& m) { return m.speed(0); }), 100);  // limits sent again on reconnect
  ASSERT_TRUE(eventually([&] { return bus.health().failing_for_ns == 0; }));
  bus.close();
}

TEST(MaestroUsbBus, AccessDeniedNamesTheUdevRule) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00066666");
  usb.set_access_denied(true);
  mm::BusConfig c = usb_config(1);
  c.reconnect_min_s = 0.001;
  mm::MaestroServoBus bus(c, usb.seam());
  EXPECT_EQ(bus.open(), hal::Status::io_error);
  EXPECT_NE(bus.open_error().find("access denied"), std::string::npos) << bus.open_error();
  EXPECT_NE(bus.open_error().find("packaging/udev/60-papilio-maestro.rules"), std::string::npos) << bus.open_error();
  EXPECT_EQ(bus.write(frame_of({1500.0})), hal::Status::not_open);
}

TEST(MaestroUsbBus, PicksTheMaestroBySerialNumber) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00077777");
  usb.add(mm::Model::mini18, "00088888");
  mm::BusConfig c = usb_config(1);
  c.reconnect_min_s = 0.001;
  {
    mm::MaestroServoBus bus(c, usb.seam());
    EXPECT_EQ(bus.open(), hal::Status::io_error);
    EXPECT_NE(bus.open_error().find("00077777 (micro6), 00088888 (mini18)"), std::string::npos) << bus.open_error();
    EXPECT_NE(bus.open_error().find("serial_number"), std::string::npos);
  }
  c.serial_number = "00088888";
  mm::MaestroServoBus bus(c, usb.seam());
  ASSERT_EQ(bus.open(), hal::Status::ok) << bus.open_error();
  EXPECT_EQ(bus.model(), mm::Model::mini18);
  bus.close();
  c.serial_number = "00099999";
  mm::MaestroServoBus none(c, usb.seam());
  EXPECT_EQ(none.open(), hal::Status::io_error);
  EXPECT_NE(none.open_error().find("no Maestro with serial number 00099999"), std::string::npos) << none.open_error();
}

TEST(MaestroUsbBus, RefusesAModelOrChannelCountThatDoesNotMatch) {
  FakeUsb usb;
  usb.add(mm::Model::micro6, "00010101");
  mm::BusConfig c = usb_config(8);
  c.reconnect_min_s = 0.001;
  mm::MaestroServoBus too_many(c, usb.seam());
  EXPECT_EQ(too_many.open(), hal::Status::io_error);
  EXPECT_NE(too_many.open_error().find("the Micro Maestro 6 has 6"), std::string::npos) << too_many.open_error();
  c.channels = 2;
  c.model = mm::Model::mini12;
  mm::MaestroServoBus wrong(c, usb.seam());
  EXPECT_EQ(wrong.open(), hal::Status::io_error);
  EXPECT_NE(wrong.open_error().find("is a Micro Maestro 6"), std::string::npos) << wrong.open_error();
}
