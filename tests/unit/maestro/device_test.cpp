// The Maestro device model (sim/maestro_device): its answers to the USB requests and serial
// commands, its speed and acceleration limits, its errors and its serial timeout, against the
// behaviour Pololu's user's guide describes ([UG] sections as in protocol_test.cpp).
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "papilio/sim/maestro_device.hpp"

namespace mm = papilio::hal::maestro;
using papilio::sim::MaestroDevice;

namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes serial(MaestroDevice& d, const Bytes& in) {
  Bytes reply;
  d.serial(in, reply);
  return reply;
}

void run_for(MaestroDevice& d, double seconds, double dt = 0.001) {
  for (double t = 0; t < seconds - 1e-12; t += dt) d.step(dt);
}

}  // namespace

TEST(MaestroDevice, UsbSetTargetAndReadBackOnTheMicro) {
  MaestroDevice d(mm::Model::micro6);
  EXPECT_FALSE(d.control(mm::usb_set_target(1, 6000)).stall);
  d.step(0.001);
  EXPECT_EQ(d.position(1), 6000);  // an output that was off starts at its target
  const auto r = d.control(mm::usb_get_variables(mm::Model::micro6));
  ASSERT_FALSE(r.stall);
  ASSERT_EQ(r.length, 98u + 42u);
  mm::ServoStatus s;
  ASSERT_TRUE(mm::parse_servo_status(std::span(r.data).first(r.length), mm::servo_status_offset(mm::Model::micro6, 1),
                                     s));
  EXPECT_EQ(s.position, 6000);
  EXPECT_EQ(s.target, 6000);
  ASSERT_TRUE(mm::parse_servo_status(std::span(r.data).first(r.length), mm::servo_status_offset(mm::Model::micro6, 0),
                                     s));
  EXPECT_EQ(s.target, 0);  // never set: off
}

TEST(MaestroDevice, MiniReportsServosThroughGetServoSettings) {
  MaestroDevice d(mm::Model::mini12);
  d.control(mm::usb_set_target(11, 7000));
  d.step(0.001);
  const auto vars = d.control(mm::usb_get_variables(mm::Model::mini12));
  EXPECT_EQ(vars.length, 8u);
  const auto r = d.control(mm::usb_get_servo_settings(mm::Model::mini12));
  ASSERT_EQ(r.length, 84u);
  mm::ServoStatus s;
  ASSERT_TRUE(mm::parse_servo_status(std::span(r.data).first(r.length), mm::servo_status_offset(mm::Model::mini12, 11),
                                     s));
  EXPECT_EQ(s.position, 7000);
  // The Micro has no Get Servo Settings: it stalls.
  MaestroDevice micro(mm::Model::micro6);
  EXPECT_TRUE(micro.control(mm::usb_get_servo_settings(mm::Model::micro6)).stall);
}

TEST(MaestroDevice, UnknownOrInvalidRequestsStall) {
  MaestroDevice d(mm::Model::micro6);
  EXPECT_TRUE(d.control({0x40, 0x7e, 0, 0, 0}).stall);                     // no such request
  EXPECT_TRUE(d.control(mm::usb_set_target(6, 6000)).stall);               // the Micro has channels 0..5
  EXPECT_TRUE(d.control({0xC0, mm::request::set_target, 0, 0, 0}).stall);  // wrong direction
  EXPECT_EQ(d.stats().stalls, 3u);
  EXPECT_EQ(d.target(0), 0);
}

// [UG] 5.e Set Speed: "speed of 140 ... 3.5 µs/ms ... from 1000 µs to 1350 µs, it will take 100 ms".
TEST(MaestroDevice, SpeedLimitAsTheGuideExample) {
  MaestroDevice d(mm::Model::micro6);
  d.control(mm::usb_set_target(0, 4000));
  d.step(0.001);
  d.control(mm::usb_set_speed(0, 140));
  d.control(mm::usb_set_target(0, 5400));
  run_for(d, 0.050);
  EXPECT_NEAR(d.position(0), 4700, 2);  // half way after 50 ms
  run_for(d, 0.049);
  EXPECT_LT(d.position(0), 5400);
  run_for(d, 0.002);
  EXPECT_EQ(d.position(0), 5400);
}

// [UG] 5.e Set Acceleration: "At the minimum acceleration setting of 1, the servo output takes about
// 3 seconds to move smoothly from a target of 1 ms to a target of 2 ms."
TEST(MaestroDevice, AccelerationLimitAsTheGuideSays) {
  MaestroDevice d(mm::Model::mini12);
  std::array<std::uint8_t, 32> buf{};
  mm::SerialEncoder e(buf);
  e.set_target(0, 4000);
  serial(d, {e.bytes().begin(), e.bytes().end()});
  d.step(0.001);
  e.clear();
  e.set_acceleration(0, 1);
  e.set_target(0, 8000);
  serial(d, {e.bytes().begin(), e.bytes().end()});
  run_for(d, 2.5, 0.01);
  EXPECT_LT(d.position(0), 8000);
  EXPECT_GT(d.position(0), 6000);  // past the middle: it ramps down again near the end
  run_for(d, 1.5, 0.01);
  EXPECT_EQ(d.position(0), 8000);
}

