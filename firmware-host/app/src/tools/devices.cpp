// `papilio devices`: the servo controllers and serial ports plugged in, with what a config needs
// to name them: Maestros (libusb: model, serial number, channels), MCP2221A USB-I2C bridges
// (hidapi), and serial ports by their stable /dev/serial/by-id names.
#include <hidapi/hidapi.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "papilio/app/commands.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/hal/maestro/protocol.hpp"
#include "papilio/hal/maestro/usb_seam.hpp"

namespace papilio::app {

namespace {

namespace mm = hal::maestro;
namespace fs = std::filesystem;

// Maestros on USB; returns how many.
int list_maestros() {
  std::string error;
  const auto seam = mm::make_libusb_seam(error);
  if (!seam) {
    std::printf("USB        %s\n", error.c_str());
    return 0;
  }
  std::vector<mm::UsbDeviceInfo> found;
  if (const int rc = seam->list(mm::kVendorId, found); rc < 0) {
    std::printf("USB        cannot list devices: %s\n", mm::usb_error_text(rc).c_str());
    return 0;
  }
  int n = 0;
  for (const mm::UsbDeviceInfo& d : found) {
    const auto model = mm::model_by_product(d.product_id);
    if (!model) continue;
    ++n;
    const mm::ModelInfo& i = mm::info(*model);
    std::printf("Maestro    %s (1ffb:%04x), serial %s, %d channels, USB bus %d device %d\n",
                std::string(i.name).c_str(), d.product_id,
                d.serial_number.empty() ? "unreadable" : d.serial_number.c_str(), i.channels, d.bus, d.address);
    if (d.serial_number.empty())
      std::printf("           (no access to it: install packaging/udev/60-papilio-maestro.rules, docs/maestro.md)\n");
    else
      std::printf("           [[bus]] type = \"maestro-usb\", model = \"%s\", serial_number = \"%s\"\n",
                  std::string(i.key).c_str(), d.serial_number.c_str());
  }
  return n;
}

// MCP2221A USB-I2C bridges (04D8:00DD) through hidapi; returns how many.
int list_mcp2221() {
  if (hid_init() != 0) {
    std::printf("HID        hidapi cannot start\n");
    return 0;
  }
  int n = 0;
  hid_device_info* all = hid_enumerate(0x04d8, 0x00dd);
  for (const hid_device_info* d = all; d; d = d->next) {
    ++n;
    std::string serial;
    for (const wchar_t* c = d->serial_number; c && *c; ++c) serial += static_cast<char>(*c < 128 ? *c : '?');
    std::printf("MCP2221A   USB-I2C bridge (04d8:00dd), serial %s, %s\n",
                serial.empty() ? "unreadable" : serial.c_str(), d->path ? d->path : "?");
  }
  hid_free_enumeration(all);
  hid_exit();
  return n;
}

// Serial ports by their stable names; returns how many.
int list_serial_ports() {
  std::error_code ec;
  const fs::path dir = "/dev/serial/by-id";
  if (!fs::is_directory(dir, ec)) return 0;
  int n = 0;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    ++n;
    const std::string name = entry.path().filename().string();
    const fs::path target = fs::weakly_canonical(entry.path(), ec);
    std::string what;
    if (name.find("Pololu") != std::string::npos && name.find("Maestro") != std::string::npos)
      what = name.ends_with("-if00")   ? " (a Maestro's command port: maestro-serial)"
             : name.ends_with("-if02") ? " (a Maestro's TTL port)"
                                       : "";
    std::printf("serial     %s -> %s%s\n", entry.path().c_str(), target.c_str(), what.c_str());
  }
  return n;
}

int run_devices() {
  const int maestros = list_maestros();
  const int bridges = list_mcp2221();
  const int ports = list_serial_ports();
  if (maestros + bridges + ports == 0)
    std::printf("papilio devices: no Maestro, no MCP2221A and no serial port found (plugged in? USB cable with data "
                "lines? permissions: docs/maestro.md, \"udev\")\n");
  else
    std::printf("papilio devices: %d Maestro%s, %d MCP2221A, %d serial port%s\n", maestros, maestros == 1 ? "" : "s",
                bridges, ports, ports == 1 ? "" : "s");
  // What a [[bus]] can name, from the backend registry (docs/config.md, docs/architecture.md).
  std::printf("bus types  what this papilio drives, as [[bus]] type = ...\n");
  for (const std::string_view type : bus_backends().types())
    std::printf("  %-16s %s\n", std::string(type).c_str(), std::string(bus_backends().find(type)->summary).c_str());
  return 0;
}

}  // namespace

void register_devices(CLI::App& app, int& exit_code) {
  auto* d = app.add_subcommand("devices", "List the servo controllers (Maestro, MCP2221A) and serial ports plugged in");
  d->callback([&exit_code] { exit_code = run_devices(); });
}

}  // namespace papilio::app
