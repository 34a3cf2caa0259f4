// Byte-exact encodings of the Maestro's native USB requests and serial commands. Every expected
// value comes from Pololu's documents, cited per table:
//   [UG]  Pololu Maestro Servo Controller User's Guide, pololu.com/docs/0J40
//   [SDK] Pololu USB SDK, Maestro: protocol.h / Usc_protocol.cs (uscRequest, uscParameter, the
//         packed structs) and Usc.cs (setTarget, setSpeed, setAcceleration, setRawParameterNoChecks,
//         getVariables, the product ids and servo counts).
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "papilio/hal/maestro/protocol.hpp"

namespace mm = papilio::hal::maestro;

namespace {

std::vector<std::uint8_t> bytes_of(const mm::SerialEncoder& e) { return {e.bytes().begin(), e.bytes().end()}; }
using Bytes = std::vector<std::uint8_t>;

}  // namespace

// [SDK] Usc.cs: productIDArray { 0x0089, 0x008a, 0x008b, 0x008c }, servoCount 6/12/18/24;
// [UG] 5.e: Set Multiple Targets on the Mini Maestro 12, 18 and 24 only.
TEST(MaestroProtocol, ModelsByProductId) {
  EXPECT_EQ(mm::kVendorId, 0x1ffb);
  struct Row {
    std::uint16_t pid;
    mm::Model model;
    int channels;
    bool multiple;
  };
  for (const Row& r : {Row{0x0089, mm::Model::micro6, 6, false}, Row{0x008a, mm::Model::mini12, 12, true},
                       Row{0x008b, mm::Model::mini18, 18, true}, Row{0x008c, mm::Model::mini24, 24, true}}) {
    ASSERT_EQ(mm::model_by_product(r.pid), r.model) << r.pid;
    EXPECT_EQ(mm::info(r.model).product_id, r.pid);
    EXPECT_EQ(mm::info(r.model).channels, r.channels);
    EXPECT_EQ(mm::info(r.model).has_set_multiple, r.multiple);
    EXPECT_EQ(mm::model_by_key(mm::info(r.model).key), r.model);
  }
  EXPECT_FALSE(mm::model_by_product(0x0088));  // the Micro's bootloader, not a Maestro to drive
  EXPECT_FALSE(mm::model_by_key("mini16"));
}

// [SDK] uscRequest: GET_PARAMETER 0x81, SET_PARAMETER 0x82, GET_VARIABLES 0x83, SET_SERVO_VARIABLE
// 0x84, SET_TARGET 0x85, CLEAR_ERRORS 0x86, GET_SERVO_SETTINGS 0x87, REINITIALIZE 0x90; Usc.cs
// controlTransfer(0x40, ...) for writes and (0xC0, ...) for reads; setAcceleration sets bit 7 of
// the servo index; setRawParameterNoChecks: index = (bytes << 8) + parameter; uscParameter
// PARAMETER_SERIAL_TIMEOUT = 6 (2 bytes). Struct sizes: MicroMaestroVariables 98 bytes (2 x u8,
// 2 x u16, 3 x i16 buffer, 32 x i16 stack, 10 x u16 call stack, 2 x u8), ServoStatus 7 bytes
// (3 x u16 + u8), MiniMaestroVariables 8 bytes.
TEST(MaestroProtocol, UsbRequestsByteExact) {
  struct Row {
    const char* what;
    mm::ControlSetup got, want;
  };
  const Row rows[] = {
      {"set target ch2 1500us", mm::usb_set_target(2, 6000), {0x40, 0x85, 6000, 2, 0}},
      {"set target ch0 off", mm::usb_set_target(0, 0), {0x40, 0x85, 0, 0, 0}},
      {"set speed ch5 140", mm::usb_set_speed(5, 140), {0x40, 0x84, 140, 5, 0}},
      {"set accel ch3 4", mm::usb_set_acceleration(3, 4), {0x40, 0x84, 4, 0x83, 0}},
      {"set accel ch23 255", mm::usb_set_acceleration(23, 255), {0x40, 0x84, 255, 0x97, 0}},
      {"serial timeout 1 s",
       mm::usb_set_parameter(mm::parameter::serial_timeout, 100, 2),
       {0x40, 0x82, 100, 0x0206, 0}},
      {"get serial timeout", mm::usb_get_parameter(mm::parameter::serial_timeout, 2), {0xC0, 0x81, 0, 6, 2}},
      {"micro variables", mm::usb_get_variables(mm::Model::micro6), {0xC0, 0x83, 0, 0, 98 + 6 * 7}},
      {"mini variables", mm::usb_get_variables(mm::Model::mini18), {0xC0, 0x83, 0, 0, 8}},
      {"mini12 servo settings", mm::usb_get_servo_settings(mm::Model::mini12), {0xC0, 0x87, 0, 0, 12 * 7}},
      {"mini24 servo settings", mm::usb_get_servo_settings(mm::Model::mini24), {0xC0, 0x87, 0, 0, 24 * 7}},
      {"clear errors", mm::usb_clear_errors(), {0x40, 0x86, 0, 0, 0}},
      {"reinitialize", mm::usb_reinitialize(), {0x40, 0x90, 0, 0, 0}},
  };
  for (const Row& r : rows) {
    EXPECT_EQ(r.got.request_type, r.want.request_type) << r.what;
    EXPECT_EQ(r.got.request, r.want.request) << r.what;
    EXPECT_EQ(r.got.value, r.want.value) << r.what;
    EXPECT_EQ(r.got.index, r.want.index) << r.what;
    EXPECT_EQ(r.got.length, r.want.length) << r.what;
  }
  EXPECT_EQ(mm::parameter::serial_timeout, 6);
  EXPECT_EQ(mm::kMicroVariablesBytes, 98u);
  EXPECT_EQ(mm::kMiniVariablesBytes, 8u);
  EXPECT_EQ(mm::kServoStatusBytes, 7u);
}

