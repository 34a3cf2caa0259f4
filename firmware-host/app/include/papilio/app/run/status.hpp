#pragma once
// The status file of a running service and `papilio status`, which reads it. The service rewrites
// the file (TOML, atomically with atomic_file.hpp, so a reader never sees half of one) once a
// second from the telemetry thread; `papilio status` prints it for a person.
#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/control/supervisor.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::app {

/// Buses a status snapshot has room for (more are counted in the file, not detailed).
inline constexpr int kStatusBuses = 8;

/// The loop's state at one tick: plain data, fixed size, so the loop's thread fills it without
/// allocating and hands it over through a latest-value mailbox.
struct StatusSnapshot {
  std::int64_t tick = 0;
  double loop_s = 0.0;  ///< loop time since start
  control::SafetyState state = control::SafetyState::idle;
  control::StopReason reason = control::StopReason::none;
  int estops = 0;
  std::int64_t overruns = 0;
  long guard_clips = 0;
  std::int64_t max_lateness_ns = 0;  ///< the worst wake-up so far
  int buses = 0;
  std::array<hal::BusHealth, kStatusBuses> bus{};
  /// The show-control inputs' counters (docs/show-control.md), when [sacn] or [artnet] is on.
  bool show = false;
  bool show_held = false;  ///< a source drives the butterfly
  std::uint64_t show_received = 0, show_accepted = 0, show_malformed = 0, show_not_allowed = 0, show_out_of_order = 0,
                show_refused = 0, show_losses = 0, show_cues = 0;
  /// Their sync packets (E1.31 universe sync, ArtSync): received, ignored (another source, or
  /// address 0), acted on (each released held data), and synchronisation lost for want of them.
  std::uint64_t show_sync = 0, show_sync_ignored = 0, show_synced = 0, show_sync_timeouts = 0;
  /// The sACN sender's counters (show::SenderCounters), when [sacn_out] is on: papilio as the conductor.
  bool sacn_out = false;
  std::uint64_t sacn_out_frames = 0, sacn_out_packets = 0, sacn_out_sync = 0, sacn_out_discovery = 0,
                sacn_out_errors = 0, sacn_out_replaced = 0;
};

/// What does not change during a run, gathered before it.
struct StatusInfo {
  long pid = 0;
  std::string version;
  std::string config;
  double period_s = 0.0;
  std::int64_t started_unix = 0;
  std::vector<std::string> bus_names, bus_types;
};

/// The status file's text (TOML) at `now_unix`, `uptime_s` after the start.
std::string format_status(const StatusSnapshot& s, const StatusInfo& info, std::int64_t now_unix, double uptime_s);

/// `papilio status`: prints the service's status from `path`. 0 when a service is running and its
/// file is fresh; 1 (with a message to stderr that says why and what to do) otherwise.
int print_status(const std::filesystem::path& path, std::int64_t now_unix);
/// print_status of the file's text (`path` names it), printing to `out` and `err`. Reads no file.
int print_status_text(std::string_view text, const std::filesystem::path& path, std::int64_t now_unix, std::FILE* out,
                      std::FILE* err);

/// Where `papilio run` keeps its status file: $RUNTIME_DIRECTORY/status.toml (systemd's
/// RuntimeDirectory=, /run/papilio for the packaged unit). nullopt outside a service: then no file.
std::optional<std::filesystem::path> service_status_path();

/// A papilio service that is running, as its status file tells.
struct RunningService {
  std::int64_t pid = 0;
  std::string config;  ///< the config it flies
};

/// The service that wrote `status_file`, when its process still runs; nullopt when there is no
/// file, it is no status file, or its writer has exited.
std::optional<RunningService> running_service(const std::filesystem::path& status_file);

/// The file `papilio status` reads by default: service_status_path(), else /run/papilio/status.toml.
std::filesystem::path default_status_file();

}  // namespace papilio::app
