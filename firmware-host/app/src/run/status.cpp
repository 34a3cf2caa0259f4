#include "papilio/app/run/status.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>

#include "papilio/app/files/atomic_file.hpp"
#include "papilio/app/files/read_file.hpp"
#include "papilio/configfile/parse.hpp"

namespace papilio::app {

namespace {

constexpr std::int64_t kStaleAfterS = 10;  // the service rewrites the file every second

std::string uptime_text(double s) {
  // A file may say anything: a number no uptime is (negative, NaN, 1e300) is shown as it stands,
  // not converted to an integer it does not fit (undefined behaviour; found by fuzz/).
  if (!(s >= 0.0 && s < 1e15)) return fmt::format("{:g} s", s);
  const auto t = static_cast<long long>(s);
  if (t < 60) return fmt::format("{} s", t);
  if (t < 3600) return fmt::format("{} min {:02} s", t / 60, t % 60);
  if (t < 86400) return fmt::format("{} h {:02} min", t / 3600, (t / 60) % 60);
  return fmt::format("{} d {:02} h", t / 86400, (t / 3600) % 24);
}

// The fix a person needs when no service answers.
constexpr const char* kStartFix =
    "Fix: start it with `sudo systemctl start papilio`; `journalctl -u papilio` says why it stopped";

}  // namespace

std::string format_status(const StatusSnapshot& s, const StatusInfo& info, std::int64_t now_unix, double uptime_s) {
  toml::table t{
      {"pid", static_cast<std::int64_t>(info.pid)},
      {"version", info.version},
      {"config", info.config},
      {"started_unix", info.started_unix},
      {"updated_unix", now_unix},
      {"uptime_s", uptime_s},
      {"state", std::string(control::to_string(s.state))},
      {"stop_reason", std::string(control::to_string(s.reason))},
      {"estops", s.estops},
      {"ticks", s.tick},
      {"loop_s", s.loop_s},
      {"period_s", info.period_s},
      {"overruns", s.overruns},
      {"max_lateness_us", static_cast<double>(s.max_lateness_ns) * 1e-3},
      {"guard_clips", static_cast<std::int64_t>(s.guard_clips)},
      {"buses", s.buses},
  };
  toml::array buses;
  for (int b = 0; b < s.buses && b < kStatusBuses; ++b) {
    const hal::BusHealth& h = s.bus[static_cast<std::size_t>(b)];
    const auto i = static_cast<std::size_t>(b);
    buses.push_back(toml::table{
        {"name", i < info.bus_names.size() ? info.bus_names[i] : fmt::format("bus {}", b)},
        {"type", i < info.bus_types.size() ? info.bus_types[i] : std::string("?")},
        {"frames_ok", static_cast<std::int64_t>(h.frames_ok)},
        {"timeouts", static_cast<std::int64_t>(h.timeouts)},
        {"io_errors", static_cast<std::int64_t>(h.io_errors)},
        {"protocol_errors", static_cast<std::int64_t>(h.protocol_errors)},
        {"reconnects", static_cast<std::int64_t>(h.reconnects)},
        {"dropped_frames", static_cast<std::int64_t>(h.dropped_frames)},
        {"failing_for_s", static_cast<double>(h.failing_for_ns) * 1e-9},
    });
  }
  t.insert("bus", std::move(buses));
  // TOML's integers are signed 64-bit: a counter past that (never, in practice) is shown at the top.
  const auto n = [](std::uint64_t v) { return static_cast<std::int64_t>(std::min<std::uint64_t>(v, INT64_MAX)); };
  if (s.show) {
    t.insert("show", toml::table{
                         {"held", s.show_held},
                         {"received", n(s.show_received)},
                         {"accepted", n(s.show_accepted)},
                         {"malformed", n(s.show_malformed)},
                         {"not_allowed", n(s.show_not_allowed)},
                         {"out_of_order", n(s.show_out_of_order)},
                         {"refused", n(s.show_refused)},
                         {"losses", n(s.show_losses)},
                         {"cues", n(s.show_cues)},
                         {"sync", n(s.show_sync)},
                         {"sync_ignored", n(s.show_sync_ignored)},
                         {"synced", n(s.show_synced)},
                         {"sync_timeouts", n(s.show_sync_timeouts)},
                     });
  }
  if (s.sacn_out) {
    t.insert("sacn_out", toml::table{
                             {"frames", n(s.sacn_out_frames)},
                             {"packets", n(s.sacn_out_packets)},
                             {"sync_packets", n(s.sacn_out_sync)},
                             {"discovery_packets", n(s.sacn_out_discovery)},
                             {"send_errors", n(s.sacn_out_errors)},
                             {"replaced", n(s.sacn_out_replaced)},
                         });
  }
  std::ostringstream out;
  out << "# papilio status: rewritten once a second by the running service, read by `papilio status`\n" << t << "\n";
  return out.str();
}

namespace {

// A whole number of the status file, 0 where the key is not one. toml++ would convert a float
// (ticks = 1e299) to an integer however far out of range it is, which is undefined (found by
// fuzz/status_fuzz.cpp): only an integer node is taken.
template <class View>
std::int64_t whole(const View& v) {
  if (const auto* i = v.as_integer()) return i->get();
  return 0;
}

// The pid a status file names, when that process still runs (0 when not).
std::int64_t live_pid(const toml::table& t) {
  const auto pid = whole(t["pid"]);
  // A pid beyond pid_t's range is no process (the cast would probe another one).
  if (pid <= 0 || pid > std::numeric_limits<pid_t>::max() || (kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH))
    return 0;
  return pid;
}

}  // namespace

std::optional<RunningService> running_service(const std::filesystem::path& status_file) {
  const auto text = read_file_whole(status_file.string());
  if (!text) return std::nullopt;
  try {
    const toml::table t = configfile::parse_toml(*text, status_file.native());
    if (const std::int64_t pid = live_pid(t)) return RunningService{pid, t["config"].value_or<std::string>("?")};
  } catch (const toml::parse_error&) {
  }
  return std::nullopt;
}

int print_status(const std::filesystem::path& path, std::int64_t now_unix) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    std::fprintf(stderr, "papilio status: no papilio service is running: %s does not exist. %s\n", path.c_str(),
                 kStartFix);
    return 1;
  }
  const auto text = read_file_whole(path.string());
  if (!text) {
    std::fprintf(stderr, "papilio status: cannot read %s: %s. %s\n", path.c_str(), std::strerror(errno), kStartFix);
    return 1;
  }
  return print_status_text(*text, path, now_unix, stdout, stderr);
}

