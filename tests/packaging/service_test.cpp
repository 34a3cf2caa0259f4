// The service side of papilio run (firmware-host/app/src/run/service.cpp, status.cpp): the watchdog's
// decision, alone and in the loop (a stalled tick stops the pets), the status file and `papilio
// status`, the journal's level prefixes, and the whole of it end to end: a real `papilio run` that
// talks sd_notify to a socket of the test's, as systemd would, and `papilio status` reading it.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <toml++/toml.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../integration/modbus/modbus_support.hpp"
#include "../support/paths.hpp"
#include "../support/process.hpp"
#include "../support/udp.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/app/run/service.hpp"
#include "papilio/app/run/status.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/show/sacn_sender.hpp"

namespace papilio::app {
namespace {

using namespace std::chrono_literals;
using papilio::testing::TempDir;

using papilio::testing::kSim;
constexpr std::int64_t kMs = 1000000;

// Records what the service would have told systemd. The pets come from the service's watchdog
// thread, the rest from the test's: the pets are counted atomically; `log` is read once quiet.
class RecordingNotifier final : public ServiceNotifier {
 public:
  explicit RecordingNotifier(std::int64_t watchdog_ns) : watchdog_ns_(watchdog_ns) {}
  void ready(std::string_view status) override { log.push_back("READY " + std::string(status)); }
  void pet() override { ++pets; }
  void status(std::string_view text) override { log.push_back("STATUS " + std::string(text)); }
  void stopping() override { log.push_back("STOPPING"); }
  std::int64_t watchdog_period_ns() const override { return watchdog_ns_; }
  std::atomic<int> pets{0};
  std::vector<std::string> log;

 private:
  std::int64_t watchdog_ns_;
};

TEST(WatchdogDecision, PetsOnlyWhenTheTickAdvancedAndWasNotAStall) {
  const std::int64_t stall = 100 * kMs;
  EXPECT_TRUE(watchdog_should_pet(-1, {0, 0}, stall));          // the first tick
  EXPECT_TRUE(watchdog_should_pet(5, {6, 0}, stall));           // advanced, on time
  EXPECT_TRUE(watchdog_should_pet(5, {6, stall}, stall));       // late, but not a stall
  EXPECT_FALSE(watchdog_should_pet(-1, {-1, 0}, stall));        // no tick yet
  EXPECT_FALSE(watchdog_should_pet(6, {6, 0}, stall));          // the loop has not ticked since
  EXPECT_FALSE(watchdog_should_pet(7, {6, 0}, stall));          // never backwards
  EXPECT_FALSE(watchdog_should_pet(5, {6, stall + 1}, stall));  // the newest tick was a stall
}

TEST(Watchdog, PetsAtHalfThePeriodAndNeverWithoutAWatchdog) {
  RecordingNotifier n(1000 * kMs);
  Watchdog wd(n, n.watchdog_period_ns(), 100 * kMs);
  EXPECT_TRUE(wd.poll({1, 0}, 0));
  EXPECT_FALSE(wd.poll({2, 0}, 499 * kMs));  // healthy, but not due yet
  EXPECT_TRUE(wd.poll({3, 0}, 500 * kMs));
  EXPECT_EQ(n.pets, 2);

  RecordingNotifier none(0);
  Watchdog off(none, 0, 100 * kMs);
  for (int t = 0; t < 10; ++t) EXPECT_FALSE(off.poll({t, 0}, t * 1000 * kMs));
  EXPECT_EQ(none.pets, 0);
}

// papilio run's sculpture in lockstep (as tests/unit/control/loop_test.cpp wires it), with the
// simulated hardware moved on after every tick, and the newest pulse kept for the watchdog.
struct Rig {
  Settings s;
  std::unique_ptr<Hardware> world;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<control::ControlLoop> loop;
  LoopPulse pulse;

