// hal::ThreadedServoBus, the base of the Modbus, Maestro and PCA9685 buses, with a fake device:
// the lifecycle, the reconnect back-off, a close() that cuts a back-off short, health(), the
// frames a slow device delivers of those the loop hands it, with the warning that says so, and the
// wire time of each frame delivered.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "papilio/hal/threaded_servo_bus.hpp"

namespace papilio::hal {
namespace threaded_bus_test {

constexpr std::int64_t kMs = 1000000LL;

// A device that answers as the test says: its link goes down when a frame asks it to (a pulse of
// 0), and a reconnect fails `connects_to_fail` times before it goes through.
class FakeBus final : public ThreadedServoBus {
 public:
  explicit FakeBus(double reconnect_min_s, double reconnect_max_s)
      : ThreadedServoBus(Settings{"fake", reconnect_min_s, reconnect_max_s, 1000 * kMs}) {}
  ~FakeBus() override { close(); }  // joins the thread while the members below still live

  Status read(ServoFeedback&) override { return Status::unsupported; }
  ServoCapabilities capabilities() const override { return {}; }
  std::string name() const override { return "fake device"; }
  using ThreadedServoBus::counters;
  using ThreadedServoBus::frame_pending;

  Status open_status = Status::ok;  // set before open()
  std::atomic<int> connects_to_fail{0};
  std::atomic<int> cycle_ms{0};  // how long the device takes over a frame
  std::atomic<int> cycles{0};
  std::atomic<int> disconnects{0};
  std::atomic<std::uint64_t> timeouts{0};
  std::atomic<bool> finished{false}, finished_cut_off{false};
  bool hold_after_failed_connect = false;  // set before open(): reconnect_failed() waits for go()

  std::vector<std::int64_t> waits() {
    std::lock_guard<std::mutex> lock(mutex_);
    return waits_;
  }
  std::string reconnect_line() {
    std::lock_guard<std::mutex> lock(mutex_);
    return reconnect_line_;
  }
  /// Waits until a reconnect failed `n` times in all.
  bool wait_for_failures(std::size_t n) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, std::chrono::seconds(10), [&] { return waits_.size() >= n; });
  }
  /// Lets a held reconnect_failed() return.
  void go() {
    std::lock_guard<std::mutex> lock(mutex_);
    go_ = true;
    changed_.notify_all();
  }

 protected:
  Status open_device() override {
    if (open_status != Status::ok) {
      open_failed("no fake device. Fix: plug it in");
      return open_status;
    }
    up_ = true;
    return Status::ok;
  }
  bool connect(std::string& error) override {
    if (connects_to_fail > 0) {
      --connects_to_fail;
      error = "the fake device is gone";
      note_failure();
      return false;
    }
    up_ = true;
    return true;
  }
  void disconnect() override {
    up_ = false;
    ++disconnects;
  }
  bool link_up() const override { return up_; }
  bool has_work(bool fresh, bool) override { return fresh || !up_; }
  bool cycle(const ServoFrame& frame, bool fresh, bool) override {
    ++cycles;
    if (cycle_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(cycle_ms.load()));
    if (fresh && frame.pulse_us[0] == 0.0) {
      up_ = false;
      note_failure();
      link_lost();
      return true;
    }
    note_success(fresh);
    return true;
  }
  void finish(ServoFrame& frame, bool cut_off) override {
    ThreadedServoBus::finish(frame, cut_off);
    finished_cut_off = cut_off;
    finished = true;
  }
  void health_counters(BusHealth& h) const override { h.timeouts = timeouts.load(std::memory_order_relaxed); }
  std::string stats_text() const override { return std::to_string(counters().frames_ok.load()) + " frames ok"; }
  void reconnected() override {
    std::lock_guard<std::mutex> lock(mutex_);
    reconnect_line_ = reconnected_text();
  }
  void reconnect_failed(const std::string&, std::int64_t wait_ns) override {
    std::unique_lock<std::mutex> lock(mutex_);
    waits_.push_back(wait_ns);
    changed_.notify_all();
    if (hold_after_failed_connect) changed_.wait(lock, [&] { return go_; });
  }