int print_status_text(std::string_view text, const std::filesystem::path& path, std::int64_t now_unix, std::FILE* out,
                      std::FILE* err) {
  toml::table t;
  try {
    t = configfile::parse_toml(text, path.native());
  } catch (const toml::parse_error& e) {
    std::fprintf(err, "papilio status: %s:%u: not a papilio status file (%s). Fix: restart the service\n", path.c_str(),
                 e.source().begin.line, std::string(e.description()).c_str());
    return 1;
  }
  const auto pid = whole(t["pid"]);
  if (live_pid(t) == 0) {
    std::fprintf(err, "papilio status: no papilio service is running: %s was left by pid %lld, which has exited. %s\n",
                 path.c_str(), static_cast<long long>(pid), kStartFix);
    return 1;
  }
  const auto i64 = [&](const char* key) { return whole(t[key]); };
  const auto f64 = [&](const char* key) { return t[key].value_or<double>(0.0); };
  const auto str = [&](const char* key) { return t[key].value_or<std::string>("?"); };
  const double period = f64("period_s");
  std::fprintf(out, "papilio status: %s, up %s (pid %lld, papilio %s)\n", str("state").c_str(),
               uptime_text(f64("uptime_s")).c_str(), static_cast<long long>(pid), str("version").c_str());
  std::fprintf(out, "  config      %s\n", str("config").c_str());
  std::fprintf(out, "  supervisor  %s, stop reason %s, e-stops %lld\n", str("state").c_str(),
               str("stop_reason").c_str(), static_cast<long long>(i64("estops")));
  std::fprintf(
      out, "  loop        %lld ticks at %g Hz (%.1f s), %lld overruns, worst wake-up %.1f µs late, guard clips %lld\n",
      static_cast<long long>(i64("ticks")), period > 0 ? 1.0 / period : 0.0, f64("loop_s"),
      static_cast<long long>(i64("overruns")), f64("max_lateness_us"), static_cast<long long>(i64("guard_clips")));
  if (const toml::array* buses = t["bus"].as_array()) {
    for (const auto& node : *buses) {
      const toml::table* b = node.as_table();
      if (!b) continue;
      const auto n = [&](const char* key) { return static_cast<long long>(whole((*b)[key])); };
      std::fprintf(out,
                   "  bus         \"%s\" (%s): %lld frames ok, %lld timeouts, %lld io errors, %lld protocol errors, "
                   "%lld reconnects, %lld frames replaced before sending%s\n",
                   (*b)["name"].value_or<std::string>("?").c_str(), (*b)["type"].value_or<std::string>("?").c_str(),
                   n("frames_ok"), n("timeouts"), n("io_errors"), n("protocol_errors"), n("reconnects"),
                   n("dropped_frames"),
                   (*b)["failing_for_s"].value_or(0.0) > 0
                       ? fmt::format(", failing for {:.1f} s", (*b)["failing_for_s"].value_or(0.0)).c_str()
                       : "");
    }
  }
  if (const toml::table* sh = t["show"].as_table()) {
    const auto n = [&](const char* key) { return static_cast<long long>(whole((*sh)[key])); };
    std::fprintf(out,
                 "  show        %s; %lld packets, %lld accepted, %lld malformed, %lld not allowed, %lld out of order, "
                 "%lld refused, %lld losses, %lld cues\n",
                 (*sh)["held"].value_or(false) ? "a source drives it" : "no source", n("received"), n("accepted"),
                 n("malformed"), n("not_allowed"), n("out_of_order"), n("refused"), n("losses"), n("cues"));
    std::fprintf(out, "  show sync   %lld sync packets, %lld ignored, %lld acted on, synchronisation lost %lld times\n",
                 n("sync"), n("sync_ignored"), n("synced"), n("sync_timeouts"));
  }
  if (const toml::table* so = t["sacn_out"].as_table()) {
    const auto n = [&](const char* key) { return static_cast<long long>(whole((*so)[key])); };
    std::fprintf(out,
                 "  sacn out    %lld frames, %lld packets (%lld sync, %lld discovery), %lld send errors, %lld "
                 "replaced before sending\n",
                 n("frames"), n("packets"), n("sync_packets"), n("discovery_packets"), n("send_errors"), n("replaced"));
  }
  // An update time so far off that the age does not fit is as stale as it gets (found by fuzz/).
  std::int64_t age = 0;
  if (__builtin_sub_overflow(now_unix, i64("updated_unix"), &age)) age = std::numeric_limits<std::int64_t>::max();
  std::fprintf(out, "  updated     %lld s ago (%s)\n", static_cast<long long>(age), path.c_str());
  std::fflush(out);
  if (age > kStaleAfterS) {
    std::fprintf(err,
                 "papilio status: the service (pid %lld) has not updated %s for %lld s: its telemetry thread is stuck "
                 "or the loop has hung. Fix: `journalctl -u papilio`; systemd's watchdog restarts a hung loop\n",
                 static_cast<long long>(pid), path.c_str(), static_cast<long long>(age));
    return 1;
  }
  return 0;
}

std::optional<std::filesystem::path> service_status_path() {
  const char* dir = std::getenv("RUNTIME_DIRECTORY");
  if (!dir || !*dir) return std::nullopt;
  // systemd lists several folders separated by colons when a unit asks for several; ours asks for one.
  std::string first(dir);
  first = first.substr(0, first.find(':'));
  return std::filesystem::path(first) / "status.toml";
}

std::filesystem::path default_status_file() {
  return service_status_path().value_or(std::filesystem::path("/run/papilio/status.toml"));
}

}  // namespace papilio::app