  class Driver final : public control::TickObserver {
   public:
    explicit Driver(Rig& rig) : rig_(rig) {}
    void on_tick(const control::TickSample& x) override {
      const auto period = static_cast<std::int64_t>(std::llround(rig_.s.period_s() * 1e9));
      rig_.world->advance_to(rig_.loop->loop_elapsed_ns() + period);
      rig_.pulse = {x.tick, x.lateness_ns};
      if (next) next->on_tick(x);
    }
    control::TickObserver* next = nullptr;

   private:
    Rig& rig_;
  } driver{*this};

  Rig() : s(load_settings(kSim)) {
    s.flight.wing_triangles = 64;  // not about the aerodynamics
    world = std::make_unique<Hardware>(s, true);
    model = std::make_unique<flight::FlightModel>(s.flight);
    loop = std::make_unique<control::ControlLoop>(world->sculpture(*model), s.safety, s.limiter);
    std::string error;
    EXPECT_TRUE(loop->start(error)) << error;
  }
  void ticks(int n) { loop->run(n, &driver); }
};

TEST(WatchdogInTheLoop, AStalledLoopStopsThePets) {
  Rig rig;
  RecordingNotifier n(1000 * kMs);
  const auto stall = static_cast<std::int64_t>(std::llround(rig.s.safety.stall_s * 1e9));
  Watchdog wd(n, n.watchdog_period_ns(), stall);
  std::int64_t t = 0;
  const std::int64_t due = 500 * kMs;  // each poll comes when a pet is due

  rig.ticks(10);
  EXPECT_TRUE(wd.poll(rig.pulse, t += due));
  // The loop does not tick at all: however long the watchdog waits, no pet.
  EXPECT_FALSE(wd.poll(rig.pulse, t += due));
  EXPECT_FALSE(wd.poll(rig.pulse, t += due));
  rig.ticks(10);
  EXPECT_TRUE(wd.poll(rig.pulse, t += due));
  EXPECT_EQ(n.pets, 2);

  // One tick wakes long after its deadline (a stall): that tick is no sign of health.
  rig.world->virtual_clock()->advance(stall * 3);
  rig.ticks(1);
  ASSERT_GT(rig.pulse.lateness_ns, stall);
  EXPECT_FALSE(wd.poll(rig.pulse, t += due));
  EXPECT_EQ(n.pets, 2);
  // The supervisor parks the sculpture for it; the loop ticks on time while it does, and the
  // watchdog sees a live process parking.
  rig.ticks(5);
  EXPECT_EQ(rig.loop->supervisor().reason(), control::StopReason::loop_stalled);
  EXPECT_TRUE(wd.poll(rig.pulse, t += due));
}

TEST(ServiceMonitor, PetsFromTheLoopsPulseAndWritesTheStatusFile) {
  Rig rig;
  TempDir dir;
  const auto file = dir / "status.toml";
  RecordingNotifier n(3600LL * 1000 * kMs);  // one pet due in this test: the first
  ServiceMonitor monitor(*rig.loop, rig.s, n, file);
  rig.driver.next = &monitor;

  monitor.on_poll();  // before the first tick: nothing to pet, nothing to write
  EXPECT_FALSE(monitor.poll_watchdog());
  EXPECT_EQ(n.pets, 0);
  EXPECT_FALSE(std::filesystem::exists(file));

  monitor.ready();  // starts the watchdog's own thread: it pets with no help from on_poll()
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(n.pets, 0) << "a pet before the loop's first tick";
  rig.ticks(150);  // a snapshot once a second of loop time: at tick 100, at 100 Hz
  const auto end = std::chrono::steady_clock::now() + 10s * papilio::testing::modbus::slow_factor();
  while (n.pets == 0 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(10ms);
  EXPECT_EQ(n.pets, 1);
  monitor.on_poll();
  ASSERT_TRUE(std::filesystem::exists(file));
  const toml::table t = toml::parse_file(file.string());
  EXPECT_EQ(t["ticks"].value_or<std::int64_t>(-1), 100);
  EXPECT_EQ(t["pid"].value_or<std::int64_t>(0), getpid());
  EXPECT_EQ(t["state"].value_or<std::string>(""), "homing");
  EXPECT_EQ(t["config"].value_or<std::string>(""), rig.s.file);
  EXPECT_EQ(t["overruns"].value_or<std::int64_t>(-1), 0);
  ASSERT_TRUE(t["bus"].as_array());
  ASSERT_EQ(t["bus"].as_array()->size(), rig.s.buses.size());
  EXPECT_EQ(t["bus"][0]["name"].value_or<std::string>(""), rig.s.buses[0].name);
  EXPECT_EQ(t["bus"][0]["frames_ok"].value_or<std::int64_t>(-1), 100);  // one frame a tick

  ASSERT_GE(n.log.size(), 2u);
  EXPECT_EQ(n.log[0].rfind("READY 10 joints on 1 bus, 100 Hz loop", 0), 0u) << n.log[0];
  EXPECT_EQ(n.log[1], "STATUS homing, 100 ticks, 0 overruns, e-stops 0");

  monitor.finish();
  EXPECT_FALSE(std::filesystem::exists(file)) << "the status file outlived the run";
  EXPECT_EQ(n.log.back(), "STOPPING");
}

TEST(StatusCommand, ShowsTheShowInputsCountersOnlyWhenTheyAreOn) {
  // docs/show-control.md: `papilio status` shows every packet's fate when [sacn], [artnet] or [osc] is on.
  TempDir dir;
  StatusSnapshot s;
  s.state = control::SafetyState::running;
  StatusInfo info;
  info.pid = getpid();
  info.period_s = 0.01;
  const auto file = dir / "status.toml";
  { std::ofstream(file) << format_status(s, info, 1000, 10.0); }
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(print_status(file, 1000), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStdout().find("  show "), std::string::npos);
  s.show = true;
  s.show_held = true;
  s.show_received = 1200;
  s.show_accepted = 1100;
  s.show_malformed = 7;
  s.show_not_allowed = 3;
  s.show_out_of_order = 2;
  s.show_refused = 88;
  s.show_losses = 1;
  s.show_cues = 12;
  { std::ofstream(file) << format_status(s, info, 1000, 10.0); }
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(print_status(file, 1000), 0);
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("  show        a source drives it; 1200 packets, 1100 accepted, 7 malformed, 3 not allowed, 2 out "
                     "of order, 88 refused, 1 losses, 12 cues"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("  show sync   0 sync packets, 0 ignored, 0 acted on, synchronisation lost 0 times"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find("  sacn out "), std::string::npos) << "no [sacn_out], no line";
  // The sync counters, and the conductor's: each value where its name says.
  s.show_sync = 501;
  s.show_sync_ignored = 4;
  s.show_synced = 480;
  s.show_sync_timeouts = 2;
  s.sacn_out = true;
  s.sacn_out_frames = 900;
  s.sacn_out_packets = 1801;
  s.sacn_out_sync = 899;
  s.sacn_out_discovery = 3;
  s.sacn_out_errors = 5;
  s.sacn_out_replaced = 6;
  { std::ofstream(file) << format_status(s, info, 1000, 10.0); }
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(print_status(file, 1000), 0);
  const std::string both = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(both.find("  show sync   501 sync packets, 4 ignored, 480 acted on, synchronisation lost 2 times"),
            std::string::npos)
      << both;
  EXPECT_NE(both.find("  sacn out    900 frames, 1801 packets (899 sync, 3 discovery), 5 send errors, 6 replaced "
                      "before sending"),
            std::string::npos)
      << both;
  const toml::table t = toml::parse_file(file.string());
  EXPECT_EQ(t["show"]["sync_timeouts"].value_or<std::int64_t>(-1), 2);
  EXPECT_EQ(t["sacn_out"]["send_errors"].value_or<std::int64_t>(-1), 5);
}

TEST(ServiceMonitor, TheStatusFileHasTheShowsSyncCountersAndTheConductorsFromTheirSources) {
  // What the loop's thread reads into the snapshot: the ShowSnapshot the ShowDriver took, and the
  // running sender's own counters, each into its key.
  Rig rig;
  TempDir dir;
  const auto file = dir / "status.toml";
  RecordingNotifier n(0);
  ServiceMonitor monitor(*rig.loop, rig.s, n, file);
  rig.driver.next = &monitor;
  show::ShowSnapshot shown;
  shown.counters.received = 70;
  shown.counters.sync = 61;
  shown.counters.sync_ignored = 3;
  shown.counters.synced = 52;
  shown.counters.sync_timeouts = 1;
  monitor.set_show(&shown);
  show::SacnOutSettings out;
  out.enabled = true;
  out.interface = "127.0.0.1";
  out.interface_ip = 0x7f000001;
  out.destination = 0x7f000001;
  out.port = papilio::testing::free_udp_port();  // nobody listens: an unconnected socket's sends still go
  out.universe = 1;
  out.sync_universe = 1;
  show::SacnSender tx(out, show::e131::Cid{});
  tx.start();
  show::ConductorFrame f;
  f.butterflies = 1;
  f.joints = 2;
  for (int i = 0; i < 3; ++i) {
    f.sequence = static_cast<std::uint8_t>(i);
    tx.publish(f);
    for (int w = 0; w < 500 && tx.counters().frames + tx.counters().replaced < static_cast<std::uint64_t>(i + 1); ++w)
      std::this_thread::sleep_for(10ms);
  }
  const show::SenderCounters sent = tx.counters();
  ASSERT_GE(sent.frames, 1u);
  monitor.set_sender(&tx);
  rig.ticks(100);  // the snapshot at tick 100
  monitor.on_poll();
  tx.stop();
  const toml::table t = toml::parse_file(file.string());
  EXPECT_EQ(t["show"]["received"].value_or<std::int64_t>(-1), 70);
  EXPECT_EQ(t["show"]["sync"].value_or<std::int64_t>(-1), 61);
  EXPECT_EQ(t["show"]["sync_ignored"].value_or<std::int64_t>(-1), 3);
  EXPECT_EQ(t["show"]["synced"].value_or<std::int64_t>(-1), 52);
  EXPECT_EQ(t["show"]["sync_timeouts"].value_or<std::int64_t>(-1), 1);
  const auto k = [&](const char* key) { return t["sacn_out"][key].value_or<std::int64_t>(-1); };
  EXPECT_EQ(k("frames"), static_cast<std::int64_t>(sent.frames));
  // Each frame: a data packet and a sync packet; and the discovery packet with the first.
  EXPECT_EQ(k("packets"), static_cast<std::int64_t>(2 * sent.frames + 1));
  EXPECT_EQ(k("sync_packets"), static_cast<std::int64_t>(sent.frames));
  EXPECT_EQ(k("discovery_packets"), 1);
  EXPECT_EQ(k("send_errors"), 0);
  EXPECT_EQ(k("replaced"), static_cast<std::int64_t>(sent.replaced));
  monitor.finish();
}

TEST(StatusCommand, PrintsAFreshFileAndRefusesMissingDeadOrStaleOnes) {
  TempDir dir;
  StatusSnapshot s;
  s.tick = 4200;
  s.loop_s = 42.0;
  s.state = control::SafetyState::running;
  s.overruns = 3;
  s.estops = 1;
  s.buses = 1;
  s.bus[0].frames_ok = 4199;
  s.bus[0].timeouts = 7;
  StatusInfo info;
  info.pid = getpid();
  info.version = "9.9.9";
  info.config = "/etc/papilio/papilio.toml";
  info.period_s = 0.01;
  info.bus_names = {"servos"};
  info.bus_types = {"modbus-rtu"};
  const auto file = dir / "status.toml";
  { std::ofstream(file) << format_status(s, info, 1000, 3725.0); }

  ::testing::internal::CaptureStdout();
  EXPECT_EQ(print_status(file, 1001), 0);
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("papilio status: running, up 1 h 02 min"), std::string::npos) << out;
  EXPECT_NE(out.find("e-stops 1"), std::string::npos) << out;
  EXPECT_NE(out.find("4200 ticks at 100 Hz (42.0 s), 3 overruns"), std::string::npos) << out;
  EXPECT_NE(out.find("\"servos\" (modbus-rtu): 4199 frames ok, 7 timeouts"), std::string::npos) << out;
  EXPECT_NE(out.find("updated     1 s ago"), std::string::npos) << out;

  // Not updated for a minute: the service is there but hung.
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(print_status(file, 1060), 1);
  ::testing::internal::GetCapturedStdout();
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("has not updated"), std::string::npos);

  // Left behind by a process that has exited.
  const pid_t child = fork();
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);
  info.pid = child;
  { std::ofstream(file) << format_status(s, info, 1000, 1.0); }
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(print_status(file, 1001), 1);
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("no papilio service is running"), std::string::npos);

