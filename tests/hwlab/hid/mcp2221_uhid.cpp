// An MCP2221A (04D8:00DD) with a PCA9685 behind it, emulated on /dev/uhid inside the lab guest:
// the kernel makes it a hidraw device, so real hidapi (and papilio's MCP2221A transport) talk to
// it exactly as to the chip. The protocol lives in the pure models of sim/ (Mcp2221Model,
// Pca9685Model); this program is only the uhid plumbing (linux/uhid.h) and a clock.
//
//   mcp2221_uhid [--serial S] [--state FILE] [--unplug-after N] [--replug S]
//
// --state FILE  rewrites FILE (atomically) every 50 ms and at exit with what the PCA9685 outputs:
//               "running 1", "frame_hz 50.03", "pulse <ch> <us>" per channel, and the counters.
// --unplug-after N  unplugs the device (UHID_DESTROY) once it has answered N reports (progress,
//               not time, so a slow guest unplugs at the same point of a run) ...
// --replug S    ... and plugs it in again S seconds later (a fresh PCA9685 at power-up); without
//               it, the program exits after the unplug.
// SIGTERM/SIGINT: destroy and exit 0.
#include <fcntl.h>
#include <linux/uhid.h>
#include <poll.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "papilio/sim/mcp2221_model.hpp"
#include "papilio/sim/pca9685_model.hpp"

