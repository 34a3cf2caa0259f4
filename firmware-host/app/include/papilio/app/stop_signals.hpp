#pragma once
// The stop of a command that runs until it is told to (an emulator, the bench): a flag that the
// stop signals set, for the command to poll. One flag per process, as signals are.
#include <atomic>
#include <initializer_list>

namespace papilio::app {

/// Clears the flag and makes SIGINT, SIGTERM and each of `more` (SIGHUP, say) set it from now on.
/// Returns the flag.
std::atomic<bool>& catch_stop_signals(std::initializer_list<int> more = {});

/// The flag itself: true once a stop signal came after catch_stop_signals().
std::atomic<bool>& stop_requested();

}  // namespace papilio::app
