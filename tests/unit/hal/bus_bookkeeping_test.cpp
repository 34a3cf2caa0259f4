// The bookkeeping every threaded servo bus shares (hal/include/papilio/hal): the failure tracker
// behind health(), the rate limit on warnings (both take the clock as an argument), the signal
// that wakes and stops the bus thread, the latest-value mailbox, and the BusWorker that puts the
// loop's side and the thread together.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <thread>

#include "papilio/hal/bus_thread_signal.hpp"
#include "papilio/hal/bus_worker.hpp"
#include "papilio/hal/failure_tracker.hpp"
#include "papilio/hal/latest_mailbox.hpp"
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
    // A busy wait that sweeps the moment across ticket(); the fence (a compiler barrier) keeps the
    // optimiser from dropping it.
    for (int spin = 0; spin < round % 16; ++spin) std::atomic_signal_fence(std::memory_order_seq_cst);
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

TEST(LatestMailbox, NewestWinsAndReplacedFramesAreCounted) {
  LatestMailbox<int> box;
  int v = 0;
  EXPECT_FALSE(box.take(v));
  EXPECT_FALSE(box.publish(1));
  EXPECT_TRUE(box.publish(2));  // 1 was never taken: replaced
  EXPECT_TRUE(box.publish(3));
  EXPECT_TRUE(box.pending());
  ASSERT_TRUE(box.take(v));
  EXPECT_EQ(v, 3);
  EXPECT_FALSE(box.take(v));
  EXPECT_FALSE(box.publish(4));
  ASSERT_TRUE(box.take(v));
  EXPECT_EQ(v, 4);
}

TEST(LatestMailbox, TwoThreadsNeverSeeATornOrOlderFrame) {
  struct Big {
    std::array<long, 64> v{};
  };
  LatestMailbox<Big> box;
  std::atomic<bool> done{false};
  long last = -1, torn = 0, backwards = 0;
  std::thread consumer([&] {
    Big b;
    while (!done.load() || box.pending()) {
      if (!box.take(b)) continue;
      for (long x : b.v) torn += x != b.v[0];
      backwards += b.v[0] < last;
      last = b.v[0];
    }
  });
  Big b;
  for (long i = 0; i < 200000; ++i) {
    b.v.fill(i);
    box.publish(b);
  }
  done = true;
  consumer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(backwards, 0);
  EXPECT_EQ(last, 199999);  // the newest is never lost
}

ServoFrame frame_with(double us) {
  ServoFrame f;
  f.count = 1;
  f.pulse_us[0] = us;
  return f;
}

// A body that only waits, as a bus thread with nothing to send: the test takes the frames itself.
void idle_body(BusWorker& w) {
  while (auto t = w.ticket()) w.wait(*t);
}

TEST(BusWorker, WritesNeedAnOpenBusWakeItsThreadAndCountAFrameItNeverTook) {
  std::atomic<std::uint64_t> dropped{0};
  BusWorker w(dropped);
  EXPECT_FALSE(w.running());
  EXPECT_EQ(w.write(frame_with(1500)), Status::not_open);
  EXPECT_EQ(w.set_enabled(true), Status::not_open);
  w.start([&] { idle_body(w); });
  EXPECT_TRUE(w.running());
  const auto before = w.ticket();
  ASSERT_TRUE(before.has_value());
  EXPECT_EQ(w.write(frame_with(1500)), Status::ok);
  EXPECT_NE(w.ticket(), before) << "a write must wake the bus thread";
  EXPECT_EQ(dropped.load(), 0u);
  EXPECT_EQ(w.write(frame_with(1600)), Status::ok);  // 1500 was never taken
  EXPECT_EQ(dropped.load(), 1u);
  EXPECT_TRUE(w.frame_pending());
  ServoFrame got;
  ASSERT_TRUE(w.take(got));
  EXPECT_EQ(got.pulse_us[0], 1600);
  EXPECT_FALSE(w.take(got));
  w.stop();
  EXPECT_FALSE(w.running());
  EXPECT_EQ(w.write(frame_with(1700)), Status::not_open);
  EXPECT_EQ(dropped.load(), 1u);
}

TEST(BusWorker, ATurnCarriesTheNewestFrameTheWantedEnableAndNothingOnceStopped) {
  std::atomic<std::uint64_t> dropped{0};
  BusWorker w(dropped);
  w.start([&] { idle_body(w); });  // the test takes the turns itself
  ASSERT_EQ(w.write(frame_with(1500)), Status::ok);
  ServoFrame got;
  auto turn = w.next(got);
  ASSERT_TRUE(turn.has_value());
  EXPECT_TRUE(turn->fresh);
  EXPECT_EQ(got.pulse_us[0], 1500);
  EXPECT_FALSE(turn->want_enabled);
  w.set_enabled(true);
  turn = w.next(got);
  ASSERT_TRUE(turn.has_value());
  EXPECT_FALSE(turn->fresh);
  EXPECT_TRUE(turn->want_enabled);
  w.stop();
  EXPECT_FALSE(w.next(got).has_value());
}

TEST(BusWorker, AnEnableWakesTheThreadOnlyWhenItChanges) {
  std::atomic<std::uint64_t> dropped{0};
  BusWorker w(dropped);
  w.start([&] { idle_body(w); });
  const auto t0 = w.ticket();
  EXPECT_EQ(w.set_enabled(false), Status::ok);  // already off: nothing for the thread to do
  EXPECT_EQ(w.ticket(), t0);
  EXPECT_EQ(w.set_enabled(true), Status::ok);
  EXPECT_TRUE(w.enabled_wanted());
  const auto t1 = w.ticket();
  EXPECT_NE(t1, t0);
  w.set_enabled(true);
  EXPECT_EQ(w.ticket(), t1);
  w.stop();
}

TEST(BusWorker, StopCutsAReconnectBackOffShortAndStartBeginsAfresh) {
  std::atomic<std::uint64_t> dropped{0};
  BusWorker w(dropped);
  w.start([&] { idle_body(w); });
  w.set_enabled(true);
  w.stop();
  const std::int64_t deadline = monotonic_ns() + 3600 * kS;  // an hour of back-off
  std::atomic<std::int64_t> woke{0};
  std::atomic<bool> started{false};
  w.start([&] {
    started = true;
    w.sleep_until(deadline);
    woke = monotonic_ns();
  });
  EXPECT_FALSE(w.enabled_wanted()) << "start() wants the outputs off until the loop says otherwise";
  while (!started) std::this_thread::yield();
  w.stop();  // joins: a sleep that ignored the stop would hold this for the hour
  ASSERT_GT(woke.load(), 0);
  EXPECT_LT(woke.load(), deadline);
  EXPECT_TRUE(w.stopping());
  EXPECT_FALSE(w.ticket().has_value());

  // A second open: not stopping any more, and the new body runs and finds work to wait for.
  std::atomic<int> ran{0};  // 1: found a ticket, 2: found the stop
  w.start([&] { ran = w.ticket().has_value() ? 1 : 2; });
  EXPECT_FALSE(w.stopping());
  while (ran == 0) std::this_thread::yield();
  w.stop();
  EXPECT_EQ(ran.load(), 1);
}

}  // namespace
}  // namespace papilio::hal
