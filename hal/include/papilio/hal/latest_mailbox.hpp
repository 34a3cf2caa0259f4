#pragma once
// A latest-value mailbox between one producer thread and one consumer thread (a triple buffer):
// publish() and take() are wait-free, never allocate, and the newest value always wins. The control
// loop hands frames to a bus thread through one (BusWorker); the bus thread hands feedback back
// through another, and the service's status snapshots go to the telemetry thread through a third.
#include <array>
#include <atomic>

namespace papilio::hal {

template <class T>
class LatestMailbox {
 public:
  /// Producer: publishes a copy of `value`. True when it replaced a value the consumer never took.
  bool publish(const T& value) {
    slots_[back_] = value;
    const unsigned prev = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel);
    back_ = prev & kIndex;
    return (prev & kFresh) != 0;
  }
  /// Consumer: copies out the newest value when one came since the last take(); else false.
  bool take(T& out) {
    if ((middle_.load(std::memory_order_acquire) & kFresh) == 0) return false;
    const unsigned prev = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = prev & kIndex;
    out = slots_[front_];
    return true;
  }
  /// Either side: a value is waiting that the consumer has not taken.
  bool pending() const { return (middle_.load(std::memory_order_acquire) & kFresh) != 0; }

 private:
  static constexpr unsigned kIndex = 3, kFresh = 4;
  std::array<T, 3> slots_{};
  std::atomic<unsigned> middle_{1};
  unsigned back_ = 0;   // the producer's slot
  unsigned front_ = 2;  // the consumer's slot
};

}  // namespace papilio::hal
