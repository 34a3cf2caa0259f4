// A Pololu Maestro on the Linux USB gadget stack, for the hardware lab (runs in the guest, as root):
// a configfs gadget with the Maestro's VID:PID and serial number, one FunctionFS function whose
// descriptors ask for every control request (FUNCTIONFS_ALL_CTRL_RECIP, so the Maestro's
// device-recipient vendor requests reach us), bound to dummy_udc.0. Each request goes to the
// device model of sim/ (MaestroDevice), stepped in real time; a request the model refuses is
// stalled by doing its ep0 transfer in the wrong direction (docs/hwlab.md). The host side (libusb,
// papilio's backend) sees a real USB device through the real kernel drivers.
//
//   maestro_gadget [--model micro6|mini12|mini18|mini24] [--serial S] [--udc dummy_udc.0]
//
// It prints "maestro_gadget: ready" once the UDC is bound, serves until SIGTERM, then unbinds and
// removes the gadget. Unbinding the UDC meanwhile (echo "" > .../UDC) unplugs the device; writing
// the UDC name back plugs it in again (the script does both for the unplug test).
#include <fcntl.h>
#include <linux/usb/ch9.h>
#include <linux/usb/functionfs.h>
#include <poll.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "papilio/sim/maestro_device.hpp"

namespace {

namespace mm = papilio::hal::maestro;

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

const std::string kGadget = "/sys/kernel/config/usb_gadget/maestro";
const std::string kFfsMount = "/dev/ffs-maestro";

bool write_file(const std::string& path, const std::string& text) {
  const int fd = ::open(path.c_str(), O_WRONLY);
  if (fd < 0) {
    std::fprintf(stderr, "maestro_gadget: cannot open %s: %s\n", path.c_str(), std::strerror(errno));
    return false;
  }
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  if (!ok)
    std::fprintf(stderr, "maestro_gadget: cannot write '%s' to %s: %s\n", text.c_str(), path.c_str(),
                 std::strerror(errno));
  ::close(fd);
  return ok;
}

bool make_dir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) return true;
  std::fprintf(stderr, "maestro_gadget: cannot create %s: %s\n", path.c_str(), std::strerror(errno));
  return false;
}

void put32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put32_at(std::vector<std::uint8_t>& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}

// FunctionFS v2 descriptors: one vendor-specific interface without endpoints (the Maestro's native
// interface is control transfers only), for full and high speed, and every control request for us.
std::vector<std::uint8_t> descriptors() {
  std::vector<std::uint8_t> b;
  put32(b, FUNCTIONFS_DESCRIPTORS_MAGIC_V2);
  put32(b, 0);  // length, below
  put32(b, FUNCTIONFS_HAS_FS_DESC | FUNCTIONFS_HAS_HS_DESC | FUNCTIONFS_ALL_CTRL_RECIP);
  put32(b, 1);  // fs_count
  put32(b, 1);  // hs_count
  const std::uint8_t interface[9] = {9, USB_DT_INTERFACE, 0, 0, 0, USB_CLASS_VENDOR_SPEC, 0, 0, 1};
  for (int speed = 0; speed < 2; ++speed) b.insert(b.end(), interface, interface + 9);
  put32_at(b, 4, static_cast<std::uint32_t>(b.size()));
  return b;
}

std::vector<std::uint8_t> strings() {
  std::vector<std::uint8_t> b;
  put32(b, FUNCTIONFS_STRINGS_MAGIC);
  put32(b, 0);
  put32(b, 1);  // str_count
  put32(b, 1);  // lang_count
  b.push_back(0x09);
  b.push_back(0x04);  // en-US
  const char name[] = "Pololu Maestro";
  b.insert(b.end(), name, name + sizeof name);  // with its NUL
  put32_at(b, 4, static_cast<std::uint32_t>(b.size()));
  return b;
}

bool setup_gadget(const mm::ModelInfo& m, const std::string& serial) {
  char pid[8];
  std::snprintf(pid, sizeof pid, "0x%04x", m.product_id);
  const std::string product = std::string(m.name) + " servo controller";
  return make_dir(kGadget) && write_file(kGadget + "/idVendor", "0x1ffb") && write_file(kGadget + "/idProduct", pid) &&
         write_file(kGadget + "/bcdUSB", "0x0200") && write_file(kGadget + "/bcdDevice", "0x0100") &&
         make_dir(kGadget + "/strings/0x409") &&
         write_file(kGadget + "/strings/0x409/manufacturer", "Pololu Corporation") &&
         write_file(kGadget + "/strings/0x409/product", product) &&
         write_file(kGadget + "/strings/0x409/serialnumber", serial) && make_dir(kGadget + "/configs/c.1") &&
         make_dir(kGadget + "/configs/c.1/strings/0x409") &&
         write_file(kGadget + "/configs/c.1/strings/0x409/configuration", "Maestro") &&
         write_file(kGadget + "/configs/c.1/MaxPower", "100") && make_dir(kGadget + "/functions/ffs.maestro");
}

void teardown_gadget() {
  const int udc = ::open((kGadget + "/UDC").c_str(), O_WRONLY);  // unbind, if the script has not
  if (udc >= 0) {
    (void)!::write(udc, "\n", 1);
    ::close(udc);
  }
  ::unlink((kGadget + "/configs/c.1/ffs.maestro").c_str());
  ::rmdir((kGadget + "/configs/c.1/strings/0x409").c_str());
  ::rmdir((kGadget + "/configs/c.1").c_str());
  ::umount(kFfsMount.c_str());
  ::rmdir((kGadget + "/functions/ffs.maestro").c_str());
  ::rmdir((kGadget + "/strings/0x409").c_str());
  ::rmdir(kGadget.c_str());
}

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

