#pragma once
// `papilio bench interactive`: a full-screen terminal tool (ncurses) for the bench's work: select
// a joint, jog it with the arrow keys (fine and coarse), mark min/center/max, reverse, sweep, watch
// the live pulse and feedback, save, quit. The terminal is restored on every way out: q, Ctrl-C,
// SIGTERM, a hang-up, and fatal signals.
#include <atomic>

#include "papilio/app/bench/rig.hpp"

namespace papilio::app {

/// Runs the tool on the controlling terminal until the user quits or `stop` becomes true (set by
/// SIGINT/SIGTERM/SIGHUP). Returns the exit code: 0 after a quit or a stop, 1 after a bus fault,
/// 2 when stdin/stdout is not a terminal.
int run_bench_interactive(BenchRig& rig, const std::atomic<bool>& stop);

}  // namespace papilio::app
