#pragma once
// A fixed pool of worker threads for the flock's step (docs/model.md §7, "Stepping in parallel"):
// started once, before the loop; each run() hands every thread one fixed share of the work and
// returns when all are done. The one part of flight/ that has threads; it has no clock and no I/O.
//
// Why plain threads and not oneTBB: a steady-state step must not allocate and must not take a
// lock. oneTBB's parallel_for allocates its task objects from per-thread pools (recycled, but not
// promised to be allocation-free) and wakes sleeping workers through its market and arena, which
// take spin and reader-writer mutexes. What the flock needs is simpler than work stealing: N
// butterflies in fixed, equal shares, one fork and one join per 1 ms step. Here the fork is one
// atomic generation counter, the join one atomic countdown, and a thread that has to wait spins
// briefly and then sleeps in std::atomic::wait (a futex on Linux: no mutex, no allocation).
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace papilio::flight {

class WorkerPool {
 public:
  /// The most threads a pool has (the caller's included).
  static constexpr int kMaxThreads = 16;

  /// Starts `threads - 1` workers (1 to kMaxThreads; the thread that calls run() is the other).
  /// Allocates here, never in run(). Throws std::invalid_argument outside the range.
  explicit WorkerPool(int threads);
  /// Stops and joins the workers.
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Threads that share a run(), the caller's included.
  int threads() const { return threads_; }

  /// The work of one run: part `part` of `parts` (0 .. parts - 1).
  using Job = void (*)(void* context, int part, int parts);
  /// Runs job(context, part, threads()) once for every part, part 0 on the calling thread, the
  /// others on the workers, and returns when every part has returned. Which thread runs which part
  /// is fixed, so a job that writes only its own part's results is deterministic. Allocates nothing
  /// and takes no lock. Not reentrant: one run() at a time.
  void run(Job job, void* context);
  /// The same for any callable f(part, parts).
  template <typename F>
  void run(F& f) {
    run([](void* c, int part, int parts) { (*static_cast<F*>(c))(part, parts); }, &f);
  }

 private:
  void work(int part);
  /// Waits until `value` differs from `seen`: a short spin, then a futex sleep.
  static int wait_change(const std::atomic<int>& value, int seen);

  int threads_;
  Job job_ = nullptr;
  void* context_ = nullptr;
  // Each on a cache line of its own: the workers poll the first, the caller the second.
  alignas(64) std::atomic<int> generation_{0};  // bumped once a run; odd or even says nothing
  alignas(64) std::atomic<int> pending_{0};     // parts not yet done in this run
  alignas(64) std::atomic<bool> stopping_{false};
  std::vector<std::thread> workers_;
};

}  // namespace papilio::flight
