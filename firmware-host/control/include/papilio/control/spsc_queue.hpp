#pragma once
// A bounded single-producer single-consumer queue: the loop hands samples to the telemetry thread
// without locks or allocation (storage is allocated once, up front).
#include <atomic>
#include <cstddef>
#include <memory>

namespace papilio::control {

template <typename T>
class SpscQueue {
 public:
  explicit SpscQueue(std::size_t capacity) : cap_(capacity + 1), buf_(std::make_unique<T[]>(capacity + 1)) {}

  /// Producer: copies `v` in; false when full.
  bool try_push(const T& v) {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    const std::size_t next = (h + 1) % cap_;
    if (next == tail_.load(std::memory_order_acquire)) return false;
    buf_[h] = v;
    head_.store(next, std::memory_order_release);
    return true;
  }
  /// Consumer: moves the oldest element out; false when empty.
  bool try_pop(T& out) {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_.load(std::memory_order_acquire)) return false;
    out = buf_[t];
    tail_.store((t + 1) % cap_, std::memory_order_release);
    return true;
  }
  std::size_t capacity() const { return cap_ - 1; }
  /// Producer: whether `n` more fit now (the consumer only ever makes more room).
  bool has_room(std::size_t n) const {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    const std::size_t t = tail_.load(std::memory_order_acquire);
    return (h + cap_ - t) % cap_ + n <= cap_ - 1;
  }

 private:
  std::size_t cap_;
  std::unique_ptr<T[]> buf_;
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

}  // namespace papilio::control
