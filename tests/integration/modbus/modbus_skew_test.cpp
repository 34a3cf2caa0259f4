// The skew between buses in real time (issue 18, "Many buses at once"): six Modbus TCP buses, each
// with its own bus thread and its own connection to papilio's emulator (in this process, one thread
// per connection), fed one frame a tick at 100 Hz for 2 s the way the control loop feeds them, and
// measured through control::BusSkew. Every tick that all six put on the wire must have gone out
// within one period of each other, and every wire time must come after the tick's frames were
// handed over (a bus that stamped the wrong tick, or stamped before sending, breaks that).
//
// Real time, as `papilio run` runs: the test asks for SCHED_FIFO 50 (run's default priority) before it
// starts the buses, whose threads inherit it, as a run's do (and the emulator's, standing in for
// boards that do not share this machine's cores). Without it, on a shared machine, the scheduler's
// wake-up latency for the other sessions' load alone reaches the period; where it is refused the
// test says so and asserts the bound all the same. Label native-timing (tests/CMakeLists.txt), so the
// asan and arm64 presets leave it out (CMakePresets.json says why). The tsan preset runs it for its
// threads; there the bound on the skew is not asserted (the sanitizer's slowdown is what it would
// measure) and the test says so in its output.
#include <gtest/gtest.h>
#include <sched.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "../../support/slow_builds.hpp"
#include "papilio/control/bus_skew.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/modbus/modbus_servo_bus.hpp"
#include "papilio/sim/modbus_emulator.hpp"

namespace papilio {
namespace {

namespace mb = hal::modbus;
constexpr int kBuses = 6, kChannels = 4;
constexpr std::int64_t kPeriodNs = 10000000;  // 100 Hz
constexpr std::int64_t kTicks = 200;          // 2 s

// The emulator, one board (unit id) per bus, served until the end of the test.
struct Boards {
  sim::ModbusEmulator emulator{options()};
  std::atomic<bool> stop{false};
  std::thread thread;
  std::string error;
  Boards() {
    if (emulator.start(error)) thread = std::thread([this] { emulator.run(stop); });
  }
  ~Boards() {
    stop = true;
    if (thread.joinable()) thread.join();
  }
  static sim::ModbusEmulatorOptions options() {
    sim::ModbusEmulatorOptions o;
    o.port = 0;
    for (int b = 0; b < kBuses; ++b) {
      mb::Driver d;
      d.unit_id = b + 1;
      d.channels = kChannels;
      o.boards.push_back(d);
    }
    o.log = [](const std::string&) {};
    return o;
  }
};

mb::BusConfig bus_config(int port, int bus) {
  mb::BusConfig c;
  c.name = "skew" + std::to_string(bus);
  c.transport = mb::Transport::tcp;
  c.tcp.port = port;
  c.watchdog_s = 5.0;
  c.response_timeout_s = 0.5;  // a slow moment of a shared machine is not a failure here
  mb::Driver d;
  d.unit_id = bus + 1;
  d.channels = kChannels;
  d.profile.position_register = d.profile.fault_register = d.profile.heartbeat_register = -1;  // frames only
  c.drivers.push_back(d);
  return c;
}

// SCHED_FIFO for this thread and the threads it starts while it lives, as `papilio run` asks for
// (run.cpp, ask_for_realtime); back to SCHED_OTHER at the end.
class RealTime {
 public:
  RealTime() {
    sched_param sp{};
    sp.sched_priority = 50;
    granted_ = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    if (!granted_)
      std::printf("no real-time priority (SCHED_FIFO 50: %s): timed as an ordinary thread\n", std::strerror(errno));
  }
  ~RealTime() {
    sched_param sp{};
    if (granted_) sched_setscheduler(0, SCHED_OTHER, &sp);
  }
  RealTime(const RealTime&) = delete;
  RealTime& operator=(const RealTime&) = delete;

 private:
  bool granted_ = false;
};

TEST(BusSkewRealTime, SixModbusBusesAt100HzPutEachTickOnTheWireWithinOnePeriod) {
  const RealTime realtime;
  Boards boards;
  ASSERT_TRUE(boards.error.empty()) << boards.error;
  std::vector<std::unique_ptr<mb::ModbusServoBus>> buses;
  for (int b = 0; b < kBuses; ++b) {
    buses.push_back(std::make_unique<mb::ModbusServoBus>(bus_config(boards.emulator.port(), b)));
    ASSERT_EQ(buses.back()->open(), hal::Status::ok) << buses.back()->open_error();
    ASSERT_EQ(buses.back()->set_enabled(true), hal::Status::ok);
  }

  control::BusSkew skew(kBuses, 64);
  std::array<std::int64_t, kTicks> written_ns{};
  int before_written = 0;  // wire times earlier than their tick's write(): must stay 0
  auto wire_time_of = [&](std::size_t b, std::int64_t t) {
    const hal::WireTime w = buses[b]->wire_time(t);
    if (w.state == hal::WireTime::State::sent && w.ns < written_ns[static_cast<std::size_t>(t)]) ++before_written;
    return w;
  };
  hal::MonotonicClock clock;
  hal::ServoFrame frame;
  frame.count = kChannels;
  const std::int64_t start = clock.now_ns() + kPeriodNs;
  for (std::int64_t t = 0; t < kTicks; ++t) {
    clock.sleep_until(start + t * kPeriodNs);
    frame.tick = t;
    for (int c = 0; c < kChannels; ++c)
      frame.pulse_us[static_cast<std::size_t>(c)] = 1500.0 + static_cast<double>((t * 7 + c) % 200);
    written_ns[static_cast<std::size_t>(t)] = hal::monotonic_ns();
    for (auto& bus : buses) ASSERT_EQ(bus->write(frame), hal::Status::ok);
    skew.observe(t, wire_time_of);
  }
  clock.sleep_until(clock.now_ns() + 10 * kPeriodNs);  // the last ticks reach the wire
  skew.observe(kTicks - 1, wire_time_of);              // (the same tick again: only settles)
  for (auto& bus : buses) bus->close();

  const auto& c = skew.counts();
  std::printf("skew between %d buses at 100 Hz: %s\n", kBuses, skew.summary().c_str());
  EXPECT_EQ(before_written, 0) << "a wire time before its tick's frames were handed over";
  EXPECT_EQ(c.measured + c.missed + c.expired + c.alone + skew.pending(), static_cast<std::uint64_t>(kTicks))
      << "every tick settles once, or is still followed";
  EXPECT_EQ(c.alone, 0U);
  EXPECT_EQ(c.expired, 0U) << "healthy buses send some tick at least every 64";
  EXPECT_EQ(skew.pending(), 0U) << "100 ms after the last tick, every bus has sent it or a later one";
  EXPECT_EQ(skew.skew().count(), c.measured);
  if (testing::kSanitized) {
    std::printf("under a sanitizer: the bound (skew < one period) is not asserted; measured %llu ticks\n",
                static_cast<unsigned long long>(c.measured));
    EXPECT_GT(c.measured, 0U);
    return;
  }
  // A bus that fell a whole period behind replaces a frame (missed); most ticks must compare.
  EXPECT_GE(c.measured, static_cast<std::uint64_t>(kTicks / 2)) << skew.summary();
  EXPECT_LT(skew.skew().max(), kPeriodNs) << skew.summary();
}

}  // namespace
}  // namespace papilio
