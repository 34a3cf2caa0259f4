#include "papilio/app/stop_signals.hpp"

#include <signal.h>

namespace papilio::app {

namespace {
std::atomic<bool> g_stop_signalled{false};
void raise_stop_flag(int) { g_stop_signalled.store(true); }  // async-signal-safe: a lock-free store
}  // namespace

std::atomic<bool>& catch_stop_signals(std::initializer_list<int> more) {
  g_stop_signalled.store(false);
  struct sigaction sa {};
  sigemptyset(&sa.sa_mask);
  sa.sa_handler = raise_stop_flag;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  for (int sig : more) sigaction(sig, &sa, nullptr);
  return g_stop_signalled;
}

std::atomic<bool>& stop_requested() { return g_stop_signalled; }

}  // namespace papilio::app