// [SDK] ServoStatus { u16 position; u16 target; u16 speed; u8 acceleration } packed, little-endian;
// the Micro's servos follow its 98-byte variables in the same reply; errors is the u16 at offset 2.
TEST(MaestroProtocol, ServoStatusAndErrorsLayout) {
  std::array<std::uint8_t, 98 + 42> reply{};
  // channel 1 of a Micro: position 6000 (0x1770), target 6400 (0x1900), speed 140 (0x008C), accel 4
  const std::size_t at = mm::servo_status_offset(mm::Model::micro6, 1);
  EXPECT_EQ(at, 98u + 7u);
  const std::array<std::uint8_t, 7> raw{0x70, 0x17, 0x00, 0x19, 0x8C, 0x00, 0x04};
  std::copy(raw.begin(), raw.end(), reply.begin() + static_cast<long>(at));
  reply[2] = 0x20;  // serial timeout (bit 5)
  reply[3] = 0x01;  // script program counter error (bit 8)
  mm::ServoStatus s;
  ASSERT_TRUE(mm::parse_servo_status(reply, at, s));
  EXPECT_EQ(s, (mm::ServoStatus{6000, 6400, 140, 4}));
  std::uint16_t errors = 0;
  ASSERT_TRUE(mm::parse_variables_errors(reply, errors));
  EXPECT_EQ(errors, 0x0120);
  std::array<std::uint8_t, 7> back{};
  mm::put_servo_status(back, 0, s);
  EXPECT_EQ(back, raw);
  EXPECT_EQ(mm::servo_status_offset(mm::Model::mini12, 3), 21u);                // Get Servo Settings: 7 bytes each
  EXPECT_FALSE(mm::parse_servo_status(std::span(reply).first(at + 6), at, s));  // short reply
}

// [UG] 4.e "Errors": bit 0 serial signal, 1 overrun, 2 buffer full, 3 CRC, 4 protocol, 5 serial
// timeout, 6 script stack, 7 script call stack, 8 script program counter.
TEST(MaestroProtocol, ErrorBits) {
  EXPECT_EQ(mm::error::serial_signal, 0x0001);
  EXPECT_EQ(mm::error::serial_overrun, 0x0002);
  EXPECT_EQ(mm::error::serial_buffer_full, 0x0004);
  EXPECT_EQ(mm::error::serial_crc, 0x0008);
  EXPECT_EQ(mm::error::serial_protocol, 0x0010);
  EXPECT_EQ(mm::error::serial_timeout, 0x0020);
  EXPECT_EQ(mm::error::script_stack, 0x0040);
  EXPECT_EQ(mm::error::script_call_stack, 0x0080);
  EXPECT_EQ(mm::error::script_program_counter, 0x0100);
  EXPECT_EQ(mm::describe_errors(0), "none");
  EXPECT_EQ(mm::describe_errors(0x0030), "serial protocol error, serial timeout");
}

