// The `papilio` command: run, check, plot and motion (docs/contracts.md, "The papilio command").
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>

#include "papilio/app/cli/numbers.hpp"
#include "papilio/app/commands.hpp"
#include "papilio/app/config/check.hpp"
#include "papilio/app/config/init.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/run/run.hpp"
#include "papilio/app/run/service.hpp"
#include "papilio/app/tools/motion.hpp"
#include "papilio/app/tools/plot.hpp"

#ifndef PAPILIO_VERSION
#define PAPILIO_VERSION "0.0.0"
#endif

namespace {

namespace fs = std::filesystem;

// Exit codes of docs/contracts.md: 0 success, 1 runtime failure, 2 usage or config error.
constexpr int kExitRuntime = 1;
constexpr int kExitUsage = 2;

// With no --config: the checkout's config/sim.toml (from the working folder or beside the binary),
// then the installed one.
std::string default_config() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  std::vector<fs::path> candidates{"config/sim.toml"};
  if (!ec) candidates.push_back(exe.parent_path() / "../../config/sim.toml");
  candidates.emplace_back("/etc/papilio/sim.toml");
  for (const auto& c : candidates)
    if (fs::exists(c, ec)) return fs::weakly_canonical(c, ec).string();
  return "config/sim.toml";
}

bool load(const std::string& path, papilio::app::Settings& out) {
  try {
    out = papilio::app::load_settings(path);
    for (const std::string& w : out.warnings) spdlog::warn("papilio: warning: {}", w);
    return true;
  } catch (const papilio::app::ConfigError& e) {
    // Through the logger, so that under systemd the journal files it as an error, not a warning.
    spdlog::error("papilio: config error: {}", e.what());
    return false;
  }
}

