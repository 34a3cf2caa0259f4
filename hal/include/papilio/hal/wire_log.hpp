#pragma once
// When the frames of a bus's last few ticks reached the wire: the bus's I/O thread notes each tick
// it sent, the control loop looks ticks up (ServoBus::wire_time()), and neither waits for the
// other. The loop compares the times of one tick across buses (control::BusSkew).
//
// A ring of the last kKept ticks noted, each slot behind a sequence number (a seqlock): the writer
// makes it odd while it fills the slot, then even again. A reader that sees an odd or a changed
// number is looking at a slot being reused for a tick kKept later, so its own tick is forgotten
// already: it says `missed` rather than retry, which keeps lookups wait-free.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "papilio/hal/servo_bus.hpp"

namespace papilio::hal {

class WireLog {
 public:
  /// How many ticks back a lookup can see. The loop looks a tick up on the tick after it was sent,
  /// so a few would do; 16 leaves room for a loop that ran late.
  static constexpr std::int64_t kKept = 16;

  /// Before the writer starts (a bus's open()): nothing noted.
  void reset() {
    for (Slot& s : slots_) s.tick.store(-1, std::memory_order_relaxed);
    newest_.store(-1, std::memory_order_release);
  }

  /// The one writer: the frame of `tick` went on the wire at `ns`. Ignored for a frame with no tick
  /// (-1), and for a tick no later than the newest noted (the same frame sent again keeps its first
  /// time; ticks only count up).
  void note(std::int64_t tick, std::int64_t ns) {
    if (tick < 0 || tick <= newest_.load(std::memory_order_relaxed)) return;
    Slot& s = slots_[static_cast<std::size_t>(tick % kKept)];
    const std::uint32_t seq = s.seq.load(std::memory_order_relaxed);
    // The fields are stored with release, not after a fence (which ThreadSanitizer cannot follow):
    // a reader that loads a new field (acquire) also sees the odd number stored before it.
    s.seq.store(seq + 1, std::memory_order_relaxed);
    s.tick.store(tick, std::memory_order_release);
    s.ns.store(ns, std::memory_order_release);
    s.seq.store(seq + 2, std::memory_order_release);
    newest_.store(tick, std::memory_order_release);  // after the slot: a reader that sees it sees the slot
  }

  /// Any thread: the newest tick noted, -1 for none.
  std::int64_t newest() const { return newest_.load(std::memory_order_acquire); }

  /// Any thread, wait-free: whether and when `tick` was noted.
  WireTime lookup(std::int64_t tick) const {
    const std::int64_t newest = newest_.load(std::memory_order_acquire);
    if (tick > newest) return {WireTime::State::pending, 0};
    if (tick < 0 || newest - tick >= kKept) return {WireTime::State::missed, 0};
    const Slot& s = slots_[static_cast<std::size_t>(tick % kKept)];
    const std::uint32_t before = s.seq.load(std::memory_order_acquire);
    const std::int64_t noted = s.tick.load(std::memory_order_acquire);  // acquire: the second look comes after
    const std::int64_t ns = s.ns.load(std::memory_order_acquire);
    const std::uint32_t after = s.seq.load(std::memory_order_relaxed);
    // An odd or changed number: the slot is being reused for a later tick, so this one is forgotten.
    // A slot that holds another tick: this one was never noted (the bus skipped it).
    if ((before & 1U) != 0 || before != after || noted != tick) return {WireTime::State::missed, 0};
    return {WireTime::State::sent, ns};
  }

 private:
  struct Slot {
    std::atomic<std::uint32_t> seq{0};
    std::atomic<std::int64_t> tick{-1};
    std::atomic<std::int64_t> ns{0};
  };
  std::array<Slot, static_cast<std::size_t>(kKept)> slots_{};
  std::atomic<std::int64_t> newest_{-1};
};

}  // namespace papilio::hal
