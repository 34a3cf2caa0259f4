#pragma once
// A Maestro on a serial port (`papilio emulate maestro`): the device model of maestro_device.hpp
// behind a pty (or any tty), stepped every millisecond of real time, answering the compact and
// Pololu protocol as the Maestro's command port does. A symlink can give the pty a fixed name for
// a config's `device`. Faults can be injected: error bits raised at a time, as a glitch would.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "papilio/sim/maestro_device.hpp"

namespace papilio::sim {

struct MaestroSerialEmulatorOptions {
  hal::maestro::Model model = hal::maestro::Model::mini12;
  MaestroDeviceOptions device{};
  std::string tty;           ///< serve on this tty; empty: a new pty
  std::string link;          ///< pty: a symlink to its slave here (replaced if it exists)
  double error_at_s = -1.0;  ///< raise `error_bits` this long after the first command (-1: never)
  std::uint16_t error_bits = hal::maestro::error::serial_signal;
  std::function<void(const std::string&)> log;  ///< messages; default: stderr
};

class MaestroSerialEmulator {
 public:
  explicit MaestroSerialEmulator(MaestroSerialEmulatorOptions options);
  ~MaestroSerialEmulator();
  MaestroSerialEmulator(const MaestroSerialEmulator&) = delete;
  MaestroSerialEmulator& operator=(const MaestroSerialEmulator&) = delete;

  /// Opens the pty or tty. False with `error` set when it cannot.
  bool start(std::string& error);
  /// The path papilio opens: the pty's slave (or the link), or the tty.
  std::string where() const;
  /// Serves until `stop` becomes true, or for `duration_s` (0: no limit).
  void run(const std::atomic<bool>& stop, double duration_s = 0.0);

  /// Snapshots, safe from any thread.
  MaestroDeviceStats stats() const;
  std::string stats_line() const;
  std::uint16_t errors() const;
  std::uint16_t target(int channel) const;
  bool pulsing(int channel) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace papilio::sim
