#pragma once
// The half of a threaded servo bus (Modbus, Maestro, PCA9685) that the control loop talks to, and
// the thread that does the bus's I/O. The loop's calls only hand over (the newest frame in a
// latest-value mailbox, the wanted output state in an atomic) and wake the thread: wait-free and
// allocation-free, so the tick never touches the wire. What the thread does is the bus's own.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <optional>
#include <thread>
#include <utility>

#include "papilio/hal/bus_thread_signal.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::hal {

class BusWorker {
 public:
  /// `dropped_frames`: the bus's counter, which write() bumps for a frame the thread never took.
  explicit BusWorker(std::atomic<std::uint64_t>& dropped_frames) : dropped_frames_(dropped_frames) {}
  /// The bus's close() stops the thread first, while the members its body uses still exist.
  ~BusWorker() { stop(); }
  BusWorker(const BusWorker&) = delete;
  BusWorker& operator=(const BusWorker&) = delete;

  /// open(), once the device is ready: the outputs wanted off, then `body` on a thread of its own
  /// until stop(). The bus is open from here on.
  template <class Body>
  void start(Body&& body) {
    want_enabled_.store(false, std::memory_order_release);
    signal_.reset();
    running_.store(true, std::memory_order_release);
    thread_ = std::thread(std::forward<Body>(body));
  }

  /// close(): asks the thread to end and waits for it (nothing to do when none runs).
  void stop() {
    if (thread_.joinable()) {
      signal_.stop();
      thread_.join();
    }
    running_.store(false, std::memory_order_release);
  }

  /// Between start() and stop(): the bus is open.
  bool running() const { return running_.load(std::memory_order_acquire); }

  // ---- the control loop's side (ServoBus::write and set_enabled) ----

  /// Hands the thread the newest frame and wakes it. A frame it never took counts as dropped.
  Status write(const ServoFrame& frame) {
    if (!running()) return Status::not_open;
    if (frames_.publish(frame)) dropped_frames_.fetch_add(1, std::memory_order_relaxed);
    signal_.wake();
    return Status::ok;
  }

  /// Outputs on or off; wakes the thread only when that changes.
  Status set_enabled(bool on) {
    if (!running()) return Status::not_open;
    if (want_enabled_.exchange(on, std::memory_order_acq_rel) != on) signal_.wake();
    return Status::ok;
  }

  // ---- the bus thread's side ----

  /// One turn of the bus thread's loop: what it found, and the ticket to wait() on if that is
  /// nothing to do.
  struct Turn {
    std::uint32_t ticket = 0;
    bool fresh = false;         ///< a new frame was copied out
    bool want_enabled = false;  ///< the loop wants the outputs on
  };

  /// The top of the bus thread's loop: the ticket first (so a write() after it ends the wait),
  /// then the newest frame into `frame` if one came, and the wanted enable; nothing once the
  /// thread should end.
  std::optional<Turn> next(ServoFrame& frame) {
    const auto t = signal_.ticket();
    if (!t) return std::nullopt;
    Turn turn;
    turn.ticket = *t;
    turn.fresh = frames_.take(frame);
    turn.want_enabled = enabled_wanted();
    return turn;
  }

  /// Before it looks for work: the ticket to wait() on, or nothing once it should end.
  std::optional<std::uint32_t> ticket() const { return signal_.ticket(); }

  /// Sleeps until a post(), a change of set_enabled() or stop() after `ticket` was taken.
  void wait(std::uint32_t ticket) const { signal_.wait(ticket); }

  /// Copies out the newest frame when one came since the last take(); else false.
  bool take(ServoFrame& frame) { return frames_.take(frame); }

  /// A newer frame waits than the one being sent: a retry of the old one should give way to it.
  bool frame_pending() const { return frames_.pending(); }

  /// Whether the loop wants the outputs on.
  bool enabled_wanted() const { return want_enabled_.load(std::memory_order_acquire); }

  /// True once stop() was called: for sleeps and retries to cut short.
  bool stopping() const { return signal_.stopping(); }

  /// Sleeps until `until_ns` (monotonic_ns()) or stop(), whichever comes first: a reconnect
  /// back-off must not hold up close().
  void sleep_until(std::int64_t until_ns) const {
    for (;;) {
      const std::int64_t left = until_ns - monotonic_ns();
      if (left <= 0 || stopping()) return;
      std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<std::int64_t>(left, kStopCheckNs)));
    }
  }

 private:
  static constexpr std::int64_t kStopCheckNs = 5000000;  // how late a stop may cut a sleep short

  std::atomic<std::uint64_t>& dropped_frames_;
  LatestMailbox<ServoFrame> frames_;
  std::atomic<bool> want_enabled_{false};
  std::atomic<bool> running_{false};
  BusThreadSignal signal_;
  std::thread thread_;
};

}  // namespace papilio::hal
