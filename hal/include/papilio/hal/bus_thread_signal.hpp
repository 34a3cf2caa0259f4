#pragma once
// How the control loop wakes a servo bus's own thread (a new frame, an enable change) and how
// close() stops it (Modbus, Maestro, PCA9685). A wake count the thread sleeps on, and a stop flag.
// Lock-free and allocation-free: write() wakes the thread from the control tick.
#include <atomic>
#include <cstdint>
#include <optional>

namespace papilio::hal {

class BusThreadSignal {
 public:
  /// Before the thread starts: not stopping.
  void reset() { stop_.store(false, std::memory_order_release); }

  /// Wakes the thread if it sleeps in wait(), or makes its next wait() return at once.
  void wake() {
    count_.fetch_add(1, std::memory_order_release);
    count_.notify_one();
  }

  /// Asks the thread to end, and wakes it.
  void stop() {
    stop_.store(true, std::memory_order_release);
    wake();
  }

  /// The thread, before it looks for work: the ticket to wait() on when there is none, or nothing
  /// once it should end. The count is read before the flag: stop() sets the flag and then bumps
  /// the count, so a count read before the bump ends the wait at the bump, and one read after it
  /// finds the flag set. (The other order could find the flag clear, then take the bumped count as
  /// its ticket, and wait for ever: a hang seen in close() under qemu.)
  std::optional<std::uint32_t> ticket() const {
    const std::uint32_t seen = count_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return std::nullopt;
    return seen;
  }

  /// Sleeps until a wake() or stop() after `ticket` was taken (at once if one came already).
  void wait(std::uint32_t ticket) const { count_.wait(ticket, std::memory_order_acquire); }

  /// True once stop() was called: for sleeps and retries to cut short.
  bool stopping() const { return stop_.load(std::memory_order_acquire); }

 private:
  std::atomic<std::uint32_t> count_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace papilio::hal