// Answers one SETUP event from the model: IN data or an OUT status stage, or a stall.
void answer(int ep0, papilio::sim::MaestroDevice& device, const usb_ctrlrequest& req, unsigned long& stalls) {
  const mm::ControlSetup setup{req.bRequestType, req.bRequest, le16toh(req.wValue), le16toh(req.wIndex),
                               le16toh(req.wLength)};
  std::uint8_t out_data[256] = {};
  if (!setup.in() && setup.length > 0) {
    const ssize_t n = ::read(ep0, out_data, std::min<std::size_t>(setup.length, sizeof out_data));
    if (n < 0) return;
  }
  const papilio::sim::ControlResult r = device.control(setup, std::span(out_data, setup.in() ? 0 : setup.length));
  if (r.stall) {
    ++stalls;
    // Stall: the data or status stage in the wrong direction (FunctionFS halts ep0 then).
    if (setup.in()) (void)!::read(ep0, out_data, 0);
    else (void)!::write(ep0, out_data, 0);
    return;
  }
  if (setup.in()) (void)!::write(ep0, r.data.data(), r.length);
  else if (setup.length == 0) (void)!::read(ep0, out_data, 0);  // the status stage
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_key = "micro6", serial = "00012345", udc = "dummy_udc.0";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--model") model_key = argv[i + 1];
    else if (a == "--serial") serial = argv[i + 1];
    else if (a == "--udc") udc = argv[i + 1];
    else {
      std::fprintf(stderr, "maestro_gadget: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  const auto model = mm::model_by_key(model_key);
  if (!model) {
    std::fprintf(stderr, "maestro_gadget: --model %s: use one of %s\n", model_key.c_str(), mm::model_keys().c_str());
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const mm::ModelInfo& m = mm::info(*model);
  if (!setup_gadget(m, serial)) return 1;
  if (!make_dir(kFfsMount) || ::mount("maestro", kFfsMount.c_str(), "functionfs", 0, nullptr) != 0) {
    std::fprintf(stderr, "maestro_gadget: cannot mount functionfs at %s: %s\n", kFfsMount.c_str(),
                 std::strerror(errno));
    teardown_gadget();
    return 1;
  }
  const int ep0 = ::open((kFfsMount + "/ep0").c_str(), O_RDWR);
  const auto descs = descriptors();
  const auto strs = strings();
  if (ep0 < 0 || ::write(ep0, descs.data(), descs.size()) != static_cast<ssize_t>(descs.size()) ||
      ::write(ep0, strs.data(), strs.size()) != static_cast<ssize_t>(strs.size())) {
    std::fprintf(stderr, "maestro_gadget: FunctionFS refused the descriptors: %s\n", std::strerror(errno));
    teardown_gadget();
    return 1;
  }
  if (::symlink((kGadget + "/functions/ffs.maestro").c_str(), (kGadget + "/configs/c.1/ffs.maestro").c_str()) != 0 &&
      errno != EEXIST) {
    std::fprintf(stderr, "maestro_gadget: cannot link the function: %s\n", std::strerror(errno));
    teardown_gadget();
    return 1;
  }
  if (!write_file(kGadget + "/UDC", udc)) {
    teardown_gadget();
    return 1;
  }
  std::printf("maestro_gadget: ready: %s (1ffb:%04x) serial %s on %s\n", std::string(m.name).c_str(), m.product_id,
              serial.c_str(), udc.c_str());
  std::fflush(stdout);

  papilio::sim::MaestroDevice device(*model);
  unsigned long requests = 0, stalls = 0, binds = 0, unbinds = 0;
  double last = now_s();
  while (!g_stop) {
    pollfd p{ep0, POLLIN, 0};
    const int r = ::poll(&p, 1, 2);
    const double t = now_s();
    device.step(t - last);
    last = t;
    if (r <= 0 || (p.revents & POLLIN) == 0) continue;
    usb_functionfs_event events[4];
    const ssize_t n = ::read(ep0, events, sizeof events);
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      std::fprintf(stderr, "maestro_gadget: ep0 read: %s\n", std::strerror(errno));
      break;
    }
    for (ssize_t i = 0; i < n / static_cast<ssize_t>(sizeof events[0]); ++i) {
      switch (events[i].type) {
        case FUNCTIONFS_SETUP:
          ++requests;
          answer(ep0, device, events[i].u.setup, stalls);
          break;
        case FUNCTIONFS_BIND: ++binds; break;
        case FUNCTIONFS_UNBIND: ++unbinds; break;
        default: break;
      }
    }
  }
  const auto& s = device.stats();
  std::printf("maestro_gadget: stats requests=%lu stalls=%lu binds=%lu unbinds=%lu set_target=%llu "
              "get_variables=%llu get_servo_settings=%llu clear_errors=%llu set_parameter=%llu serial_timeouts=%llu\n",
              requests, stalls, binds, unbinds, static_cast<unsigned long long>(s.set_target),
              static_cast<unsigned long long>(s.get_variables), static_cast<unsigned long long>(s.get_servo_settings),
              static_cast<unsigned long long>(s.clear_errors), static_cast<unsigned long long>(s.set_parameter),
              static_cast<unsigned long long>(s.serial_timeouts));
  std::fflush(stdout);
  ::close(ep0);
  teardown_gadget();
  return 0;
}