int run_main(int argc, char** argv) {
  papilio::app::init_logging(papilio::app::adopt_journal_stderr());  // under systemd, lines carry levels
  CLI::App app{"papilio: a controller for kinetic butterfly sculptures", "papilio"};
  app.set_version_flag("--version", std::string("papilio ") + PAPILIO_VERSION);
  app.require_subcommand(1);

  std::string config;
  papilio::app::RunOptions run_opt;
  double duration = 0.0, speed = 0.0, tempo = 1.0;
  std::uint64_t seed = 0;
  auto* run = app.add_subcommand("run", "Fly the butterfly: the controller");
  run->add_option("--config,-c", config, "Sculpture config (default: config/sim.toml)");
  auto* dur_opt = run->add_option("--duration,-d", duration, "Seconds to run (default: until Ctrl-C)")
                      ->check(papilio::app::positive_number(1e9, "s"));
  run->add_flag("--fast", run_opt.fast, "Lockstep on a virtual clock, as fast as the CPU allows");
  run->add_option("--trace", run_opt.trace_path, "Write the trace CSV here")->check(papilio::app::nonempty_path());
  run->add_option("--plot", run_opt.plot_path, "Draw the trace as an SVG here at the end")
      ->check(papilio::app::nonempty_path());
  auto* speed_opt = run->add_option("--speed", speed, "Manual drive: the speed the angles follow, 0..1")
                        ->check(papilio::app::finite_number(0.0, 1.0));
  auto* tempo_opt = run->add_option("--tempo", tempo, "Multiply every flapping frequency, 0..3")
                        ->check(papilio::app::finite_number(0.0, 3.0));
  auto* seed_opt = run->add_option("--seed", seed, "Override [flight] seed")
                       ->check(papilio::app::whole_number(0, std::numeric_limits<std::int64_t>::max()));
  bool quiet = false;
  run->add_flag("--quiet,-q", quiet, "No live status line");
  std::vector<std::string> events;
  run->add_option(
      "--sim-event", events,
      "On the simulated sculpture at TIME s: estop, release, reset, stop, bus-dead, bus-alive, "
      "freeze:JOINT, thaw:JOINT, dead:JOINT, revive:JOINT, trigger:NAME (repeatable), e.g. --sim-event 30:estop");
  run->add_flag("--latency-test", run_opt.latency_test,
                "Run the loop in real time and report wake-up lateness percentiles (default 10 s)");
  double period_ms = 0.0;
  auto* period_opt = run->add_option("--period-ms", period_ms, "Override [loop] period_s, in ms")
                         ->check(papilio::app::finite_number(0.1, 1000.0, "ms"));

  auto* check = app.add_subcommand("check", "Validate a config and show what it describes");
  check->add_option("--config,-c", config, "Sculpture config (default: config/sim.toml)");

  papilio::app::InitOptions init_opt;
  auto* init = app.add_subcommand("init", "Write a starter config of your own, and its calibration file beside it");
  init->add_option("config", init_opt.path, "The config to write (default: papilio.toml)")
      ->check(papilio::app::nonempty_path());
  init->add_option("--bus", init_opt.bus, "Its servo bus, from that bus's example config")
      ->check(CLI::IsMember(papilio::app::init_bus_types()))
      ->capture_default_str();
  init->add_option("--gpio", init_opt.gpio, "sim (a simulated e-stop and relay) or raspberrypi (the header's)")
      ->check(CLI::IsMember({"sim", "raspberrypi"}))
      ->capture_default_str();
  init->add_option(
          "--calibration", init_opt.calibration,
          "Where its calibration goes (default: beside it; on a board, /var/lib/papilio/papilio.calibration.toml)")
      ->check(papilio::app::nonempty_path());
  init->add_flag("--force", init_opt.force, "Replace an existing config (the old one is kept as .bak)");

  std::string plot_in, plot_out;
  papilio::app::PlotOptions plot_opt;
  auto* plot = app.add_subcommand("plot", "Draw a trace CSV as an SVG: the five angles, top and side views");
  plot->add_option("trace", plot_in, "Trace CSV from papilio run --trace")->required()->check(CLI::ExistingFile);
  plot->add_option("--out,-o", plot_out, "SVG to write")->required();
  plot->add_option("--cycles", plot_opt.cycles, "Flapping cycles in the angle panel")
      ->check(papilio::app::finite_number(0.5, 50.0));
  plot->add_option("--title", plot_opt.title, "Title of the picture");
  plot->add_option("--butterfly", plot_opt.butterfly,
                   "Of a flock's trace: whose angles and servos to draw (default: the first butterfly)");
  std::string plot_config;
  plot->add_option("--config,-c", plot_config,
                   "The config the trace was flown with: draws its path (mode = \"path\") under the track")
      ->check(CLI::ExistingFile);

  std::string motion_in;
  bool motion_json = false;
  auto* motion = app.add_subcommand("motion", "What the servos performed: cycles, jerk, hesitations, laps, phases");
  motion->add_option("trace", motion_in, "Trace CSV from papilio run --trace")->required()->check(CLI::ExistingFile);
  auto* motion_config =
      motion->add_option("--config,-c", config,
                         "The sculpture's config: groups the joints by angle and gives the phases to compare");
  motion->add_flag("--json", motion_json, "Print the report as one JSON object");
  std::string motion_butterfly;
  motion->add_option("--butterfly", motion_butterfly,
                     "Of a flock's trace: this butterfly's whole report (default: a line per butterfly)");

  int command_exit = -1;  // set by subcommands that register themselves
  papilio::app::register_emulate(app, command_exit);
  papilio::app::register_devices(app, command_exit);
  papilio::app::register_status(app, command_exit);
  papilio::app::register_bench(app, command_exit, default_config);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }
  if (command_exit >= 0) return command_exit;
  if (*init) {
    try {
      for (const std::string& line : papilio::app::write_starter_config(init_opt)) std::printf("%s\n", line.c_str());
      return 0;
    } catch (const papilio::app::InitError& e) {
      spdlog::error("{}", e.what());
      return e.exit_code();
    }
  }
  if (config.empty()) config = default_config();

  papilio::app::Settings settings;
  if (*run) {
    if (!load(config, settings)) return kExitUsage;
    if (*dur_opt) run_opt.duration_s = duration;
    if (*speed_opt) run_opt.speed = speed;
    if (*tempo_opt) run_opt.tempo = tempo;
    if (*seed_opt) settings.flight.seed = seed;
    if (*period_opt) {
      const double p = period_ms * 1e-3;
      const double steps = p / settings.flight.dt_s;
      if (std::abs(steps - std::round(steps)) > 1e-6 || steps < 0.5) {
        spdlog::error("papilio run: --period-ms {:g} is not a whole number of model steps of {:g} ms", period_ms,
                      settings.flight.dt_s * 1e3);
        return kExitUsage;
      }
      run_opt.period_s = p;
    }
    for (const auto& text : events) {
      std::string error;
      auto e = papilio::app::parse_sim_event(text, error);
      if (!e) {
        spdlog::error("papilio run: --sim-event {}", error);
        return kExitUsage;
      }
      run_opt.events.push_back(*e);
    }
    run_opt.status = !quiet;
    return papilio::app::run_flight(settings, run_opt);
  }
  if (*check) {
    if (!load(config, settings)) return kExitUsage;
    return papilio::app::print_check(settings) ? 0 : kExitUsage;
  }
  if (*plot) {
    if (!plot_config.empty()) {
      if (!load(plot_config, settings)) return kExitUsage;
      papilio::app::set_plot_guide(plot_opt, settings.flight.path);
    }
    try {
      papilio::app::plot_trace(plot_in, plot_out, plot_opt);
      std::printf("papilio plot: wrote %s\n", plot_out.c_str());
      return 0;
    } catch (const std::exception& e) {
      spdlog::error("papilio plot: {}", e.what());
      return kExitRuntime;
    }
  }
  if (*motion) {
    // The config is read only when named: a trace is measured on its own, joints grouped by name.
    std::optional<papilio::app::MotionConfig> mc;
    if (*motion_config) {
      if (!load(config, settings)) return kExitUsage;
      mc = papilio::app::MotionConfig{config, settings.joints, settings.flight.maneuver};
    }
    try {
      const auto report =
          papilio::app::analyse_motion(papilio::app::read_motion_trace_file(motion_in, motion_butterfly),
                                       mc ? &*mc : nullptr);
      const std::string text = motion_json ? papilio::app::motion_json(report) : papilio::app::motion_table(report);
      std::fputs(text.c_str(), stdout);
      return 0;
    } catch (const std::exception& e) {
      spdlog::error("papilio motion: {}", e.what());
      return kExitRuntime;
    }
  }
  return kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  // What a subcommand did not catch is a runtime failure with its reason, not std::terminate.
  try {
    return run_main(argc, argv);
  } catch (const std::exception& e) {
    spdlog::error("papilio: {}", e.what());
  } catch (...) {
    spdlog::error("papilio: an unknown error");
  }
  return kExitRuntime;
}
