// papilio's Maestro USB backend, unchanged, against the lab's emulated Maestro (maestro_gadget on
// dummy_hcd + FunctionFS) through the real libusb and kernel: found by serial number, targets set
// and read back, a stalled request survived, the serial timeout armed (and tripping once papilio
// stops), and an unplug by unbinding the UDC: the bus reports the failure while it lasts (what
// makes the loop stop the sculpture) and reconnects when the device is back.
//   maestro_backend_lab --serial S [--model mini12] [--gadget /sys/kernel/config/usb_gadget/maestro]
#include <libusb-1.0/libusb.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

#include "papilio/hal/maestro/maestro_servo_bus.hpp"

namespace mm = papilio::hal::maestro;
namespace hal = papilio::hal;
using namespace std::chrono_literals;

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
  std::printf("maestro_backend_lab: %s: %s\n", ok ? "ok" : "FAIL", what.c_str());
  std::fflush(stdout);
  if (!ok) ++failures;
}

hal::ServoFrame frame(int channels, double base) {
  hal::ServoFrame f;
  f.count = channels;
  for (int c = 0; c < channels; ++c) f.pulse_us[static_cast<std::size_t>(c)] = base + 25.0 * c;
  return f;
}

// Feeds frames at 50 Hz until `done` or `limit`; true when `done` held.
template <class F>
bool drive(mm::MaestroServoBus& bus, const hal::ServoFrame& f, F&& done, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    bus.write(f);
    if (done()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return done();
}

bool positions_are(mm::MaestroServoBus& bus, const hal::ServoFrame& f) {
  hal::ServoFeedback fb;
  if (bus.read(fb) != hal::Status::ok || fb.count != f.count) return false;
  for (int c = 0; c < f.count; ++c)
    if (!fb.valid[static_cast<std::size_t>(c)] ||
        std::abs(fb.pulse_us[static_cast<std::size_t>(c)] - f.pulse_us[static_cast<std::size_t>(c)]) > 0.25)
      return false;
  return true;
}

bool write_udc(const std::string& gadget, const std::string& value) {
  std::ofstream f(gadget + "/UDC");
  f << value << "\n";
  f.flush();
  return static_cast<bool>(f);
}

// One control transfer through the real seam (for what the bus does not do by itself).
int raw(const mm::ControlSetup& s, unsigned char* data = nullptr) {
  std::string error;
  auto seam = mm::make_libusb_seam(error);
  std::vector<mm::UsbDeviceInfo> found;
  if (!seam || seam->list(mm::kVendorId, found) < 0 || found.empty()) return LIBUSB_ERROR_NO_DEVICE;
  std::unique_ptr<mm::UsbHandle> h;
  if (const int rc = seam->open(found.front(), h); rc < 0) return rc;
  return h->control(s.request_type, s.request, s.value, s.index, data, s.length, 1000);
}

}  // namespace

int main(int argc, char** argv) {
  std::string serial = "00012345", model = "mini12", gadget = "/sys/kernel/config/usb_gadget/maestro";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--serial")) serial = argv[i + 1];
    if (!std::strcmp(argv[i], "--model")) model = argv[i + 1];
    if (!std::strcmp(argv[i], "--gadget")) gadget = argv[i + 1];
  }
  mm::BusConfig c;
  c.name = "lab";
  c.link = mm::Link::usb;
  c.model = mm::model_by_key(model);
  c.serial_number = serial;
  c.channels = mm::info(*c.model).channels;
  c.serial_timeout_s = 0.5;
  c.response_timeout_s = 0.5;
  c.reconnect_min_s = 0.05;
  c.reconnect_max_s = 0.2;
  mm::MaestroServoBus bus(c);
  const hal::Status st = bus.open();
  check(st == hal::Status::ok, "open " + bus.name() + (st == hal::Status::ok ? "" : ": " + bus.open_error()));
  if (st != hal::Status::ok) return 1;
  check(bus.model() == c.model, "the device is the " + std::string(mm::info(*c.model).name));
  unsigned char p[2] = {};
  check(raw(mm::usb_get_parameter(mm::parameter::serial_timeout, 2), p) == 2 && mm::reply_u16(p[0], p[1]) == 50,
        "serial timeout armed: 50 x 10 ms");

  bus.set_enabled(true);
  const hal::ServoFrame a = frame(c.channels, 1200.0);
  check(drive(
            bus, a, [&] { return positions_are(bus, a); }, 3s),
        "targets set and read back on every channel");
  check(raw({mm::kRequestTypeIn, 0x7f, 0, 0, 2}, p) == LIBUSB_ERROR_PIPE, "an unknown request stalls");
  const hal::ServoFrame b = frame(c.channels, 1600.0);
  check(drive(
            bus, b, [&] { return positions_are(bus, b); }, 3s),
        "the bus carries on after the stall");

  // Unplug: unbind the UDC; the device disappears from the host.
  const auto ok_before = bus.stats().frames_ok;
  check(write_udc(gadget, ""), "unbind the UDC (unplug)");
  const bool gone = drive(
      bus, b, [&] { return bus.health().failing_for_ns > 0 && bus.stats().io_errors >= 1; }, 5s);
  check(gone, "the bus reports the device gone (failing, io errors " + std::to_string(bus.stats().io_errors) + ")");
  check(bus.write(b) == hal::Status::ok, "the loop's writes never block or fail meanwhile");
  check(write_udc(gadget, "dummy_udc.0"), "bind the UDC again (plug in)");
  const hal::ServoFrame d = frame(c.channels, 1400.0);
  const bool back = drive(
      bus, d, [&] { return bus.stats().reconnects >= 1 && positions_are(bus, d); }, 10s);
  check(back, "reconnected (" + std::to_string(bus.stats().reconnects) + ") and targets set again");
  check(bus.stats().frames_ok > ok_before && bus.health().failing_for_ns == 0, "healthy again");
  std::printf("maestro_backend_lab: %s\n", bus.stats_line().c_str());
  bus.close();

  // papilio has stopped: the serial timeout (0.5 s) trips and the Maestro reports it.
  std::this_thread::sleep_for(1000ms);
  unsigned char vars[256] = {};
  const mm::ControlSetup v = mm::usb_get_variables(*c.model);
  std::uint16_t errors = 0;
  const int n = raw(v, vars);
  const bool tripped = n == v.length &&
                       mm::parse_variables_errors(std::span(vars, static_cast<std::size_t>(n)), errors) &&
                       (errors & mm::error::serial_timeout) != 0;
  check(tripped, "the serial timeout tripped after papilio stopped (errors " + mm::describe_errors(errors) + ")");
  std::printf("maestro_backend_lab: %s (%d failure%s)\n", failures ? "FAIL" : "pass", failures,
              failures == 1 ? "" : "s");
  return failures ? 1 : 0;
}
