// hal::WireLog, the ring a bus notes its wire times in: what a lookup says of ticks sent, skipped,
// to come and forgotten, and a reader that races the writer.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "papilio/hal/wire_log.hpp"

namespace papilio::hal {
namespace {

using State = WireTime::State;

TEST(WireLog, ATickSentIsFoundWithItsTimeAndOneSkippedIsMissed) {
  WireLog log;
  EXPECT_EQ(log.lookup(0).state, State::pending) << "nothing sent yet";
  log.note(0, 1000);
  log.note(2, 3000);  // tick 1's frame was replaced in the mailbox
  EXPECT_EQ(log.lookup(0).state, State::sent);
  EXPECT_EQ(log.lookup(0).ns, 1000);
  EXPECT_EQ(log.lookup(1).state, State::missed);
  EXPECT_EQ(log.lookup(2).ns, 3000);
  EXPECT_EQ(log.lookup(3).state, State::pending);
  EXPECT_EQ(log.lookup(-1).state, State::missed) << "no tick is never on the wire";
}

TEST(WireLog, TheSameTickSentAgainKeepsItsFirstTimeAndFramesWithoutATickAreNotNoted) {
  WireLog log;
  log.note(5, 100);
  log.note(5, 900);
  log.note(4, 950);   // ticks only count up
  log.note(-1, 999);  // the bench's frames, which carry no tick
  EXPECT_EQ(log.lookup(5).ns, 100);
  EXPECT_EQ(log.lookup(4).state, State::missed);
  EXPECT_EQ(log.lookup(6).state, State::pending);
}

TEST(WireLog, TicksOlderThanItKeepsAreForgottenAndResetStartsAgain) {
  WireLog log;
  for (std::int64_t t = 0; t < 3 * WireLog::kKept; ++t) log.note(t, t * 10);
  const std::int64_t newest = 3 * WireLog::kKept - 1;
  EXPECT_EQ(log.lookup(newest - WireLog::kKept + 1).ns, (newest - WireLog::kKept + 1) * 10) << "the oldest kept";
  EXPECT_EQ(log.lookup(newest - WireLog::kKept).state, State::missed) << "its slot holds a later tick";
  log.reset();  // a bus opened again: its ticks start from 0
  EXPECT_EQ(log.lookup(0).state, State::pending);
  log.note(0, 7);
  EXPECT_EQ(log.lookup(0).ns, 7);
}

// The bus thread notes while the loop looks up the newest ticks and those about to be overwritten:
// a lookup never returns a time that belongs to another tick (each tick's time is tick * 3 here),
// however the two interleave. Every 1,024 ticks the writer waits for the reader to have looked
// again, so the two interleave even on one core.
TEST(WireLog, AReaderRacingTheWriterNeverSeesATimeOfAnotherTick) {
  WireLog log;
  constexpr std::int64_t kTicks = 200000;
  std::atomic<bool> done{false};
  std::atomic<std::int64_t> looks{0};
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);  // bounds both loops
  std::thread writer([&] {
    for (std::int64_t t = 0; t < kTicks; ++t) {
      log.note(t, t * 3);
      if (t % 1024 != 0) continue;
      const std::int64_t seen = looks.load();
      while (looks.load() == seen && std::chrono::steady_clock::now() < give_up) std::this_thread::yield();
    }
    done = true;
  });
  std::int64_t found = 0, wrong = 0;
  while (!done.load() && std::chrono::steady_clock::now() < give_up) {
    const std::int64_t newest = log.newest();
    for (const std::int64_t back : {0L, 1L, WireLog::kKept - 2, WireLog::kKept - 1}) {
      const WireTime w = log.lookup(newest - back);
      if (w.state != State::sent) continue;
      ++found;
      if (w.ns != (newest - back) * 3) ++wrong;
    }
    if (looks.fetch_add(1) % 1024 == 0) std::this_thread::yield();  // the writer's turn, on a shared core
  }
  writer.join();
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(found, 0) << "the reader looked while the writer wrote";
  EXPECT_EQ(log.newest(), kTicks - 1);
  EXPECT_EQ(log.lookup(kTicks - 1).ns, (kTicks - 1) * 3);
}

}  // namespace
}  // namespace papilio::hal
