#include "papilio/flight/worker_pool.hpp"

#include <stdexcept>

namespace papilio::flight {

namespace {
// A waiting thread first polls with a pause between reads (a few microseconds: a flock's parts
// finish within that of each other), then yields its core between reads (a busy core's other
// threads, the one it waits for among them, run meanwhile), then sleeps. Within the substeps of
// one tick the workers stay awake; between ticks they sleep.
constexpr int kSpins = 256;
constexpr int kYields = 64;

inline void relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  __asm__ __volatile__("yield");
#endif
}
}  // namespace

WorkerPool::WorkerPool(int threads) : threads_(threads) {
  if (threads < 1 || threads > kMaxThreads) throw std::invalid_argument("a worker pool has 1 to 16 threads");
  workers_.reserve(static_cast<std::size_t>(threads - 1));
  for (int part = 1; part < threads; ++part) workers_.emplace_back([this, part] { work(part); });
}

WorkerPool::~WorkerPool() {
  stopping_.store(true, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);
  generation_.notify_all();
  for (std::thread& t : workers_) t.join();
}

int WorkerPool::wait_change(const std::atomic<int>& value, int seen) {
  for (int k = 0; k < kSpins; ++k) {
    const int now = value.load(std::memory_order_acquire);
    if (now != seen) return now;
    relax();
  }
  for (int k = 0; k < kYields; ++k) {
    const int now = value.load(std::memory_order_acquire);
    if (now != seen) return now;
    std::this_thread::yield();
  }
  for (;;) {
    value.wait(seen, std::memory_order_acquire);
    const int now = value.load(std::memory_order_acquire);
    if (now != seen) return now;
  }
}

void WorkerPool::work(int part) {
  int seen = 0;
  for (;;) {
    seen = wait_change(generation_, seen);
    if (stopping_.load(std::memory_order_relaxed)) return;
    job_(context_, part, threads_);
    // The last part done wakes the caller (it may be asleep in wait_change on pending_).
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_one();
  }
}

void WorkerPool::run(Job job, void* context) {
  if (threads_ == 1) {
    job(context, 0, 1);
    return;
  }
  job_ = job;
  context_ = context;
  pending_.store(threads_ - 1, std::memory_order_relaxed);
  // The release publishes job_, context_ and pending_ to the workers, which acquire it.
  generation_.fetch_add(1, std::memory_order_release);
  generation_.notify_all();
  job(context, 0, threads_);
  for (int left = pending_.load(std::memory_order_acquire); left != 0; left = pending_.load(std::memory_order_acquire))
    wait_change(pending_, left);
}

}  // namespace papilio::flight