TEST(MaestroDevice, SerialSetTargetGetPositionAndErrors) {
  MaestroDevice d(mm::Model::micro6);
  EXPECT_TRUE(serial(d, {0x84, 0x02, 0x70, 0x2E}).empty());
  d.step(0.001);
  EXPECT_EQ(serial(d, {0x90, 0x02}), (Bytes{0x70, 0x17}));              // 6000, low byte first
  EXPECT_EQ(serial(d, {0xAA, 0x0C, 0x10, 0x02}), (Bytes{0x70, 0x17}));  // Pololu protocol, device 12
  EXPECT_TRUE(serial(d, {0xAA, 0x0D, 0x10, 0x02}).empty());             // another device's: ignored
  EXPECT_EQ(serial(d, {0xA1}), (Bytes{0x00, 0x00}));
  EXPECT_EQ(d.stats().protocol_errors, 0u);
}

// [UG] 4.e: a protocol error (unknown command, an interrupted packet) sets bit 4 and sends every
// servo home (off by default); Get Errors reports it and then clears the register.
TEST(MaestroDevice, ProtocolErrorsGoHomeAndGetErrorsClears) {
  MaestroDevice d(mm::Model::mini12);
  serial(d, {0x84, 0x00, 0x70, 0x2E});
  d.step(0.001);
  ASSERT_TRUE(d.pulsing(0));
  serial(d, {0x84, 0x00, 0x70});  // unfinished ...
  serial(d, {0xA1 & 0xFF});       // ... interrupted by a command: a protocol error, then Get Errors runs
  EXPECT_FALSE(d.pulsing(0));
  EXPECT_EQ(d.target(0), 0);
  serial(d, {0x84, 0x00, 0x70, 0x2E});
  serial(d, {0xF5});  // no such command
  EXPECT_EQ(d.errors() & mm::error::serial_protocol, mm::error::serial_protocol);
  EXPECT_EQ(serial(d, {0xA1}), (Bytes{0x10, 0x00}));
  EXPECT_EQ(d.errors(), 0);
  serial(d, {0x84, 0x0C, 0x70, 0x2E});  // channel 12 of a 12-channel Mini
  EXPECT_EQ(serial(d, {0xA1}), (Bytes{0x10, 0x00}));
}

// [UG] 5.e: Set Multiple Targets exists on the Minis only.
TEST(MaestroDevice, SetMultipleTargetsOnTheMinisOnly) {
  MaestroDevice mini(mm::Model::mini18);
  serial(mini, {0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E});
  mini.step(0.001);
  EXPECT_EQ(mini.target(3), 0);
  EXPECT_EQ(mini.position(4), 6000);
  EXPECT_EQ(mini.stats().set_multiple_targets, 1u);
  EXPECT_EQ(mini.errors(), 0);
  MaestroDevice micro(mm::Model::micro6);
  serial(micro, {0x9F, 0x01, 0x00, 0x70, 0x2E});
  EXPECT_EQ(micro.errors(), mm::error::serial_protocol);
  EXPECT_EQ(micro.target(0), 0);
}

// [UG] 4.e "Serial timeout (bit 5)": no valid command for the timeout period raises it, and the
// servos go home; [SDK] protocol.h: SET_TARGET, SET_SERVO_VARIABLE and CLEAR_ERRORS clear the timer.
TEST(MaestroDevice, SerialTimeoutTripsWhenCommandsStop) {
  MaestroDevice d(mm::Model::micro6);
  ASSERT_FALSE(d.control(mm::usb_set_parameter(mm::parameter::serial_timeout, 10, 2)).stall);  // 100 ms
  const auto p = d.control(mm::usb_get_parameter(mm::parameter::serial_timeout, 2));
  ASSERT_EQ(p.length, 2u);
  EXPECT_EQ(mm::reply_u16(p.data[0], p.data[1]), 10);
  for (int i = 0; i < 20; ++i) {  // a target every 50 ms: never trips
    d.control(mm::usb_set_target(0, 6000));
    run_for(d, 0.050);
  }
  EXPECT_EQ(d.errors(), 0);
  EXPECT_TRUE(d.pulsing(0));
  serial(d, {0x90, 0x00});  // a valid serial command also counts
  run_for(d, 0.090);
  EXPECT_EQ(d.errors(), 0);
  run_for(d, 0.020);  // now 110 ms without a command
  EXPECT_EQ(d.errors(), mm::error::serial_timeout);
  EXPECT_FALSE(d.pulsing(0));
  const double horn = d.horn_us(0);
  run_for(d, 0.2);
  EXPECT_EQ(d.horn_us(0), horn);  // no pulses: the servo holds still
  EXPECT_FALSE(d.control(mm::usb_clear_errors()).stall);
  EXPECT_EQ(d.errors(), 0);
}

TEST(MaestroDevice, ServoPlantFollowsThePulse) {
  MaestroDevice d(mm::Model::mini12);
  d.control(mm::usb_set_target(5, 8000));  // 2000 µs
  run_for(d, 1.0);
  EXPECT_NEAR(d.horn_us(5), 2000.0, 3.0);
  EXPECT_NEAR(d.horn_us(4), 1500.0, 1e-9);  // no pulses: still where it was at power-up
}

TEST(MaestroDevice, TargetsAreClampedToTheChannelRange) {
  papilio::sim::MaestroDeviceOptions o;
  o.min_qus = 3968;  // the factory range, 992 .. 2000 µs ([UG] 3.b)
  o.max_qus = 8000;
  MaestroDevice d(mm::Model::micro6, o);
  d.control(mm::usb_set_target(0, 2000));
  d.control(mm::usb_set_target(1, 9000));
  EXPECT_EQ(d.target(0), 3968);
  EXPECT_EQ(d.target(1), 8000);
}