 private:
  bool up_ = false;  // the bus thread, and open/close
  std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<std::int64_t> waits_;
  std::string reconnect_line_;
  bool go_ = false;
};

ServoFrame pulse(double us) {
  ServoFrame f;
  f.count = 1;
  f.pulse_us[0] = us;
  return f;
}

template <class Done>
bool eventually(Done done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

TEST(ThreadedServoBus, AFailedOpenSaysWhyAndStartsNoThread) {
  FakeBus bus(0.05, 2.0);
  bus.open_status = Status::timeout;
  EXPECT_EQ(bus.open(), Status::timeout);
  EXPECT_EQ(bus.open_error(), "no fake device. Fix: plug it in");
  EXPECT_EQ(bus.write(pulse(1500)), Status::not_open);
  EXPECT_EQ(bus.set_enabled(true), Status::not_open);
  bus.close();
  bus.close();
  EXPECT_EQ(bus.disconnects.load(), 2);
  EXPECT_FALSE(bus.finished.load()) << "no thread ran, so none finished";

  bus.open_status = Status::ok;
  EXPECT_EQ(bus.open(), Status::ok);
  EXPECT_EQ(bus.open_error(), "") << "a successful open clears the last failure";
  EXPECT_EQ(bus.open(), Status::ok) << "open already";
}

TEST(ThreadedServoBus, FramesGoToTheThreadAndHealthFoldsTheCounters) {
  FakeBus bus(0.05, 2.0);
  ASSERT_EQ(bus.open(), Status::ok);
  EXPECT_EQ(bus.write(pulse(1500)), Status::ok);
  ASSERT_TRUE(eventually([&] { return bus.health().frames_ok == 1; }));
  bus.timeouts = 3;
  const BusHealth h = bus.health();
  EXPECT_EQ(h.timeouts, 3u);
  EXPECT_EQ(h.failing_for_ns, 0);
  EXPECT_EQ(bus.stats_line(), "bus \"fake\" (fake device): 1 frames ok");
  bus.close();
  EXPECT_TRUE(bus.finished.load());
  EXPECT_FALSE(bus.finished_cut_off.load());
  EXPECT_EQ(bus.write(pulse(1500)), Status::not_open);
}

TEST(ThreadedServoBus, ALostLinkIsReconnectedAtOnceThenWithADoublingBackOffUpToItsMaximum) {
  FakeBus bus(0.001, 0.004);
  ASSERT_EQ(bus.open(), Status::ok);
  bus.connects_to_fail = 4;
  ASSERT_EQ(bus.write(pulse(0)), Status::ok);  // the link goes down
  ASSERT_TRUE(eventually([&] { return bus.health().reconnects == 1; }));
  EXPECT_EQ(bus.waits(), (std::vector<std::int64_t>{1 * kMs, 2 * kMs, 4 * kMs, 4 * kMs}));
  EXPECT_EQ(bus.reconnect_line(), "reconnected to fake device after 4 failed attempts");

  bus.connects_to_fail = 0;
  ASSERT_EQ(bus.write(pulse(0)), Status::ok);  // down again: the back-off starts afresh
  ASSERT_TRUE(eventually([&] { return bus.health().reconnects == 2; }));
  EXPECT_EQ(bus.reconnect_line(), "reconnected to fake device");
  EXPECT_EQ(bus.waits().size(), 4u);
}

TEST(ThreadedServoBus, CloseCutsABackOffShortAndCountsTheFrameItHeldAsDropped) {
  FakeBus bus(3600.0, 3600.0);  // an hour between tries
  bus.hold_after_failed_connect = true;
  ASSERT_EQ(bus.open(), Status::ok);
  bus.connects_to_fail = 1000;
  ASSERT_EQ(bus.write(pulse(0)), Status::ok);  // down; the first try at once fails
  ASSERT_TRUE(bus.wait_for_failures(1));
  ASSERT_EQ(bus.write(pulse(1500)), Status::ok);  // taken by the next turn, which waits the hour
  bus.go();
  ASSERT_TRUE(eventually([&] { return !bus.frame_pending(); }));
  EXPECT_GT(bus.health().failing_for_ns, 0);
  const auto before = std::chrono::steady_clock::now();
  bus.close();
  EXPECT_LT(std::chrono::steady_clock::now() - before, std::chrono::seconds(60));
  EXPECT_TRUE(bus.finished_cut_off.load());
  EXPECT_EQ(bus.health().dropped_frames, 1u);
}

// Writes a frame, then waits `every`, for `how_long`, as a loop would (never two at once, even on
// a loaded machine); returns how many.
std::uint64_t feed(FakeBus& bus, std::chrono::milliseconds every, std::chrono::milliseconds how_long) {
  std::uint64_t n = 0;
  for (const auto end = std::chrono::steady_clock::now() + how_long; std::chrono::steady_clock::now() < end;) {
    if (bus.write(pulse(1500)) == Status::ok) ++n;
    std::this_thread::sleep_for(every);
  }
  return n;
}

TEST(ThreadedServoBus, ASlowDeviceDeliversFewOfTheFramesItIsHandedAndIsWarnedAbout) {
  FakeBus bus(0.05, 2.0);
  bus.watch_rate(0.8, 0.1);
  bus.cycle_ms = 20;  // 50 frames/s, against the 300 or so it is handed
  ASSERT_EQ(bus.open(), Status::ok);
  ::testing::internal::CaptureStderr();
  const std::uint64_t written = feed(bus, std::chrono::milliseconds(2), std::chrono::milliseconds(600));
  bus.close();
  const std::string err = ::testing::internal::GetCapturedStderr();
  const BusHealth h = bus.health();
  EXPECT_EQ(h.frames_written, written);
  EXPECT_LT(h.frames_ok, written / 2);
  EXPECT_GT(h.frames_ok, 5u);
  // Each frame handed over was delivered or replaced by a newer one; at most the last is neither
  // (still in the mailbox when the bus closed).
  EXPECT_LE(h.frames_ok + h.dropped_frames, written);
  EXPECT_GE(h.frames_ok + h.dropped_frames + 1, written);
  EXPECT_NE(err.find("papilio: bus \"fake\": warning: delivered "), std::string::npos) << err;
  EXPECT_NE(err.find(" the loop sent over the last "), std::string::npos) << err;
  EXPECT_NE(err.find("replaced by a newer one before they were sent): the servos get the motion in coarse steps. "
                     "Fix: "),
            std::string::npos)
      << err;
}

TEST(ThreadedServoBus, ADeviceThatKeepsUpOrAWatchTurnedOffWarnsOfNothing) {
  for (const bool slow : {false, true}) {
    FakeBus bus(0.05, 2.0);
    bus.watch_rate(slow ? 0.0 : 0.5, 0.2);  // off for the slow one
    bus.cycle_ms = slow ? 20 : 0;
    ASSERT_EQ(bus.open(), Status::ok);
    ::testing::internal::CaptureStderr();
    const std::uint64_t written = feed(bus, std::chrono::milliseconds(5), std::chrono::milliseconds(400));
    bus.close();
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(err.find("warning: delivered"), std::string::npos) << err;
    if (!slow) {
      EXPECT_GE(2 * bus.health().frames_ok, written) << "a device that keeps up gets the frames";
    }
  }
}

ServoFrame pulse_of_tick(double us, std::int64_t tick) {
  ServoFrame f = pulse(us);
  f.tick = tick;
  return f;
}

// The wire times (WIRE TIMES in threaded_servo_bus.hpp): a delivered frame's tick is noted with the
// time its cycle began; one replaced in the mailbox, or lost to a failure, is missed.
TEST(ThreadedServoBus, EachDeliveredFrameNotesItsTickAndWhenItsCycleBegan) {
  FakeBus bus(0.001, 0.004);
  ASSERT_EQ(bus.open(), Status::ok);
  EXPECT_EQ(bus.wire_time(0).state, WireTime::State::pending);
  const std::int64_t before = monotonic_ns();
  ASSERT_EQ(bus.write(pulse_of_tick(1500, 0)), Status::ok);
  ASSERT_TRUE(eventually([&] { return bus.wire_time(0).state == WireTime::State::sent; }));
  const std::int64_t after = monotonic_ns();
  EXPECT_GE(bus.wire_time(0).ns, before);
  EXPECT_LE(bus.wire_time(0).ns, after);

  // A slow device: tick 1 is on the wire for 100 ms, meanwhile tick 2's frame is replaced by tick 3's.
  bus.cycle_ms = 100;
  const std::int64_t written1 = monotonic_ns();
  ASSERT_EQ(bus.write(pulse_of_tick(1500, 1)), Status::ok);
  ASSERT_TRUE(eventually([&] { return !bus.frame_pending(); }));  // taken: its cycle runs
  ASSERT_EQ(bus.write(pulse_of_tick(1500, 2)), Status::ok);
  ASSERT_EQ(bus.write(pulse_of_tick(1500, 3)), Status::ok);
  ASSERT_TRUE(eventually([&] { return bus.wire_time(3).state == WireTime::State::sent; }));
  EXPECT_EQ(bus.wire_time(2).state, WireTime::State::missed) << "replaced before it was sent";
  EXPECT_EQ(bus.health().dropped_frames, 1u);
  // The cycle of tick 3 began when tick 1's ended: the wire time is the start of its own cycle.
  EXPECT_GE(bus.wire_time(3).ns - bus.wire_time(1).ns, 100 * kMs);
  EXPECT_LT(bus.wire_time(1).ns - written1, 100 * kMs) << "the start of its 100 ms cycle, not the end";

  // A frame its device failed on is never noted; a frame with no tick neither.
  bus.cycle_ms = 0;
  ASSERT_EQ(bus.write(pulse_of_tick(0, 4)), Status::ok);  // the link goes down on it
  ASSERT_TRUE(eventually([&] { return bus.health().reconnects == 1; }));
  EXPECT_EQ(bus.wire_time(4).state, WireTime::State::pending);
  ASSERT_EQ(bus.write(pulse(1500)), Status::ok);
  ASSERT_TRUE(eventually([&] { return bus.health().frames_ok == 4; }));
  EXPECT_EQ(bus.wire_time(4).state, WireTime::State::pending) << "a frame without a tick notes nothing";
  ASSERT_EQ(bus.write(pulse_of_tick(1500, 5)), Status::ok);
  ASSERT_TRUE(eventually([&] { return bus.wire_time(5).state == WireTime::State::sent; }));
  EXPECT_EQ(bus.wire_time(4).state, WireTime::State::missed) << "lost to the failure";

  // Opened again, the ticks start afresh.
  bus.close();
  ASSERT_EQ(bus.open(), Status::ok);
  EXPECT_EQ(bus.wire_time(0).state, WireTime::State::pending);
}

TEST(ThreadedServoBus, DestroyingAnOpenBusJoinsItsThreadFirst) {
  auto bus = std::make_unique<FakeBus>(0.001, 0.004);
  ASSERT_EQ(bus->open(), Status::ok);
  bus->connects_to_fail = 1000000;
  ASSERT_EQ(bus->write(pulse(0)), Status::ok);  // the thread keeps reconnecting
  ASSERT_TRUE(bus->wait_for_failures(2));
  bus.reset();  // ~FakeBus closes: no use of a destroyed member, no pure virtual call
}

}  // namespace threaded_bus_test
}  // namespace papilio::hal
