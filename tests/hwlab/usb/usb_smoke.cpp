// Smoke test of the lab's emulated Maestro through plain libusb-1.0 control transfers (guest side):
// the device enumerates with Pololu's VID, the model's PID and its serial number, takes a target,
// reports it back in the layout Pololu's USB SDK documents, stalls a request it does not know
// (LIBUSB_ERROR_PIPE) and keeps answering after the stall.
//   usb_smoke --pid 0x0089 --serial 00012345
#include <libusb-1.0/libusb.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "papilio/hal/maestro/protocol.hpp"

namespace mm = papilio::hal::maestro;

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
  std::printf("usb_smoke: %s: %s\n", ok ? "ok" : "FAIL", what.c_str());
  if (!ok) ++failures;
}

int transfer(libusb_device_handle* h, const mm::ControlSetup& s, unsigned char* data = nullptr) {
  return libusb_control_transfer(h, s.request_type, s.request, s.value, s.index, data, s.length, 1000);
}

}  // namespace

int main(int argc, char** argv) {
  std::uint16_t pid = 0x0089;
  std::string serial = "00012345";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--pid")) pid = static_cast<std::uint16_t>(std::strtoul(argv[i + 1], nullptr, 0));
    if (!std::strcmp(argv[i], "--serial")) serial = argv[i + 1];
  }
  const auto model = mm::model_by_product(pid);
  if (!model) {
    std::fprintf(stderr, "usb_smoke: --pid 0x%04x is no Maestro\n", pid);
    return 2;
  }
  libusb_context* ctx = nullptr;
  if (int rc = libusb_init(&ctx); rc != 0) {
    std::fprintf(stderr, "usb_smoke: libusb_init: %s\n", libusb_strerror(rc));
    return 1;
  }
  libusb_device_handle* h = libusb_open_device_with_vid_pid(ctx, mm::kVendorId, pid);
  char id[16];
  std::snprintf(id, sizeof id, "1ffb:%04x", pid);
  check(h != nullptr, std::string("libusb finds and opens ") + id);
  if (!h) {
    libusb_exit(ctx);
    return 1;
  }
  libusb_device_descriptor dd{};
  libusb_get_device_descriptor(libusb_get_device(h), &dd);
  unsigned char text[64] = {};
  const int n = libusb_get_string_descriptor_ascii(h, dd.iSerialNumber, text, sizeof text);
  check(n > 0 && serial == reinterpret_cast<char*>(text),
        "serial number " + std::string(reinterpret_cast<char*>(text)));

  check(transfer(h, mm::usb_set_target(1, 6000)) == 0, "set target channel 1 = 6000 (1500 us)");
  check(transfer(h, mm::usb_set_speed(2, 140)) == 0, "set speed channel 2 = 140");
  check(transfer(h, mm::usb_set_acceleration(2, 7)) == 0, "set acceleration channel 2 = 7");
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  unsigned char buf[256] = {};
  const mm::ControlSetup read =
      *model == mm::Model::micro6 ? mm::usb_get_variables(*model) : mm::usb_get_servo_settings(*model);
  const int got = transfer(h, read, buf);
  check(got == read.length,
        "servo status reply of " + std::to_string(got) + " bytes (want " + std::to_string(read.length) + ")");
  mm::ServoStatus s1, s2;
  const std::span<const std::uint8_t> reply(buf, got > 0 ? static_cast<std::size_t>(got) : 0);
  // Parsed first: the messages below show what was read.
  const bool got1 = mm::parse_servo_status(reply, mm::servo_status_offset(*model, 1), s1);
  const bool got2 = mm::parse_servo_status(reply, mm::servo_status_offset(*model, 2), s2);
  check(got1 && s1.position == 6000 && s1.target == 6000,
        "channel 1 position " + std::to_string(s1.position) + " target " + std::to_string(s1.target));
  check(got2 && s2.speed == 140 && s2.acceleration == 7,
        "channel 2 speed " + std::to_string(s2.speed) + " acceleration " + std::to_string(s2.acceleration));

  check(transfer(h, mm::usb_set_parameter(mm::parameter::serial_timeout, 50, 2)) == 0, "set serial timeout 0.5 s");
  unsigned char p[2] = {};
  const int pn = transfer(h, mm::usb_get_parameter(mm::parameter::serial_timeout, 2), p);
  check(pn == 2 && mm::reply_u16(p[0], p[1]) == 50,
        "read serial timeout back: " + std::to_string(mm::reply_u16(p[0], p[1])));
  check(transfer(h, mm::usb_set_parameter(mm::parameter::serial_timeout, 0, 2)) == 0, "serial timeout off again");

  check(transfer(h, {0x40, 0x7e, 0, 0, 0}) == LIBUSB_ERROR_PIPE, "an unknown OUT request stalls (LIBUSB_ERROR_PIPE)");
  check(transfer(h, {0xC0, 0x7f, 0, 0, 4}, buf) == LIBUSB_ERROR_PIPE, "an unknown IN request stalls");
  check(transfer(h, mm::usb_set_target(6 * 4, 6000)) == LIBUSB_ERROR_PIPE, "a channel past the last stalls");
  check(transfer(h, mm::usb_clear_errors()) == 0, "the device answers after the stalls (clear errors)");
  unsigned char vars[256] = {};
  const int vn = transfer(h, mm::usb_get_variables(*model), vars);
  std::uint16_t errors = 0xffff;
  check(vn > 0 && mm::parse_variables_errors(std::span(vars, static_cast<std::size_t>(vn)), errors) && errors == 0,
        "no errors after clear errors");
  libusb_close(h);
  libusb_exit(ctx);
  std::printf("usb_smoke: %s (%d failure%s)\n", failures ? "FAIL" : "pass", failures, failures == 1 ? "" : "s");
  return failures ? 1 : 0;
}