  // Numbers no service writes (fuzz/corpus/status/ub-*.toml): said as they stand, no undefined
  // behaviour (the sanitizer build fails on that), and an update time out of range is stale.
  info.pid = getpid();
  { std::ofstream(file) << format_status(s, info, std::numeric_limits<std::int64_t>::min(), 1e300); }
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(print_status(file, 1001), 1);
  EXPECT_NE(::testing::internal::GetCapturedStdout().find("up 1e+300 s"), std::string::npos);
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("has not updated"), std::string::npos);

  ::testing::internal::CaptureStderr();
  EXPECT_EQ(print_status(dir / "nothing.toml", 1001), 1);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("does not exist"), std::string::npos) << err;
  EXPECT_NE(err.find("systemctl start papilio"), std::string::npos) << err;
}

TEST(Journal, StderrIsTheJournalOnlyWhenJournalStreamNamesIt) {
  TempDir dir;
  const auto log = dir / "stderr.txt";
  const int saved = dup(STDERR_FILENO);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 0);
  std::fflush(stderr);
  dup2(fd, STDERR_FILENO);
  struct stat st {};
  fstat(fd, &st);
  setenv("JOURNAL_STREAM", "1:2", 1);  // someone else's stream: stderr is a terminal, a file, a pipe
  const bool other = stderr_is_journal();
  setenv("JOURNAL_STREAM", fmt::format("{}:{}", st.st_dev, st.st_ino).c_str(), 1);
  const bool ours = stderr_is_journal();
  unsetenv("JOURNAL_STREAM");
  const bool unset = stderr_is_journal();
  dup2(saved, STDERR_FILENO);
  ::close(saved);
  ::close(fd);
  EXPECT_FALSE(other);
  EXPECT_TRUE(ours);
  EXPECT_FALSE(unset);
}

