// docs/contracts.md, "The tick allocates nothing and never blocks": the steady-state tick allocates no memory. This
// binary replaces the global operator new/delete with counting versions (malloc/free underneath), builds the default
// sculpture from config/sim.toml in lockstep, runs it past start-up, and then counts the allocations of 10,000 ticks
// through ControlLoop::run (1,000 under qemu-user and the sanitizers, support/slow_builds.hpp).
//
// Under AddressSanitizer this works unchanged: a program's own operator new takes precedence over
// the sanitizer runtime's, and the malloc/free underneath are still ASan's, so leaks, overflows and
// use-after-free are still caught (only new/delete-vs-malloc/free mismatch checks are lost).
#include <arpa/inet.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <poll.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "../support/show_packets.hpp"
#include "../support/slow_builds.hpp"
#include "../support/udp.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/app/run/show_driver.hpp"
#include "papilio/app/run/show_network.hpp"
#include "papilio/control/bus_skew.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"
#include "papilio/panel/panel_link.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"
#include "papilio/sim/virtual_clock.hpp"

namespace {
// 100 s of steady flight at 100 Hz natively; 10 s under qemu or the sanitizers.
constexpr long kSteadyTicks = papilio::testing::slow_build_share(10000L, 10);

std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};

void* counted_alloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}

void* counted_alloc_or_throw(std::size_t size) {
  for (;;) {
    if (void* p = counted_alloc(size)) return p;
    std::new_handler h = std::get_new_handler();
    if (!h) throw std::bad_alloc();
    h();
  }
}

void* counted_aligned(std::size_t size, std::align_val_t align) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = std::max(static_cast<std::size_t>(align), sizeof(void*));
  void* p = nullptr;
  if (posix_memalign(&p, a, size == 0 ? a : size) != 0) return nullptr;
  return p;
}

void* counted_aligned_or_throw(std::size_t size, std::align_val_t align) {
  for (;;) {
    if (void* p = counted_aligned(size, align)) return p;
    std::new_handler h = std::get_new_handler();
    if (!h) throw std::bad_alloc();
    h();
  }
}
}  // namespace