namespace {

using papilio::sim::Mcp2221Model;
using papilio::sim::Pca9685Model;

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

// The MCP2221A's HID interface: a vendor page (FF00h) with one 64-byte input and one 64-byte
// output report, no report IDs.
const unsigned char kDescriptor[] = {
    0x06, 0x00, 0xFF,  // Usage Page (Vendor 0xFF00)
    0x09, 0x01,        // Usage (1)
    0xA1, 0x01,        // Collection (Application)
    0x15, 0x00,        //   Logical Minimum (0)
    0x26, 0xFF, 0x00,  //   Logical Maximum (255)
    0x75, 0x08,        //   Report Size (8)
    0x95, 0x40,        //   Report Count (64)
    0x09, 0x01,        //   Usage (1)
    0x81, 0x02,        //   Input (Data, Variable, Absolute)
    0x95, 0x40,        //   Report Count (64)
    0x09, 0x01,        //   Usage (1)
    0x91, 0x02,        //   Output (Data, Variable, Absolute)
    0xC0,              // End Collection
};

bool send(int fd, const uhid_event& ev) {
  const ssize_t n = write(fd, &ev, sizeof ev);
  if (n != static_cast<ssize_t>(sizeof ev)) {
    std::fprintf(stderr, "mcp2221_uhid: write to /dev/uhid: %s\n", n < 0 ? std::strerror(errno) : "short write");
    return false;
  }
  return true;
}

bool create(int fd, const std::string& serial) {
  uhid_event ev{};
  ev.type = UHID_CREATE2;
  std::snprintf(reinterpret_cast<char*>(ev.u.create2.name), sizeof ev.u.create2.name, "MCP2221 USB-I2C/UART Combo");
  std::snprintf(reinterpret_cast<char*>(ev.u.create2.phys), sizeof ev.u.create2.phys, "papilio-hwlab/uhid");
  std::snprintf(reinterpret_cast<char*>(ev.u.create2.uniq), sizeof ev.u.create2.uniq, "%s", serial.c_str());
  ev.u.create2.rd_size = sizeof kDescriptor;
  ev.u.create2.bus = 0x03;  // BUS_USB
  ev.u.create2.vendor = papilio::sim::mcp2221::kVendorId;
  ev.u.create2.product = papilio::sim::mcp2221::kProductId;
  ev.u.create2.version = 0x0100;
  std::memcpy(ev.u.create2.rd_data, kDescriptor, sizeof kDescriptor);
  return send(fd, ev);
}

bool destroy(int fd) {
  uhid_event ev{};
  ev.type = UHID_DESTROY;
  return send(fd, ev);
}

void write_state(const std::string& path, const Pca9685Model& pca, const Mcp2221Model& mcp, int plugs) {
  if (path.empty()) return;
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) return;
  std::fprintf(f, "plugs %d\nrunning %d\nframe_hz %.4f\nprescale %u\nmode1 %u\nmode2 %u\n", plugs,
               pca.running() ? 1 : 0, pca.frame_hz(), pca.reg(papilio::sim::pca9685::kPreScale),
               pca.reg(papilio::sim::pca9685::kMode1), pca.reg(papilio::sim::pca9685::kMode2));
  for (int ch = 0; ch < papilio::sim::pca9685::kChannels; ++ch)
    std::fprintf(f, "pulse %d %.3f\n", ch, pca.pulse_us(ch));
  const auto& s = mcp.stats();
  std::fprintf(
      f,
      "reports %llu\nbusy %llu\ntransfers %llu\nnacks %llu\ncancels %llu\nearly_restarts %llu\noutput_updates %llu\n",
      static_cast<unsigned long long>(s.reports), static_cast<unsigned long long>(s.busy_replies),
      static_cast<unsigned long long>(s.transfers_ok), static_cast<unsigned long long>(s.nacks),
      static_cast<unsigned long long>(s.cancels), static_cast<unsigned long long>(pca.stats().early_restarts),
      static_cast<unsigned long long>(pca.stats().output_updates));
  std::fclose(f);
  std::rename(tmp.c_str(), path.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  std::string serial = "PAPILIO-LAB-0001", state;
  unsigned long unplug_after = 0;
  double replug = -1.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--serial") serial = argv[i + 1];
    else if (a == "--state") state = argv[i + 1];
    else if (a == "--unplug-after") unplug_after = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--replug") replug = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "mcp2221_uhid: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  const int fd = open("/dev/uhid", O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    std::fprintf(stderr, "mcp2221_uhid: cannot open /dev/uhid: %s (is the uhid module loaded?)\n",
                 std::strerror(errno));
    return 1;
  }
  auto mcp = std::make_unique<Mcp2221Model>();
  auto pca = std::make_unique<Pca9685Model>();
  mcp->attach(*pca);
  if (!create(fd, serial)) return 1;
  int plugs = 1;
  bool plugged = true;
  double created = now_s(), last = created, unplugged_at = 0.0, last_state = 0.0;
  std::printf("mcp2221_uhid: 04D8:00DD serial %s created\n", serial.c_str());
  std::fflush(stdout);
  while (!g_stop) {
    const double t = now_s();
    if (plugged && unplug_after > 0 && mcp->stats().reports >= unplug_after) {
      destroy(fd);
      plugged = false;
      unplugged_at = t;
      write_state(state, *pca, *mcp, plugs);
      std::printf("mcp2221_uhid: unplugged after %llu reports, %.2f s\n",
                  static_cast<unsigned long long>(mcp->stats().reports), t - created);
      std::fflush(stdout);
      if (replug < 0.0) break;
    }
    if (!plugged && t - unplugged_at >= replug) {
      // A fresh chip pair, as after plugging the board in again.
      mcp = std::make_unique<Mcp2221Model>();
      pca = std::make_unique<Pca9685Model>();
      mcp->attach(*pca);
      if (!create(fd, serial)) return 1;
      plugged = true;
      last = t;
      unplug_after = 0;  // one unplug per run
      ++plugs;
      std::printf("mcp2221_uhid: plugged in again\n");
      std::fflush(stdout);
    }
    if (t - last_state > 0.05) {
      write_state(state, *pca, *mcp, plugs);
      last_state = t;
    }
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 5) <= 0) continue;
    uhid_event ev{};
    const ssize_t n = read(fd, &ev, sizeof ev);
    if (n <= 0 || !plugged) continue;  // events queued before an unplug have no device to answer
    const double now = now_s();
    mcp->advance_us((now - last) * 1e6);
    pca->advance_us((now - last) * 1e6);
    last = now;
    switch (ev.type) {
      case UHID_OUTPUT: {
        // hidraw passes the report-ID byte (0: the device has no numbered reports) in front.
        const std::uint8_t* data = ev.u.output.data;
        std::size_t size = ev.u.output.size;
        if (size == papilio::sim::mcp2221::kReportSize + 1) {
          ++data;
          --size;
        }
        const auto reply = mcp->handle({data, size});
        if (!reply) break;
        uhid_event in{};
        in.type = UHID_INPUT2;
        in.u.input2.size = static_cast<std::uint16_t>(reply->size());
        std::memcpy(in.u.input2.data, reply->data(), reply->size());
        send(fd, in);  // fails only for a device being destroyed; the host sees it gone
        break;
      }
      case UHID_GET_REPORT: {  // the chip has no feature reports
        uhid_event r{};
        r.type = UHID_GET_REPORT_REPLY;
        r.u.get_report_reply.id = ev.u.get_report.id;
        r.u.get_report_reply.err = EIO;
        send(fd, r);
        break;
      }
      case UHID_SET_REPORT: {
        uhid_event r{};
        r.type = UHID_SET_REPORT_REPLY;
        r.u.set_report_reply.id = ev.u.set_report.id;
        r.u.set_report_reply.err = EIO;
        send(fd, r);
        break;
      }
      default: break;  // UHID_START, UHID_OPEN, UHID_CLOSE, UHID_STOP
    }
  }
  if (plugged) destroy(fd);
  write_state(state, *pca, *mcp, plugs);
  close(fd);
  return 0;
}