// [UG] 5.c "Serial Protocols" and 5.e "Serial Servo Commands", with the guide's own examples.
TEST(MaestroProtocol, SerialCommandsByteExact) {
  std::array<std::uint8_t, 64> buf{};
  struct Row {
    const char* what;
    Bytes got, want;
  };
  auto compact = [&](auto&& fill) {
    mm::SerialEncoder e(buf);
    fill(e);
    return bytes_of(e);
  };
  auto pololu = [&](auto&& fill) {
    mm::SerialEncoder e(buf, 12);
    fill(e);
    return bytes_of(e);
  };
  const std::array<std::uint16_t, 2> off_neutral{0, 6000};
  const Row rows[] = {
      // 5.e: "channel 2 ... 1500 µs ... 0x84, 0x02, 0x70, 0x2E"
      {"set target ch2 6000", compact([](auto& e) { e.set_target(2, 6000); }), {0x84, 0x02, 0x70, 0x2E}},
      // 5.c: compact "0x84, 0x00, 0x70, 0x2E"; Pololu protocol, device 12: "0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E"
      {"set target ch0 compact", compact([](auto& e) { e.set_target(0, 6000); }), {0x84, 0x00, 0x70, 0x2E}},
      {"set target ch0 pololu", pololu([](auto& e) { e.set_target(0, 6000); }), {0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E}},
      // 5.e: "to set channel 3 to 0 (off) and channel 4 to 6000 ... 0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E"
      {"set multiple",
       compact([&](auto& e) { e.set_multiple_targets(3, off_neutral); }),
       {0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E}},
      {"set multiple pololu",
       pololu([&](auto& e) { e.set_multiple_targets(3, off_neutral); }),
       {0xAA, 0x0C, 0x1F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E}},
      // 5.e: "0x87, 0x05, 0x0C, 0x01 sets the speed of servo channel 5 to a value of 140"
      {"set speed", compact([](auto& e) { e.set_speed(5, 140); }), {0x87, 0x05, 0x0C, 0x01}},
      // 5.e: Set Acceleration "0x89, channel number, acceleration low bits, acceleration high bits"
      {"set acceleration", compact([](auto& e) { e.set_acceleration(1, 255); }), {0x89, 0x01, 0x7F, 0x01}},
      // 5.e: Get Position "0x90, channel number"; Pololu "0xAA, device number, 0x10, channel number"
      {"get position", compact([](auto& e) { e.get_position(7); }), {0x90, 0x07}},
      {"get position pololu", pololu([](auto& e) { e.get_position(7); }), {0xAA, 0x0C, 0x10, 0x07}},
      // 5.e: Get Moving State 0x93; Get Errors 0xA1 / "0xAA, device number, 0x21"; Go Home 0xA2 / 0x22
      {"get moving state", compact([](auto& e) { e.get_moving_state(); }), {0x93}},
      {"get errors", compact([](auto& e) { e.get_errors(); }), {0xA1}},
      {"get errors pololu", pololu([](auto& e) { e.get_errors(); }), {0xAA, 0x0C, 0x21}},
      {"go home", compact([](auto& e) { e.go_home(); }), {0xA2}},
      {"go home pololu", pololu([](auto& e) { e.go_home(); }), {0xAA, 0x0C, 0x22}},
      // 14 bits at most: 0x3FFF → 0x7F, 0x7F
      {"largest target", compact([](auto& e) { e.set_target(0, 0x3FFF); }), {0x84, 0x00, 0x7F, 0x7F}},
  };
  for (const Row& r : rows) EXPECT_EQ(r.got, r.want) << r.what;
  // 5.e: "Response: position low 8 bits, position high 8 bits" (and the same for Get Errors)
  EXPECT_EQ(mm::reply_u16(0x70, 0x17), 6000);
}

TEST(MaestroProtocol, EncoderNeverOverrunsItsBuffer) {
  std::array<std::uint8_t, 6> small{};
  mm::SerialEncoder e(small);
  e.set_target(0, 6000);
  EXPECT_TRUE(e.ok());
  e.set_target(1, 6000);  // 8 bytes do not fit in 6
  EXPECT_FALSE(e.ok());
  EXPECT_EQ(e.size(), 6u);
  e.clear();
  EXPECT_TRUE(e.ok());
  EXPECT_EQ(e.size(), 0u);
}

// [UG] 5.e: targets in quarter-µs ("1500×4 = 6000"), 0 = no pulses; [SDK] serial timeout in 10 ms units.
TEST(MaestroProtocol, Units) {
  EXPECT_EQ(mm::to_quarter_us(1500.0), 6000);
  EXPECT_EQ(mm::to_quarter_us(1000.1), 4000);
  EXPECT_EQ(mm::to_quarter_us(0.0), 0);
  EXPECT_EQ(mm::to_quarter_us(-5.0), 0);
  EXPECT_EQ(mm::to_quarter_us(1e6), 0x3FFF);
  EXPECT_EQ(mm::serial_timeout_units(0.0), 0);
  EXPECT_EQ(mm::serial_timeout_units(0.25), 25);
  EXPECT_EQ(mm::serial_timeout_units(0.001), 1);  // rounded up: never shorter than asked
  EXPECT_EQ(mm::serial_timeout_units(1000.0), 65535);
}
