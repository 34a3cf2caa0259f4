#pragma once
// Loading a sculpture config (TOML). Typed getters with bounds, after Klipper's configfile: every
// error names the file, the line, the [section] and key, what is allowed, and how to fix it.
#include <toml++/toml.h>

#include <array>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/app/config/calibration_file.hpp"
#include "papilio/app/config/gpio_settings.hpp"
#include "papilio/configfile/section.hpp"
#include "papilio/control/joint.hpp"
#include "papilio/control/limiter.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/model.hpp"
#include "papilio/flight/worker_pool.hpp"
#include "papilio/hal/bus_backend.hpp"
#include "papilio/panel/panel_settings.hpp"
#include "papilio/show/show_settings.hpp"

namespace papilio::app {

using configfile::closest_match;
using configfile::ConfigError;
using configfile::ConfigSection;

/// How the loop reports, and how it asks the kernel for real time. Its period ([loop] period_s) is
/// the control loop's own parameter: Settings::period_s().
struct LoopSettings {
  double status_interval_s = 0.25;  ///< status line refresh, wall-clock seconds
  bool realtime = true;             ///< ask for SCHED_FIFO (a warning, not a failure, if refused)
  int rt_priority = 50;
  bool lock_memory = true;  ///< mlockall (a warning if refused)
  int period_line = 0;      ///< where period_s (or [loop]) stands in the config, for messages
};

/// One [[bus]]: its name and type, and what its backend read from the rest of its keys.
struct BusSettings {
  std::string name;
  std::string type;      ///< a registered type: "sim", "modbus-tcp", ...
  int channels = 16;     ///< config->channel_count()
  bool critical = true;  ///< false: its loss leaves the other buses flying (control::Sculpture::bus_critical)
  const hal::BusBackend* backend = nullptr;             ///< the registry's entry for `type`
  std::shared_ptr<const hal::BusBackendConfig> config;  ///< what the backend read
  int line = 0;

  /// The backend's own settings as `T` (e.g. hal::modbus::BusConfig); null for another backend.
  template <class T>
  const T* config_as() const {
    return hal::backend_config_as<T>(config);
  }
};

/// The servo-bus backends this program has (backends.cpp: one registration line each).
const hal::BusBackendRegistry& bus_backends();

/// Trace CSV output.
struct TraceSettings {
  std::string path;     ///< empty: no trace unless --trace
  int every_ticks = 1;  ///< one row every this many ticks
};

/// One [[butterfly]] of a flock (docs/flock.md): the room's [flight], [maneuver] and [target] with
/// what it sets of its own.
struct ButterflySettings {
  std::string name;
  flight::FlightParams flight;  ///< everything it flies by
  std::string leader;           ///< the butterfly whose place on a shared path it keeps (empty: none)
  flight::PathPlace place;      ///< ... as an index, and how far behind
  int line = 0;
};

/// Everything a config sets.
struct Settings {
  std::string file;  ///< where it came from (empty for the built-in defaults)
  flight::FlightParams flight;
  std::optional<double> manual_speed;  ///< [maneuver] speed
  double tempo = 1.0;                  ///< [maneuver] tempo
  std::array<double, 2> altitude_band_m{0.5, 3.0};
  LoopSettings loop;
  TraceSettings trace;
  std::vector<control::JointSpec> joints;
  std::vector<int> joint_lines;  ///< where each [[joint]] starts, for later messages
  std::vector<BusSettings> buses;
  std::string calibration_file;                   ///< absolute or relative to the working folder
  bool calibration_found = false;                 ///< false: every joint uses the nominal map
  std::vector<control::Calibration> calibration;  ///< one per joint
  /// What loading found and let pass, for the user (papilio run, check and bench print each).
  std::vector<std::string> warnings;
  /// [[butterfly]]: a flock's butterflies (empty: one butterfly, `flight`, as every config before
  /// flocks). Each joint's JointSpec::butterfly indexes it.
  std::vector<ButterflySettings> butterflies;
  flight::FlockingParams flocking;  ///< [flock]: the rules between them
  int flock_threads = 1;            ///< [flock] worker_threads: the flock steps on this many threads
  /// The flock to build: every butterfly, the room (`flight`) and the rules. Only with butterflies.
  flight::FlockParams flock_params() const;
  /// Butterflies the loop flies: 1 without [[butterfly]] tables.
  int butterfly_count() const { return butterflies.empty() ? 1 : static_cast<int>(butterflies.size()); }
  control::LoopParams safety;  ///< [safety], and [loop] period_s
  /// One tick, [loop] period_s; the model takes period / step substeps.
  double period_s() const { return safety.period_s; }
  control::LimiterParams limiter;
  GpioSettings gpio;           ///< [gpio]: the lines and trigger behaviours (gpio_settings.cpp)
  show::ShowSettings show;     ///< [sacn] and [artnet]: the show-control inputs, off unless there
  panel::PanelSettings panel;  ///< [panel]: the live panel's web server (docs/panel.md), off unless there
};

/// The loop-rate check, the one that check, run and the bench all apply: throws a ConfigError naming
/// [loop] period_s when the loop would ask a [[bus]] for more frames a second than its backend
/// sustains (BusBackendConfig::frame_rate_bound_hz).
void check_loop_rate(const Settings& settings);

/// Reads and validates a config file, with the [[bus]] types of `backends`, and the calibration
/// file it names when that exists. Throws ConfigError.
Settings load_settings(const std::string& path, const hal::BusBackendRegistry& backends = bus_backends());

/// load_settings of a config's text, `path` being where it came from (for messages, and the
/// calibration file's place beside it). Reads no file: calibration_file is set, calibration_found
/// is false and every joint has its nominal calibration.
Settings parse_settings(std::string_view text, const std::string& path,
                        const hal::BusBackendRegistry& backends = bus_backends());

}  // namespace papilio::app