TEST(Journal, LinesCarryTheLevelPrefixesOnlyForTheJournal) {
  TempDir dir;
  const auto log = dir / "stderr.txt";
  const int saved = dup(STDERR_FILENO);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 0);
  std::fflush(stderr);
  dup2(fd, STDERR_FILENO);
  init_logging(false);
  spdlog::warn("plain");
  init_logging(true);
  spdlog::error("an error");
  spdlog::warn("a warning");
  spdlog::info("some info");
  spdlog::debug("below the level");
  std::fflush(stderr);
  dup2(saved, STDERR_FILENO);
  ::close(saved);
  ::close(fd);
  init_logging(false);
  EXPECT_EQ(papilio::testing::read_file(log), "plain\n<3>an error\n<4>a warning\n<6>some info\n");
}

// The notify socket systemd gives a Type=notify service: a Unix datagram socket in NOTIFY_SOCKET.
// Like PID 1 it reads all the time, on a thread of its own: a datagram socket's queue holds only
// net.unix.max_dgram_qlen messages (10 on Debian), and sd_notify(3) blocks once it is full. A test
// that read only while it waited (as this one first did) stalled papilio's telemetry thread, and so
// its exit, whenever the parking after SIGTERM outlasted ten watchdog pets (under qemu on a busy host).
class NotifySocket {
 public:
  explicit NotifySocket(const std::filesystem::path& path) {
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << std::strerror(errno);
    reader_ = std::thread([this] { read_until_stopped(); });
  }
  ~NotifySocket() {
    stop_.store(true);
    reader_.join();
    ::close(fd_);
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  /// Waits until a datagram contains `text`, at most `limit` (scaled for slow builds); true when one came.
  bool wait_for(const std::string& text, std::chrono::milliseconds limit) {
    std::unique_lock lock(mutex_);
    return arrived_.wait_for(lock, limit * papilio::testing::modbus::slow_factor(), [&] {
      return std::any_of(messages_.begin(), messages_.end(),
                         [&](const std::string& m) { return m.find(text) != std::string::npos; });
    });
  }

  /// How many datagrams so far contain `text`.
  long count(const std::string& text) {
    std::lock_guard lock(mutex_);
    return std::count_if(messages_.begin(), messages_.end(),
                         [&](const std::string& m) { return m.find(text) != std::string::npos; });
  }

 private:
  void read_until_stopped() {
    while (!stop_.load()) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      char buf[4096];
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) continue;
      std::lock_guard lock(mutex_);
      messages_.emplace_back(buf, static_cast<std::size_t>(n));
      arrived_.notify_all();
    }
  }
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::condition_variable arrived_;
  std::vector<std::string> messages_;
  std::thread reader_;
};

