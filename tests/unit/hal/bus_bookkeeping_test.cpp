// The bookkeeping every threaded servo bus shares (hal/include/papilio/hal): the failure tracker
// behind health(), the rate limit on warnings (both take the clock as an argument), and the signal
// that wakes and stops the bus thread.
#include <gtest/gtest.h>

#include <thread>

#include "papilio/hal/bus_thread_signal.hpp"
#include "papilio/hal/failure_tracker.hpp"
#include "papilio/hal/limited_warnings.hpp"

namespace papilio::hal {
namespace {

constexpr std::int64_t kS = 1000000000LL;

TEST(FailureTracker, FailingSinceTheFirstFailureOfARunUntilASuccess) {
  FailureTracker f;
  f.set_stuck_after(kS);
  BusHealth h;
  f.report(h, 10 * kS);
  EXPECT_EQ(h.consecutive_failures, 0u);
  EXPECT_EQ(h.failing_for_ns, 0);
  f.note_failure(10 * kS);
  f.note_failure(11 * kS);  // the run began at 10 s
  f.report(h, 12 * kS);
  EXPECT_EQ(h.consecutive_failures, 2u);
  EXPECT_EQ(h.failing_for_ns, 2 * kS);
  f.note_success();
  f.report(h, 13 * kS);
  EXPECT_EQ(h.consecutive_failures, 0u);
  EXPECT_EQ(h.failing_for_ns, 0);
  f.note_failure(20 * kS);  // a new run starts its own clock
  f.report(h, 20 * kS + 5);
  EXPECT_EQ(h.failing_for_ns, 5);
}

TEST(FailureTracker, ARequestHangingPastTheLimitIsAFailureWhileItLasts) {
  FailureTracker f;
  f.set_stuck_after(kS);
  BusHealth h;
  f.request_started(100 * kS);
  f.report(h, 100 * kS + kS);  // exactly the limit: not yet
  EXPECT_EQ(h.failing_for_ns, 0);
  f.report(h, 103 * kS);
  EXPECT_EQ(h.failing_for_ns, 3 * kS);
  EXPECT_EQ(h.consecutive_failures, 0u) << "no request has failed yet";
  f.note_failure(101 * kS);  // a failure during the hang: the longer of the two counts
  f.report(h, 103 * kS);
  EXPECT_EQ(h.failing_for_ns, 3 * kS);
  f.request_done();
  f.report(h, 103 * kS);
  EXPECT_EQ(h.failing_for_ns, 2 * kS);
  f.reset();
  f.report(h, 200 * kS);
  EXPECT_EQ(h.failing_for_ns, 0);
  EXPECT_EQ(h.consecutive_failures, 0u);
}

enum class Kind { timeout, io, count };

TEST(LimitedWarnings, OneLinePerKindEveryTwoSecondsAndTheNextSaysHowManyWereHeldBack) {
  LimitedWarnings<Kind> w;
  ASSERT_TRUE(w.admit(Kind::timeout, 1 * kS, "timeout"));
  EXPECT_EQ(*w.admit(Kind::io, 1 * kS, "io"), "io") << "each kind has its own limit";
  EXPECT_FALSE(w.admit(Kind::timeout, 1 * kS + 1, "timeout"));
  EXPECT_FALSE(w.admit(Kind::timeout, 3 * kS - 1, "timeout"));
  const auto line = w.admit(Kind::timeout, 3 * kS + kS / 2, "timeout again");
  ASSERT_TRUE(line);
  EXPECT_EQ(*line, "timeout again (2 more like it in the last 2 s)");
  EXPECT_EQ(*w.admit(Kind::timeout, 10 * kS, "quiet since"), "quiet since") << "nothing was held back";
}

TEST(BusThreadSignal, AWakeAfterTheTicketEndsTheWaitAndAStopEndsTheTickets) {
  BusThreadSignal sig;
  const auto first = sig.ticket();
  ASSERT_TRUE(first.has_value());
  sig.wake();
  sig.wait(*first);  // returns at once: the wake came after the ticket
  const auto second = sig.ticket();
  ASSERT_TRUE(second.has_value());
  EXPECT_NE(*second, *first);
  EXPECT_FALSE(sig.stopping());
  sig.stop();
  EXPECT_TRUE(sig.stopping());
  EXPECT_FALSE(sig.ticket().has_value());
  sig.wait(*second);  // the stop woke it too
  sig.reset();
  EXPECT_FALSE(sig.stopping());
  EXPECT_TRUE(sig.ticket().has_value());
}

// A bus's open-then-close, many times over on one thread: the thread takes its ticket and, with no
// work, waits; the stop comes at a varying moment around that. A stop that slipped between the
// ticket's two reads would leave the thread waiting: the round then times out (and a wake() frees
// the thread) instead of hanging the test. With the two reads swapped, 7 of 8 native runs failed.
TEST(BusThreadSignal, AStopAtAnyMomentEndsTheThreadsWait) {
  BusThreadSignal sig;
  std::atomic<int> go{0}, at_ticket{0}, done{0};
  std::thread bus([&] {
    for (int round = 1;; ++round) {
      while (go.load(std::memory_order_acquire) < round) {
        if (go.load(std::memory_order_acquire) < 0) return;
      }
      at_ticket.store(round, std::memory_order_release);
      while (const auto ticket = sig.ticket()) sig.wait(*ticket);
      done.store(round, std::memory_order_release);
    }
  });
  constexpr int kRounds = 400000;
  int lost = 0;
  for (int round = 1; round <= kRounds && lost == 0; ++round) {
    sig.reset();
    go.store(round, std::memory_order_release);
    while (at_ticket.load(std::memory_order_acquire) < round) {
    }
    for (volatile int spin = 0; spin < round % 16; ++spin) {  // sweeps the moment across ticket()
    }
    sig.stop();
    const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (done.load(std::memory_order_acquire) < round) {
      if (std::chrono::steady_clock::now() > limit) {
        ++lost;
        sig.wake();  // frees the thread, which now finds the stop
        while (done.load(std::memory_order_acquire) < round) std::this_thread::yield();
        break;
      }
      std::this_thread::yield();
    }
    EXPECT_EQ(lost, 0) << "the stop of round " << round << " was lost";
  }
  go.store(-1, std::memory_order_release);
  bus.join();
}

}  // namespace
}  // namespace papilio::hal
