// `papilio emulate maestro`: a Pololu Maestro's serial command port on a pty (sim/
// maestro_serial_emulator), for trying a maestro-serial config and for the tests (docs/maestro.md).
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>

#include "papilio/app/cli/numbers.hpp"
#include "papilio/app/commands.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/run/stop_signals.hpp"
#include "papilio/hal/maestro/bus_config.hpp"
#include "papilio/sim/maestro_serial_emulator.hpp"

namespace papilio::app {

namespace {

namespace mm = hal::maestro;

struct MaestroArgs {
  std::string link, tty, model = "mini12", config, bus;
  double serial_timeout_ms = -1.0, duration_s = 0.0, error_at_s = -1.0, min_us = 500.0, max_us = 2500.0;
  int device_number = -1, error_bits = mm::error::serial_signal;
  bool pty = true;  // the default; --tty serves an existing tty instead
};

int run_maestro(const MaestroArgs& a) {
  sim::MaestroSerialEmulatorOptions o;
  o.link = a.link;
  o.tty = a.tty;
  std::string model = a.model;
  double timeout_ms = 0.0;
  if (!a.config.empty()) {  // the model, device number and serial timeout of the config's bus
    Settings s;
    try {
      s = load_settings(a.config);
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "papilio emulate maestro: config error: %s\n", e.what());
      return 2;
    }
    const mm::BusConfig* found = nullptr;
    for (const BusSettings& b : s.buses)
      if (b.config_as<mm::BusConfig>() && (a.bus.empty() || b.name == a.bus)) {
        found = b.config_as<mm::BusConfig>();
        break;
      }
    if (!found) {
      std::fprintf(
          stderr,
          "papilio emulate maestro: %s has no Maestro [[bus]]%s. Fix: name a config with a maestro-serial bus\n",
          a.config.c_str(), a.bus.empty() ? "" : fmt::format(" named \"{}\"", a.bus).c_str());
      return 2;
    }
    if (found->model) model = std::string(mm::info(*found->model).key);
    if (found->device_number >= 0) o.device.device_number = found->device_number;
    timeout_ms = found->serial_timeout_s * 1e3;
  }
  if (a.serial_timeout_ms >= 0.0) timeout_ms = a.serial_timeout_ms;
  if (a.device_number >= 0) o.device.device_number = a.device_number;
  const auto m = mm::model_by_key(model);
  if (!m) {
    std::fprintf(stderr, "papilio emulate maestro: --model %s: use one of %s\n", model.c_str(),
                 mm::model_keys().c_str());
    return 2;
  }
  o.model = *m;
  o.device.serial_timeout_units = mm::serial_timeout_units(timeout_ms * 1e-3);
  o.device.min_qus = mm::to_quarter_us(a.min_us);
  o.device.max_qus = mm::to_quarter_us(a.max_us);
  o.error_at_s = a.error_at_s;
  o.error_bits = static_cast<std::uint16_t>(a.error_bits);
  o.log = [](const std::string& line) {
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  };
  sim::MaestroSerialEmulator emulator(o);
  std::string error;
  if (!emulator.start(error)) {
    std::fprintf(stderr, "papilio emulate maestro: %s\n", error.c_str());
    return 1;
  }
  std::printf("papilio emulate maestro: serving a %s on %s (compact and Pololu protocol, device number %d, serial "
              "timeout %s)\n",
              std::string(mm::info(*m).name).c_str(), emulator.where().c_str(), o.device.device_number,
              o.device.serial_timeout_units ? fmt::format("{} ms", o.device.serial_timeout_units * 10).c_str() : "off");
  std::fflush(stdout);
  emulator.run(catch_stop_signals(), a.duration_s);
  std::printf("papilio emulate maestro: stats %s\n", emulator.stats_line().c_str());
  std::fflush(stdout);
  return 0;
}

}  // namespace

void register_emulate_maestro(CLI::App& emulate, int& exit_code) {
  auto a = std::make_shared<MaestroArgs>();
  auto* m = emulate.add_subcommand(
      "maestro", "A Pololu Maestro's serial command port on a pty: the compact and Pololu protocol, the Maestro's "
                 "speed and acceleration limits, a servo per channel, its errors and its serial timeout");
  m->add_flag("--pty", a->pty, "Serve on a new pty (the default); --link gives it a fixed name");
  auto* link = m->add_option("--link", a->link, "Make PATH a symlink to the pty, for a config's device = PATH");
  auto* tty = m->add_option("--tty", a->tty, "Serve on this existing tty instead (e.g. one end of a serial cable)");
  link->excludes(tty);
  m->add_option("--model", a->model, "micro6, mini12 (default), mini18 or mini24");
  m->add_option("--config,-c", a->config,
                "Take the model, device number and serial timeout from this config's Maestro bus")
      ->check(CLI::ExistingFile);
  m->add_option("--bus", a->bus, "The [[bus]] name in --config (default: its first Maestro bus)");
  m->add_option("--serial-timeout-ms", a->serial_timeout_ms,
                "The serial timeout, as set in the Maestro Control Center (default: the config's, else off)")
      ->check(finite_number(0.0, 655350.0));
  m->add_option("--device-number", a->device_number, "The Pololu protocol device number (default 12)")
      ->check(whole_number(0, 127));
  m->add_option("--min-us", a->min_us, "Each channel's minimum pulse (default 500; the factory setting is 992)")
      ->check(finite_number(64.0, 4000.0));
  m->add_option("--max-us", a->max_us, "Each channel's maximum pulse (default 2500; the factory setting is 2000)")
      ->check(finite_number(64.0, 4000.0));
  m->add_option("--duration", a->duration_s, "Stop after this many seconds (default: until Ctrl-C)")
      ->check(positive_number());
  m->add_option("--error-at", a->error_at_s, "Fault: raise --error-bits this many seconds after the first command")
      ->check(nonnegative_number());
  m->add_option("--error-bits", a->error_bits, "The error bits to raise (default 1, serial signal error)")
      ->check(whole_number(1, 0x1ff));
  m->callback([a, &exit_code] { exit_code = run_maestro(*a); });
}

}  // namespace papilio::app
