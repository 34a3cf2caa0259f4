// The lab's proof that the uhid MCP2221A is an MCP2221A to hidapi: plain hidapi (hidraw backend),
// no papilio code. Enumerates 04D8:00DD, opens it, and speaks the datasheet's reports by hand
// (MCP2221A data sheet section 3.1): set the I2C speed, initialise the PCA9685 (sleep, prescale,
// totem pole, wake, restart), write all 16 channels in one 65-byte I2C write (two reports), read
// PRE_SCALE back (write without STOP, read with repeated START, Get I2C Data), see a NACK and
// cancel it; then checks, in the emulator's state file, the pulse each channel now makes.
//   hid_smoke --serial S --state FILE
#include <hidapi/hidapi.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Bytes = std::vector<std::uint8_t>;
hid_device* g_dev = nullptr;

[[noreturn]] void fail(const std::string& why) {
  std::fprintf(stderr, "hid_smoke: FAIL: %s\n", why.c_str());
  std::exit(1);
}

std::string narrow(const wchar_t* w) {
  std::string s;
  for (; w && *w; ++w) s += static_cast<char>(*w);
  return s;
}

// One command: 65 bytes out (report ID 0 first), the 64-byte reply in.
Bytes xfer(const Bytes& report) {
  unsigned char out[65] = {0};
  std::memcpy(out + 1, report.data(), report.size());
  if (hid_write(g_dev, out, sizeof out) != static_cast<int>(sizeof out)) fail("hid_write: " + narrow(hid_error(g_dev)));
  unsigned char in[64] = {0};
  const int n = hid_read_timeout(g_dev, in, sizeof in, 2000);
  if (n != 64) fail("hid_read_timeout returned " + std::to_string(n));
  if (in[0] != report[0]) fail("reply to command " + std::to_string(report[0]) + " echoes " + std::to_string(in[0]));
  return Bytes(in, in + 64);
}

Bytes status() { return xfer({0x10}); }

void wait_idle(const char* what) {
  for (int i = 0; i < 200; ++i) {
    const Bytes s = status();
    if (s[20] & 0x40) fail(std::string(what) + ": not acknowledged");
    if (s[8] == 0x00) return;
    usleep(200);
  }
  fail(std::string(what) + ": the engine never went idle");
}

void i2c_write(std::uint8_t addr, const Bytes& data, const char* what) {
  for (std::size_t off = 0; off < data.size(); off += 60) {
    const std::size_t n = std::min<std::size_t>(60, data.size() - off);
    Bytes r{0x90, static_cast<std::uint8_t>(data.size() & 0xFF), static_cast<std::uint8_t>(data.size() >> 8),
            static_cast<std::uint8_t>(addr << 1)};
    r.insert(r.end(), data.begin() + static_cast<long>(off), data.begin() + static_cast<long>(off + n));
    int tries = 0;
    while (xfer(r)[1] == 0x01)
      if (++tries > 100) fail(std::string(what) + ": engine busy");
  }
  wait_idle(what);
}

int counts_for(double us) { return static_cast<int>(std::lround(us * 25e6 / 122.0 / 1e6)); }

}  // namespace

int main(int argc, char** argv) {
  std::string serial, state;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--serial")) serial = argv[i + 1];
    if (!std::strcmp(argv[i], "--state")) state = argv[i + 1];
  }
  if (hid_init() != 0) fail("hid_init");
  hid_device_info* list = hid_enumerate(0x04D8, 0x00DD);
  int found = 0;
  std::string path;
  for (hid_device_info* d = list; d; d = d->next) {
    ++found;
    std::printf("hid_smoke: found %s serial '%s' usage page %04x usage %04x interface %d\n", d->path,
                narrow(d->serial_number).c_str(), d->usage_page, d->usage, d->interface_number);
    if (narrow(d->serial_number) != serial) fail("serial is '" + narrow(d->serial_number) + "', not '" + serial + "'");
    if (d->usage_page != 0xFF00) fail("usage page is not the vendor page FF00h");
    path = d->path;
  }
  hid_free_enumeration(list);
  if (found != 1) fail("expected one 04D8:00DD device, found " + std::to_string(found));
  g_dev = hid_open_path(path.c_str());
  if (!g_dev) fail("hid_open_path " + path);

  // Status/Set Parameters: 400 kHz is divider 27 (Table 3-1); the reply says it is considered.
  Bytes r = xfer({0x10, 0x00, 0x00, 0x20, 27});
  if (r[3] != 0x20 || r[4] != 27) fail("set speed: reply byte 3 = " + std::to_string(r[3]));

  // PCA9685 at 0x40: sleep + auto-increment, prescale 121 (50 Hz), totem pole, wake, restart.
  i2c_write(0x40, {0x00, 0x30}, "MODE1 sleep");
  i2c_write(0x40, {0xFE, 121}, "PRE_SCALE");
  i2c_write(0x40, {0x01, 0x04}, "MODE2");
  i2c_write(0x40, {0x00, 0x20}, "MODE1 wake");
  usleep(1000);
  i2c_write(0x40, {0x00, 0xA0}, "MODE1 restart");
  Bytes frame{0x06};
  for (int ch = 0; ch < 16; ++ch) {
    const int off = counts_for(1000.0 + 60.0 * ch);
    frame.insert(frame.end(), {0, 0, static_cast<std::uint8_t>(off & 0xFF), static_cast<std::uint8_t>(off >> 8)});
  }
  i2c_write(0x40, frame, "frame");  // 65 bytes: two reports, one I2C write

  // Read PRE_SCALE back: write without STOP, read with repeated START, Get I2C Data.
  xfer({0x94, 1, 0, 0x80, 0xFE});
  wait_idle("select PRE_SCALE");
  xfer({0x93, 1, 0, 0x81});
  for (int i = 0; i < 200 && status()[8] != 0x55; ++i) usleep(200);
  r = xfer({0x40});
  if (r[1] != 0x00 || r[3] != 1 || r[4] != 121) fail("PRE_SCALE read back as " + std::to_string(r[4]));

  // Nobody at 0x41: the status shows the NACK; cancel frees the engine (Table 3-2 byte 2 = 0x10).
  xfer({0x90, 1, 0, 0x82, 0x00});
  bool nack = false;
  for (int i = 0; i < 200 && !nack; ++i) {
    nack = (status()[20] & 0x40) != 0;
    if (!nack) usleep(200);
  }
  if (!nack) fail("no NACK for address 0x41");
  if (xfer({0x10, 0x00, 0x10})[2] != 0x10) fail("cancel was not marked");
  hid_close(g_dev);
  hid_exit();

  // The emulator's PCA9685 makes the pulses the frame asked for (one count is 4.88 µs).
  usleep(200000);
  std::ifstream in(state);
  std::map<int, double> pulse;
  std::string key, line;
  bool running = false;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    ls >> key;
    if (key == "running") ls >> running;
    if (key == "pulse") {
      int ch = 0;
      double us = 0;
      ls >> ch >> us;
      pulse[ch] = us;
    }
  }
  if (!running) fail("the PCA9685 is not running after the restart");
  for (int ch = 0; ch < 16; ++ch)
    if (std::fabs(pulse[ch] - (1000.0 + 60.0 * ch)) > 5.0)
      fail("channel " + std::to_string(ch) + " pulses " + std::to_string(pulse[ch]) + " us");
  std::printf(
      "hid_smoke: ok: enumerated, 16 channels at 50 Hz from one 65-byte write, PRE_SCALE read back, NACK cancelled\n");
  return 0;
}
