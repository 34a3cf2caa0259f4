#include "papilio/app/run/stop_signals.hpp"

#include <signal.h>

namespace papilio::app {

namespace {
// Async-signal-safe: lock-free atomics, and the target's own lock-free stores.
std::atomic<bool> g_stop_signalled{false};
std::atomic<SignalTarget*> g_target{nullptr};
static_assert(std::atomic<SignalTarget*>::is_always_lock_free && std::atomic<bool>::is_always_lock_free);

void raise_stop_flag(int) {
  g_stop_signalled.store(true);
  if (SignalTarget* t = g_target.load()) t->on_stop();
}
void on_estop_signal(int) {
  if (SignalTarget* t = g_target.load()) t->on_estop();
}
void on_reset_signal(int) {
  if (SignalTarget* t = g_target.load()) t->on_reset();
}

void handle(int sig, void (*handler)(int)) {
  struct sigaction sa {};
  sigemptyset(&sa.sa_mask);
  sa.sa_handler = handler;
  sigaction(sig, &sa, nullptr);
}
}  // namespace

std::atomic<bool>& catch_stop_signals(std::initializer_list<int> more) {
  g_stop_signalled.store(false);
  handle(SIGINT, raise_stop_flag);
  handle(SIGTERM, raise_stop_flag);
  for (int sig : more) handle(sig, raise_stop_flag);
  return g_stop_signalled;
}

std::atomic<bool>& catch_sculpture_signals(std::initializer_list<int> more) {
  handle(SIGUSR1, on_estop_signal);
  handle(SIGUSR2, on_reset_signal);
  return catch_stop_signals(more);
}

void route_signals_to(SignalTarget* target) { g_target.store(target); }

std::atomic<bool>& stop_requested() { return g_stop_signalled; }

}  // namespace papilio::app