// The replaceable global allocation functions ([new.delete]): plain, array, nothrow, aligned, and
// the matching (sized) deletes.
void* operator new(std::size_t n) { return counted_alloc_or_throw(n); }
void* operator new[](std::size_t n) { return counted_alloc_or_throw(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) { return counted_aligned_or_throw(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_aligned_or_throw(n, a); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept { return counted_aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_aligned(n, a);
}

void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

namespace papilio {
namespace {

// Counts allocations made while it lives.
class Counting {
 public:
  Counting() {
    g_allocations.store(0);
    g_counting.store(true);
  }
  ~Counting() { stop(); }
  long stop() {
    g_counting.store(false);
    return g_allocations.load();
  }
};

// Keeps the compiler from proving an allocation unused and eliding it.
void* volatile g_sink = nullptr;
void escape(const void* p) { g_sink = const_cast<void*>(p); }

TEST(AllocationCounter, CountsWhatItShould) {
  {
    Counting c;
    std::vector<int> v;
    v.push_back(1);
    escape(v.data());
    EXPECT_GE(c.stop(), 1) << "a vector's first push_back allocates";
  }
  {
    Counting c;
    auto* a = new int[8];
    escape(a);
    delete[] a;
    auto* b = new (std::nothrow) double(2.0);
    escape(b);
    delete b;
    struct alignas(64) Wide {
      double x[8];
    };
    auto* w = new Wide{};
    escape(w);
    delete w;
    EXPECT_EQ(c.stop(), 3) << "array, nothrow and aligned new are counted too";
  }
  {
    Counting c;
    int x = 3;
    escape(&x);
    std::array<int, 64> stack{};
    escape(stack.data());
    EXPECT_EQ(c.stop(), 0) << "and nothing else";
  }
  // Not counting: nothing is recorded.
  g_allocations.store(0);
  std::vector<int> v(100);
  escape(v.data());
  EXPECT_EQ(g_allocations.load(), 0);
}

// The sim sculpture with one virtual clock for the loop and the sim hardware, so that
// ControlLoop::run(n, nullptr) alone moves the servos on (lockstep with no observer at all).
struct World {
  app::Settings s;
  sim::VirtualClock clock;
  sim::SimDigitalOut relay;
  sim::SimDigitalIn estop{clock};
  std::vector<std::unique_ptr<sim::SimServoBus>> buses;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<control::ControlLoop> loop;

  explicit World(const std::string& config = "sim.toml", control::JointSource* joint_source = nullptr)
      // fmt, not operator+: GCC 12 at -O3 warns a false -Warray-bounds on the concatenation.
      : s(app::load_settings(fmt::format("{}/config/{}", PAPILIO_SOURCE_DIR, config))) {
    model = std::make_unique<flight::FlightModel>(s.flight);
    model->set_manual_speed(s.manual_speed);
    model->set_tempo(s.tempo);
    for (const auto& b : s.buses)
      buses.push_back(std::make_unique<sim::SimServoBus>(clock, *b.config_as<sim::SimBusParams>(), &relay));
    control::Sculpture sc;
    sc.flight = model.get();
    sc.joints = s.joints;
    sc.calibration = s.calibration;
    for (auto& b : buses) sc.buses.push_back(b.get());
    sc.clock = &clock;
    sc.estop = &estop;
    sc.power_relay = &relay;
    sc.joint_source = joint_source;
    loop = std::make_unique<control::ControlLoop>(sc, s.safety, s.limiter);
  }

  // run() returns right after its last tick; move the clock on to the next deadline, as one long
  // run() would, so the sim servos see every period.
  bool run(std::int64_t n) {
    const bool more = loop->run(n, nullptr);
    clock.sleep_until(loop->loop_time_ns() + std::llround(s.period_s() * 1e9));
    return more;
  }
};

// The skew between buses (control::BusSkew, issue 18), as the loop will call it once a tick: six sim
// buses, one of them dead for a while (its ticks expire, then are missed), allocates nothing.
TEST(AllocationCounter, TheSkewBetweenBusesAllocatesNothingInTheTick) {
  sim::VirtualClock clock;
  sim::SimBusParams params;
  params.channels = 4;
  std::vector<std::unique_ptr<sim::SimServoBus>> buses;
  for (int b = 0; b < 6; ++b) {
    buses.push_back(std::make_unique<sim::SimServoBus>(clock, params, nullptr));
    ASSERT_EQ(buses.back()->open(), hal::Status::ok);
  }
  control::BusSkew skew(buses.size(), 64);
  hal::ServoFrame frame;
  frame.count = 4;
  Counting c;
  for (std::int64_t t = 0; t < 1000; ++t) {
    buses[3]->set_dead(t >= 200 && t < 400);
    frame.tick = t;
    for (auto& bus : buses) bus->write(frame);
    skew.observe(t, [&](std::size_t b, std::int64_t tick) { return buses[b]->wire_time(tick); });
    clock.advance(10000000);
  }
  EXPECT_EQ(c.stop(), 0);
  EXPECT_EQ(skew.counts().measured, 800U);
  EXPECT_EQ(skew.counts().expired + skew.counts().missed, 200U) << "the dead bus's ticks";
}

// A trivial observer, as telemetry would be: it only reads the sample.
class Tally final : public control::TickObserver {
 public:
  void on_tick(const control::TickSample& s) override {
    ++ticks;
    running += s.state == control::SafetyState::running;
    sum += s.cmd_deg[1];
  }
  long ticks = 0, running = 0;
  double sum = 0.0;
};

class SteadyState : public ::testing::Test {
 protected:
  void SetUp() override {
    w = std::make_unique<World>();
    std::string error;
    ASSERT_TRUE(w->loop->start(error)) << error;
    // Home, start flying, and get past the start-up stroke growth.
    for (int k = 0; k < 5000 && w->loop->sample().state != control::SafetyState::running; ++k) w->run(1);
    ASSERT_EQ(w->loop->sample().state, control::SafetyState::running);
    ASSERT_TRUE(w->run(500));
    ASSERT_EQ(w->loop->sample().state, control::SafetyState::running);
  }
  std::unique_ptr<World> w;
};

TEST(AllocationCounter, SeesTheLibrarysAllocations) {
  // Building the sculpture allocates (settings, vectors, the wing mesh) in papilio's own static
  // libraries: the counter must see those, or a zero below would mean nothing.
  Counting c;
  auto w = std::make_unique<World>();
  std::string error;
  ASSERT_TRUE(w->loop->start(error)) << error;
  EXPECT_GT(c.stop(), 10);
}

TEST_F(SteadyState, ThousandsOfTicksAllocateNothing) {
  const auto tick0 = w->loop->sample().tick;
  Counting c;
  const bool more = w->loop->run(kSteadyTicks, nullptr);
  const long n = c.stop();
  EXPECT_TRUE(more);
  EXPECT_EQ(w->loop->sample().tick - tick0, kSteadyTicks);
  EXPECT_EQ(w->loop->sample().state, control::SafetyState::running);
  EXPECT_EQ(n, 0) << "heap allocations in " << kSteadyTicks << " steady-state ticks";
}

// Path mode's tick (config/path.toml): the closest point along the curve and the look-ahead target
// are found in the table built at start-up, with nothing allocated.
TEST(PathModeSteadyState, ThousandsOfTicksFollowingAPathAllocateNothing) {
  World w("path.toml");
  ASSERT_EQ(w.s.flight.path.mode, flight::TargetMode::path);
  std::string error;
  ASSERT_TRUE(w.loop->start(error)) << error;
  for (int k = 0; k < 5000 && w.loop->sample().state != control::SafetyState::running; ++k) w.run(1);
  ASSERT_TRUE(w.run(500));
  const long arrivals = w.model->path().arrivals();
  Counting c;
  const bool more = w.loop->run(kSteadyTicks, nullptr);
  const long n = c.stop();
  EXPECT_TRUE(more);
  EXPECT_GT(w.model->path().arrivals(), arrivals) << "it did not move along the path";
  EXPECT_EQ(n, 0) << "heap allocations in " << kSteadyTicks << " path-mode ticks";
}

TEST_F(SteadyState, ThousandsOfTicksWithAnObserverAllocateNothing) {
  Tally tally;
  Counting c;
  const bool more = w->loop->run(kSteadyTicks, &tally);
  const long n = c.stop();
  EXPECT_TRUE(more);
  EXPECT_EQ(tally.ticks, kSteadyTicks);
  EXPECT_EQ(tally.running, kSteadyTicks);
  EXPECT_NE(tally.sum, 0.0);
  EXPECT_EQ(n, 0) << "heap allocations in " << kSteadyTicks << " observed steady-state ticks";
}

// The show's cues and faders (docs/show-control.md): a real ShowReceiver on loopback takes sACN
// packets on its thread while the loop's ShowDriver takes its snapshots, cues wake and rest and
// moves the speed fader. Neither the tick nor the receiver's thread allocates for it (this counter
// sees every thread's allocations).
TEST_F(SteadyState, ShowCuesAndFadersAllocateNothing) {
  show::ShowSettings ss;
  ss.sacn.patch.enabled = true;
  ss.sacn.patch.universe = 1;
  ss.sacn.interface = "127.0.0.1";
  ss.sacn.port = testing::free_udp_port();
  ss.sacn.multicast = false;
  show::ShowReceiver rx(ss);
  control::Visitors behaviour(*w->model, {}, control::RestParams{}, w->s.altitude_band_m, std::nullopt);
  app::ShowDriver driver(rx, *w->loop, behaviour, w->s, std::nullopt, 1.0);
  rx.start();
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(ss.sacn.port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  // Every packet made before counting: cue (wake, none, rest, none, ...) and speed vary.
  std::vector<testing::Bytes> packets;
  for (int k = 0; k < 64; ++k) {
    testing::E131Data d;
    d.sequence = static_cast<std::uint8_t>(k);
    const std::uint8_t cue = k % 4 == 0 ? 15 : k % 4 == 2 ? 25 : 0;
    d.slots = testing::control_slots(1, cue, static_cast<std::uint8_t>(1 + 3 * k));
    packets.push_back(testing::e131_data(d));
  }
  const auto tick = [&] {
    w->loop->run(1, &driver);
    w->clock.sleep_until(w->loop->loop_time_ns() + std::llround(w->s.period_s() * 1e9));
  };
  // In a run the TriggerDriver begins the behaviour on its first running tick; here, the test.
  behaviour.begin(w->loop->sample().t_s);
  for (int k = 0; k < 10; ++k) tick();
  Counting c;
  for (std::size_t k = 0; k < packets.size(); ++k) {
    sendto(fd, packets[k].data(), packets[k].size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));  // the receiver's turn
    for (int t = 0; t < 10; ++t) tick();
  }
  const long n = c.stop();
  close(fd);
  rx.stop();
  EXPECT_GT(driver.cues_applied(), 10) << "the cues did not reach the loop";
  EXPECT_EQ(driver.last().counters.malformed, 0u);
  EXPECT_EQ(n, 0) << "heap allocations while the show cued " << driver.cues_applied() << " times";
}

// The joints over the show network (docs/show-control.md, "Conductor and nodes"), both ends in one
// loop: a Conductor observer hands each tick's commands to a real SacnSender, which sends them over
// loopback, with a sync packet, to a real ShowReceiver in the direct personality, whose frames
// DirectJoints gives the loop as its joint source. Neither the tick nor either thread allocates.
TEST(ShowNetworkSteadyState, AConductorAndANodeAllocateNothing) {
  const app::Settings settings = app::load_settings(fmt::format("{}/config/sim.toml", PAPILIO_SOURCE_DIR));
  show::ShowSettings ss;
  ss.sacn.patch.enabled = true;
  ss.sacn.patch.universe = 1;
  ss.sacn.patch.personality = show::Personality::direct;
  ss.sacn.patch.joints = static_cast<int>(settings.joints.size());
  ss.sacn.interface = "127.0.0.1";
  ss.sacn.port = testing::free_udp_port();
  ss.sacn.multicast = false;
  show::ShowReceiver rx(ss);
  app::DirectJoints direct(rx, settings.joints);
  World w("sim.toml", &direct);
  show::SacnOutSettings out;
  out.enabled = true;
  out.interface = "127.0.0.1";
  out.interface_ip = INADDR_LOOPBACK;
  out.destination = INADDR_LOOPBACK;
  out.port = ss.sacn.port;
  out.sync_universe = 1;
  show::SacnSender tx(out, show::e131::Cid{});
  app::Conductor conductor(tx, settings.joints);
  control::TickObservers observers{&direct, &conductor};
  std::string error;
  ASSERT_TRUE(w.loop->start(error)) << error;
  rx.start();
  tx.start();
  const auto tick = [&] {
    w.loop->run(1, &observers);
    w.clock.sleep_until(w.loop->loop_time_ns() + std::llround(w.s.period_s() * 1e9));
    std::this_thread::sleep_for(std::chrono::milliseconds(1));  // the threads' turn
  };
  for (int k = 0; k < 5000 && w.loop->sample().state != control::SafetyState::running; ++k) tick();
  ASSERT_EQ(w.loop->sample().state, control::SafetyState::running);
  for (int k = 0; k < 50; ++k) tick();
  const std::uint64_t before = direct.frames();
  Counting c;
  for (int k = 0; k < 300; ++k) tick();
  const long n = c.stop();
  tx.stop();
  rx.stop();
  // Most come back within the millisecond each tick leaves them; a loaded machine delays some (and
  // a newer frame then replaces them), which changes nothing here.
  EXPECT_GT(direct.frames(), before + 30) << "the frames did not come back to the joints";
  EXPECT_EQ(n, 0) << "heap allocations while the loop sent and followed " << direct.frames() - before << " frames";
}

// One masked WebSocket text frame, after the handshake, as a panel client sends a request; then
// the reply is read whole, so the server has done its part before the count starts.
bool panel_request(int port, const std::string& json) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0) return false;
  std::string req =
      fmt::format("GET /rpc HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nUpgrade: websocket\r\nConnection: "
                  "Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
                  port);
  req += static_cast<char>(0x81);
  req += static_cast<char>(0x80 | 126);
  req += static_cast<char>(json.size() >> 8);
  req += static_cast<char>(json.size() & 0xff);
  req.append(4, '\0');  // a zero mask: the payload as it is
  req += json;
  if (send(fd, req.data(), req.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(req.size())) return false;
  std::string got;
  char buf[4096];
  for (int k = 0; k < 100 && got.find("takes_effect") == std::string::npos; ++k) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  close(fd);
  return got.find("takes_effect") != std::string::npos;
}

TEST_F(SteadyState, ThePanelsSettingsAllocateNothingInTheTick) {
  // The live panel's side of the loop: PanelLink publishing the status and taking the controls,
  // the gains going to the loop, speed and tempo through the panel's ShowDriver.
  panel::PanelSettings ps;
  ps.enabled = true;
  ps.host = "127.0.0.1";
  ps.port = 0;
  ps.static_root = PAPILIO_SOURCE_DIR "/firmware-host/panel/www";
  panel::PanelModel model;
  panel::PanelControls initial;
  initial.joints = static_cast<int>(w->s.joints.size());
  for (std::size_t j = 0; j < w->s.joints.size(); ++j) {
    model.joints.push_back({w->s.joints[j].name, "", "", w->s.joints[j].gain, 0.0, 0.0});
    initial.gain[j] = w->s.joints[j].gain;
  }
  panel::PanelServer server(ps, model, initial);
  panel::PanelLink link(server, *w->loop);
  control::Visitors behaviour(*w->model, {}, control::RestParams{}, w->s.altitude_band_m, std::nullopt);
  app::ShowDriver driver([&link](show::ShowSnapshot& out) { return link.take(out); }, *w->loop, behaviour, w->s,
                         std::nullopt, 1.0);
  control::TickObservers observers{&link, &driver};
  const int port = std::atoi(server.url().c_str() + server.url().rfind(':') + 1);
  behaviour.begin(w->loop->sample().t_s);
  ASSERT_TRUE(panel_request(
      port, fmt::format(
                R"({{"jsonrpc":"2.0","method":"set","params":{{"speed":0.3,"tempo":1.2,"gain":{{"{}":0.5}}}},"id":1}})",
                w->s.joints[1].name)));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the client's close, on the server's side
  Counting c;
  for (int k = 0; k < 500; ++k) {
    w->loop->run(1, &observers);
    w->clock.sleep_until(w->loop->loop_time_ns() + std::llround(w->s.period_s() * 1e9));
  }
  const long n = c.stop();
  EXPECT_EQ(link.taken(), 1);
  EXPECT_EQ(w->loop->joint_gain(1), 0.5);
  EXPECT_EQ(w->loop->sculpture().joints[1].gain, 0.5);
  EXPECT_EQ(w->model->manual_speed(), 0.3);
  EXPECT_EQ(w->model->tempo(), 1.2);
  EXPECT_EQ(n, 0) << "heap allocations while the panel's settings reached the loop";
}

TEST_F(SteadyState, AnAllocationInTheTickWouldBeCaught) {
  // The same measurement with an observer that allocates on every tick: the counter must see it.
  class Leaky final : public control::TickObserver {
   public:
    void on_tick(const control::TickSample& s) override {
      auto v = std::make_unique<std::vector<double>>(s.cmd_deg.begin(), s.cmd_deg.end());
      escape(v->data());
    }
  } leaky;
  Counting c;
  w->loop->run(100, &leaky);
  EXPECT_GE(c.stop(), 200);
}

TEST_F(SteadyState, AControlledStopAllocatesNothingEither) {
  // Not only flight: the stop ramp and parking run in the tick too.
  Counting c;
  w->loop->request_stop();
  const bool more = w->loop->run(2000, nullptr);
  const long n = c.stop();
  EXPECT_FALSE(more);
  EXPECT_EQ(w->loop->sample().state, control::SafetyState::parked);
  EXPECT_EQ(n, 0);
}

TEST_F(SteadyState, AnEstopAndResumeAllocateNothing) {
  Counting c;
  w->estop.press();
  w->loop->run(50, nullptr);
  const bool estopped = w->loop->sample().state == control::SafetyState::estop;
  w->estop.release();
  w->loop->request_reset();
  w->loop->run(1000, nullptr);
  const long n = c.stop();
  EXPECT_TRUE(estopped);
  EXPECT_EQ(w->loop->sample().state, control::SafetyState::running);
  EXPECT_EQ(n, 0);
}

}  // namespace
}  // namespace papilio

namespace papilio {
namespace {

// The wiring of `papilio run --fast` itself: app::Hardware, whose simulated hardware follows the
// loop's nominal time through an observer, as run's driver does.
class Advancing final : public control::TickObserver {
 public:
  Advancing(app::Hardware& w, const control::ControlLoop*& loop, std::int64_t period)
      : w_(w), loop_(loop), period_(period) {}
  void on_tick(const control::TickSample& s) override {
    w_.advance_to(loop_->loop_elapsed_ns() + period_);
    ++ticks;
    running += s.state == control::SafetyState::running;
  }
  long ticks = 0, running = 0;

 private:
  app::Hardware& w_;
  const control::ControlLoop*& loop_;
  std::int64_t period_;
};

// Starts `loop` and ticks it (through `obs`, which moves the simulated hardware on) until it runs.
::testing::AssertionResult start_and_fly(control::ControlLoop& loop, Advancing& obs) {
  std::string error;
  if (!loop.start(error)) return ::testing::AssertionFailure() << error;
  for (int k = 0; k < 5000 && loop.sample().state != control::SafetyState::running; ++k) loop.run(1, &obs);
  if (loop.sample().state != control::SafetyState::running)
    return ::testing::AssertionFailure() << "not running after 5000 ticks: " << control::to_string(loop.sample().state);
  return ::testing::AssertionSuccess();
}

TEST(HardwareSteadyState, ThousandsOfTicksAllocateNothing) {
  const app::Settings s = app::load_settings(fmt::format("{}/config/sim.toml", PAPILIO_SOURCE_DIR));
  flight::FlightModel model(s.flight);
  model.set_manual_speed(s.manual_speed);
  model.set_tempo(s.tempo);
  app::Hardware world(s, true);
  control::ControlLoop loop(world.sculpture(model), s.safety, s.limiter);
  const control::ControlLoop* lp = &loop;
  Advancing obs(world, lp, std::llround(s.period_s() * 1e9));
  ASSERT_TRUE(start_and_fly(loop, obs));
  ASSERT_TRUE(loop.run(500, &obs));
  obs.ticks = obs.running = 0;
  Counting c;
  const bool more = loop.run(kSteadyTicks, &obs);
  const long n = c.stop();
  EXPECT_TRUE(more);
  EXPECT_EQ(obs.ticks, kSteadyTicks);
  EXPECT_EQ(obs.running, kSteadyTicks) << "still flying: the servos followed (no tracking or bus fault)";
  EXPECT_EQ(n, 0) << "heap allocations in " << kSteadyTicks << " steady-state ticks";
}

// The flock's steady-state step (docs/model.md §7): 24 butterflies packed 0.3 m apart, so
// neighbours, separation and the step constraint all act, four of them keeping places on a path,
// on a pool of two threads and on the caller's alone, with a group flee and a wake through its
// addressing: nothing allocates, on any thread.
TEST(FlockSteadyState, StepsOnAPoolAllocateNothing) {
  flight::FlockParams f;
  for (int i = 0; i < 24; ++i) {
    flight::FlightParams p;
    p.wing_triangles = 16;
    p.seed = 10 + static_cast<std::uint64_t>(i);
    p.start_position_m = flight::Vec3(0.3 * (i % 4), 0.3 * ((i / 4) % 3), 1.2 + 0.3 * (i / 12));
    p.path.keypoints = {{0.5, 0.3, 1.5}};  // one flower for all: they crowd it
    if (i >= 20) {  // and four in a procession on a loop, each keeping its place behind the one before
      p.path.mode = flight::TargetMode::path;
      p.path.spline.points = {{0, 0, 1.5}, {2, 0, 1.5}, {2, 2, 1.5}, {0, 2, 1.5}};
    }
    f.butterflies.push_back(p);
    f.places.push_back(i > 20 ? flight::PathPlace{i - 1, 1.0} : flight::PathPlace{});
  }
  f.rules.separation_mps2 = 1.0;  // too weak to hold them off alone: the constraint must
  flight::Flock flock(f);
  flight::WorkerPool pool(2);
  for (int k = 0; k < 200; ++k) flock.step(pool);  // past start-up
  const long steps = testing::slow_build_share(5000L, 10);
  Counting counting;
  for (long k = 0; k < steps; ++k) {
    if (k % 2 == 0) {
      flock.step(pool);
    } else {
      flock.step();
    }
    if (k == steps / 2) flock.react(flight::Addressee::nearest_to({0.5, 0.3, 1.5}, 3), {flight::Reaction::Kind::flee});
    if (k == steps / 2 + 100) flock.react(flight::Addressee::everyone(), {flight::Reaction::Kind::wake});
  }
  const long n = counting.stop();
  EXPECT_EQ(n, 0) << "heap allocations in " << steps << " flock steps";
  EXPECT_GT(flock.contacts(), 0u) << "the step constraint never acted: the test would not see its allocations";
}

// The example installation's whole tick (config/flock-24.toml: 24 butterflies, 96 joints, six
// buses), its flock on a pool of two threads, a trigger waking the three nearest its sensor and a
// show's cue reaching all: nothing allocates, on any thread.
TEST(FlockLoopSteadyState, TheFlock24InstallationsTicksAllocateNothing) {
  const app::Settings s = app::load_settings(fmt::format("{}/config/flock-24.toml", PAPILIO_SOURCE_DIR));
  ASSERT_EQ(s.butterflies.size(), 24u);
  flight::Flock flock(s.flock_params());
  flight::WorkerPool pool(2);
  app::Hardware world(s, true);
  control::Sculpture sculpture = world.sculpture(flock.butterfly(0));
  sculpture.flight = nullptr;
  sculpture.flock = &flock;
  sculpture.pool = &pool;
  control::ControlLoop loop(std::move(sculpture), s.safety, s.limiter);
  ASSERT_EQ(loop.butterflies(), 24);
  control::TriggerSpec pir;
  pir.name = "pir";
  pir.nearest = 3;
  pir.sensor_m = flight::Vec3(4.0, 0.0, 2.2);
  pir.cooldown_s = 0.0;
  control::Visitors visitors(flock, {pir}, control::RestParams{}, s.altitude_band_m, std::nullopt);
  const control::ControlLoop* lp = &loop;
  Advancing obs(world, lp, std::llround(s.period_s() * 1e9));
  ASSERT_TRUE(start_and_fly(loop, obs));
  visitors.begin(loop.sample().t_s);
  ASSERT_TRUE(loop.run(100, &obs));
  obs.ticks = obs.running = 0;
  const long ticks = testing::slow_build_share(1000L, 10);
  Counting c;
  bool more = true;
  for (long k = 0; k < ticks && more; ++k) {
    more = loop.run(1, &obs);
    if (k == ticks / 3) visitors.fire(0, loop.sample().t_s);
    if (k == 2 * ticks / 3) visitors.cue_rest(loop.sample().t_s);
    visitors.update(loop.sample().t_s);
  }
  const long n = c.stop();
  EXPECT_TRUE(more);
  EXPECT_EQ(obs.running, ticks) << "still flying: every bus delivered and every servo followed";
  EXPECT_EQ(n, 0) << "heap allocations in " << ticks << " steady-state ticks of a flock of 24";
  EXPECT_EQ(loop.sample().butterflies, 24);
}

}  // namespace
}  // namespace papilio
