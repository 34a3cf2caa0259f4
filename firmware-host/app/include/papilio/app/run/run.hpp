#pragma once
// `papilio run`: the controller. It flies the model and drives the sculpture's servos through the
// safe fixed-rate loop, paced in real time or in lockstep on a virtual clock.
#include <optional>
#include <string>
#include <vector>

#include "papilio/app/config/settings.hpp"

namespace papilio::app {

/// Something to do to the simulated sculpture at a time, for tests and demonstrations.
struct SimEvent {
  double t_s = 0.0;
  std::string action;  ///< estop, release, reset, stop, bus-dead, bus-alive, freeze:JOINT, dead:JOINT,
                       ///< trigger:NAME (a [[gpio.trigger]] of the sim backend pressed and released)
};

/// Parses "T:ACTION" (e.g. "30:estop", "12.5:freeze:left_fore_flap"); nullopt with `error` set.
std::optional<SimEvent> parse_sim_event(const std::string& text, std::string& error);

struct RunOptions {
  std::optional<double> duration_s;  ///< nullopt: until SIGINT or SIGTERM
  bool fast = false;                 ///< lockstep on a virtual clock, no sleeping
  std::string trace_path;            ///< overrides [trace] path
  std::string plot_path;             ///< an SVG drawn from the trace at the end
  std::optional<double> speed;       ///< manual speed in [0, 1]
  std::optional<double> tempo;       ///< frequency multiplier
  bool status = true;                ///< print the live status line
  std::vector<SimEvent> events;      ///< applied to the simulated sculpture
  bool latency_test = false;         ///< measure wake-up lateness instead of reporting the flight
  std::optional<double> period_s;    ///< overrides [loop] period_s
};

/// Runs and prints the status line and the summary to stdout. Returns the exit code: 0 done
/// (duration over, or parked after SIGINT/SIGTERM), 1 a runtime failure or a controlled stop for
/// a fault. Expected failures are printed to stderr, never thrown.
int run_flight(const Settings& settings, const RunOptions& options);

}  // namespace papilio::app