TEST(ServiceEndToEnd, ARealRunTalksToSystemdAndPapilioStatusReadsIt) {
  TempDir dir;
  NotifySocket notify(dir / "notify");
  const auto file = dir / "status.toml";
  // What systemd sets for the packaged unit: the notify socket, a watchdog, the runtime folder.
  setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
  setenv("WATCHDOG_USEC", "400000", 1);
  setenv("RUNTIME_DIRECTORY", dir.path().c_str(), 1);
  // The shipped sim config, with the room every real-time test run here gets (kRoomySafety): under
  // qemu beside other tests, 2,096 triangles at 100 Hz can overrun, and the overrun guard is not
  // what this tests.
  const auto config = dir / "sim.toml";
  papilio::testing::modbus::write_text(config, papilio::testing::modbus::edited_config("sim.toml", {}));
  papilio::testing::modbus::Child run({PAPILIO_BINARY, "run", "--config", config.string(), "--quiet"}, dir.path(),
                                      "run");
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  unsetenv("RUNTIME_DIRECTORY");

  ASSERT_TRUE(notify.wait_for("READY=1", 20s)) << run.err();
  EXPECT_TRUE(notify.wait_for("WATCHDOG=1", 20s)) << "no watchdog pet from a healthy loop";
  EXPECT_TRUE(notify.wait_for("STATUS=", 20s));
  const auto end = std::chrono::steady_clock::now() + 20s * papilio::testing::modbus::slow_factor();
  while (!std::filesystem::exists(file) && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(20ms);
  ASSERT_TRUE(std::filesystem::exists(file)) << run.err();

  const auto st = papilio::testing::run_process({PAPILIO_BINARY, "status", "--file", file.string()}, dir.path());
  EXPECT_EQ(st.exit_code, 0) << st.err;
  EXPECT_NE(st.out.find(fmt::format("(pid {}, papilio ", run.pid())), std::string::npos) << st.out;
  EXPECT_NE(st.out.find("  config      " + config.string()), std::string::npos) << st.out;
  EXPECT_NE(st.out.find("  supervisor  "), std::string::npos) << st.out;
  EXPECT_NE(st.out.find(" overruns"), std::string::npos) << st.out;
  EXPECT_NE(st.out.find("  bus         \"servos\" (sim): "), std::string::npos) << st.out;

  // systemctl stop: SIGTERM parks the sculpture, papilio says so, and the status file goes.
  run.stop(SIGTERM, 30s);  // stop() scales its bound for slow builds (150 s under qemu)
  EXPECT_EQ(run.exit_code(), 0) << run.err();
  EXPECT_NE(run.out().find("ended parked (stop requested)"), std::string::npos) << run.out();
  EXPECT_TRUE(notify.wait_for("STOPPING=1", 5s));
  EXPECT_FALSE(std::filesystem::exists(file));
  const auto gone = papilio::testing::run_process({PAPILIO_BINARY, "status", "--file", file.string()}, dir.path());
  EXPECT_EQ(gone.exit_code, 1);
  EXPECT_NE(gone.err.find("no papilio service is running"), std::string::npos) << gone.err;
}

// A trace whose reader stalls (a FIFO nobody reads, a disk that hangs) must not look to systemd like
// a hung loop: the pets come from a thread that never touches the trace, and so does the status file.
// Before they did, the first 256 KiB of trace blocked the one thread that did all three, and systemd
// would have aborted a healthy sculpture mid-flight without parking it.
TEST(ServiceEndToEnd, AStalledTraceReaderStopsNeitherTheWatchdogNorTheStatusFile) {
  TempDir dir;
  NotifySocket notify(dir / "notify");
  const auto file = dir / "status.toml";
  const auto fifo = dir / "trace.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // The reader is there (so the trace opens) but reads nothing until told.
  const int reader = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  ASSERT_GE(reader, 0);
  setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
  setenv("WATCHDOG_USEC", "1000000", 1);
  setenv("RUNTIME_DIRECTORY", dir.path().c_str(), 1);
  const auto config = dir / "sim.toml";
  papilio::testing::modbus::write_text(config, papilio::testing::modbus::edited_config("sim.toml", {}));
  papilio::testing::modbus::Child run({PAPILIO_BINARY, "run", "--config", config.string(), "--quiet", "--trace",
                                       fifo.string()},
                                      dir.path(), "run");
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  unsetenv("RUNTIME_DIRECTORY");
  ASSERT_TRUE(notify.wait_for("READY=1", 20s)) << run.err();

  // 1,500 ticks of rows (about 600 KB) are well past the pipe's 64 KiB and one 256 KiB hand-over:
  // the trace's own thread is stuck in write(2) by then. The status file still counts on.
  const auto ticks_in_status = [&] {
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) return std::int64_t{-1};
    try {
      return toml::parse_file(file.string())["ticks"].value_or<std::int64_t>(-1);
    } catch (const toml::parse_error&) {
      return std::int64_t{-1};  // never torn (atomic writes), but a race with the rename is harmless here
    }
  };
  const auto end = std::chrono::steady_clock::now() + 60s * papilio::testing::modbus::slow_factor();
  while (ticks_in_status() < 1500 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(50ms);
  ASSERT_GE(ticks_in_status(), 1500) << "the status file stopped while the trace's reader stalled\n" << run.err();
  const long pets = notify.count("WATCHDOG=1");
  std::this_thread::sleep_for(2500ms);  // five pets due at half the 1 s period
  EXPECT_GE(notify.count("WATCHDOG=1"), pets + 2) << "the pets stopped while the trace's reader stalled";
  const auto st = papilio::testing::run_process({PAPILIO_BINARY, "status", "--file", file.string()}, dir.path());
  EXPECT_EQ(st.exit_code, 0) << st.err;

  // The reader reads on; the run parks and ends with every row it counted in the FIFO.
  std::string text;
  std::thread drain([&] {
    ::fcntl(reader, F_SETFL, ::fcntl(reader, F_GETFL) & ~O_NONBLOCK);
    char buf[65536];
    for (ssize_t n; (n = ::read(reader, buf, sizeof buf)) > 0;) text.append(buf, static_cast<std::size_t>(n));
  });
  run.stop(SIGTERM, 30s);
  drain.join();
  ::close(reader);
  EXPECT_EQ(run.exit_code(), 0) << run.err();
  const long rows = static_cast<long>(std::count(text.begin(), text.end(), '\n')) - 1;
  EXPECT_GT(rows, 1500);
  EXPECT_NE(run.out().find(fmt::format("{} ({} rows)", fifo.string(), rows)), std::string::npos)
      << "the summary's row count is not what reached the reader, or rows were dropped\n"
      << run.out();
}

}  // namespace
}  // namespace papilio::app
