// The bookkeeping every threaded servo bus shares (hal/include/papilio/hal): the failure tracker
// behind health(), and the rate limit on warnings. Both take the clock as an argument.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace papilio::hal
