#pragma once
// The signals of papilio's commands, set up in one place. Every command that runs until it is told
// to (a flight, the bench, an emulator) stops on SIGINT and SIGTERM: a flag that the command polls,
// and, for a command that drives the sculpture, its target's on_stop(). The sculpture commands also
// take SIGUSR1 (latch the e-stop) and SIGUSR2 (the reset). One set per process, as signals are.
#include <atomic>
#include <initializer_list>

namespace papilio::app {

/// What the signals ask of whatever drives the sculpture (the control loop, the bench rig). Called
/// from a signal handler: each must be async-signal-safe, e.g. a lock-free atomic store.
class SignalTarget {
 public:
  virtual ~SignalTarget() = default;
  /// SIGINT, SIGTERM and the command's extra stop signals (after the stop flag is raised).
  virtual void on_stop() {}
  /// SIGUSR1: latch the e-stop from software.
  virtual void on_estop() = 0;
  /// SIGUSR2: the reset.
  virtual void on_reset() = 0;
};

/// Clears the flag and makes SIGINT, SIGTERM and each of `more` (SIGHUP, say) set it from now on.
/// Returns the flag.
std::atomic<bool>& catch_stop_signals(std::initializer_list<int> more = {});

/// catch_stop_signals(more), and SIGUSR1 and SIGUSR2 for the sculpture: each signal goes to the
/// target of route_signals_to(), and does nothing while there is none.
std::atomic<bool>& catch_sculpture_signals(std::initializer_list<int> more = {});

/// Sends the signals to `target` from now on (null: to nobody). The caller keeps it alive until it
/// routes them elsewhere.
void route_signals_to(SignalTarget* target);

/// The flag itself: true once a stop signal came after catch_stop_signals().
std::atomic<bool>& stop_requested();

/// The sculpture's signals (catch_sculpture_signals(more_stops)), routed to `driver` while it
/// lives: its request_estop() and request_reset(), and its request_stop() where it has one (the
/// bench has none: it polls stop_requested()).
template <class Driver>
class SignalRoute final : public SignalTarget {
 public:
  explicit SignalRoute(Driver& driver, std::initializer_list<int> more_stops = {}) : driver_(driver) {
    catch_sculpture_signals(more_stops);
    route_signals_to(this);
  }
  ~SignalRoute() override { route_signals_to(nullptr); }
  SignalRoute(const SignalRoute&) = delete;
  SignalRoute& operator=(const SignalRoute&) = delete;

  void on_stop() override {
    if constexpr (requires(Driver & d) { d.request_stop(); }) driver_.request_stop();
  }
  void on_estop() override { driver_.request_estop(); }
  void on_reset() override { driver_.request_reset(); }

 private:
  Driver& driver_;
};

}  // namespace papilio::app
