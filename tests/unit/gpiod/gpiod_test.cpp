// The libgpiod backend's logic behind the seam (hal/gpiod): debounce, active-low, edges handed to
// the tick, safe output levels, and the refusal messages for a missing chip or line, a busy line
// and a permission problem. The real seams are tested against gpio-sim in tests/hwlab/gpiod.
#include <gtest/gtest.h>
#include <time.h>

#include <cerrno>
#include <chrono>
#include <string>
#include <thread>

#include "fake_seam.hpp"
#include "papilio/hal/gpiod/debouncer.hpp"
#include "papilio/hal/gpiod/gpiod_lines.hpp"

namespace papilio::hal::gpiod {
namespace {

using testing::FakeGpio;
using testing::FakeSeam;

constexpr std::int64_t kMs = 1000000;

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const GpioError& e) {
    return e.what();
  }
  return "(no error)";
}

// ---- the debounce ----

TEST(Debouncer, LeadingEdgePassesAtOnceAndBouncesAreSwallowed) {
  Debouncer d(10 * kMs, false);
  EXPECT_EQ(d.on_edge(true, 100 * kMs), std::optional<bool>(true)) << "a press must pass at once, not after the window";
  EXPECT_EQ(d.changed_at_ns(), 100 * kMs);
  EXPECT_EQ(d.on_edge(false, 101 * kMs), std::nullopt);
  EXPECT_EQ(d.on_edge(true, 103 * kMs), std::nullopt);
  EXPECT_EQ(d.bounces(), 2);
  EXPECT_EQ(d.deadline(), 110 * kMs);
  EXPECT_EQ(d.on_time(109 * kMs), std::nullopt);
  EXPECT_EQ(d.on_time(110 * kMs), std::nullopt) << "it settled where it was reported";
  EXPECT_TRUE(d.level());
  EXPECT_EQ(d.deadline(), Debouncer::kNever);
  // After the window the release is a new change and passes at once.
  EXPECT_EQ(d.on_edge(false, 200 * kMs), std::optional<bool>(false));
}

TEST(Debouncer, AGlitchIsUndoneWhenTheWindowEnds) {
  Debouncer d(5 * kMs, false);
  EXPECT_EQ(d.on_edge(true, 0), std::optional<bool>(true));
  EXPECT_EQ(d.on_edge(false, 1 * kMs), std::nullopt);  // released during the window
  EXPECT_EQ(d.on_time(5 * kMs), std::optional<bool>(false)) << "the settled level wins at the window's end";
  EXPECT_EQ(d.changed_at_ns(), 5 * kMs);
  EXPECT_FALSE(d.level());
  EXPECT_EQ(d.deadline(), 10 * kMs) << "the settled change opens a window of its own";
}

TEST(Debouncer, NoWindowPassesEveryChangeButNoRepeats) {
  Debouncer d(0, false);
  EXPECT_EQ(d.on_edge(true, 1), std::optional<bool>(true));
  EXPECT_EQ(d.on_edge(true, 2), std::nullopt);
  EXPECT_EQ(d.on_edge(false, 3), std::optional<bool>(false));
  EXPECT_EQ(d.deadline(), Debouncer::kNever);
}

TEST(Debouncer, ABouncingPressGivesExactlyOnePressAndOneRelease) {
  // A contact that chatters for 3 ms on press and on release, with a 10 ms window.
  Debouncer d(10 * kMs, false);
  int rises = 0, falls = 0;
  auto count = [&](std::optional<bool> v) {
    if (v) (*v ? rises : falls)++;
  };
  std::int64_t t = 0;
  for (int i = 0; i < 7; ++i) count(d.on_edge(i % 2 == 0, t += kMs / 2));
  count(d.on_time(t + 20 * kMs));
  t += 100 * kMs;
  for (int i = 0; i < 7; ++i) count(d.on_edge(i % 2 != 0, t += kMs / 2));
  count(d.on_time(t + 20 * kMs));
  EXPECT_EQ(rises, 1);
  EXPECT_EQ(falls, 1);
  EXPECT_EQ(d.bounces(), 12);
}

// ---- lines through the bank ----

struct Board {
  FakeGpio gpio;
  std::unique_ptr<GpiodBank> bank;
  Board() {
    gpio.add_chip("pinctrl-bcm2711", {"ID_SDA", "ID_SCL", "GPIO2", "GPIO3", "estop", "relay", "led", "pir"});
    gpio.add_chip("gpio-expander", {"A0", "A1"});
    bank = std::make_unique<GpiodBank>(std::make_unique<FakeSeam>(gpio), "papilio");
  }
};

LineSpec spec(const std::string& key, const std::string& chip, const std::string& line) {
  LineSpec s;
  s.key = key;
  s.chip = chip;
  s.line = line;
  return s;
}

TEST(GpiodLookup, FindsLinesByLabelPathNumberAndName) {
  Board b;
  const ResolvedLine by_label = b.bank->resolve(spec("gpio.estop", "pinctrl-bcm2711", "estop"));
  EXPECT_EQ(by_label.chip_path, "/dev/gpiochip0");
  EXPECT_EQ(by_label.offset, 4u);
  EXPECT_EQ(b.bank->resolve(spec("k", "/dev/gpiochip1", "A1")).offset, 1u);
  EXPECT_EQ(b.bank->resolve(spec("k", "gpiochip1", "1")).chip_path, "/dev/gpiochip1");
  EXPECT_EQ(b.bank->resolve(spec("k", "0", "5")).offset, 5u);
  const ResolvedLine any = b.bank->resolve(spec("k", "", "A0"));
  EXPECT_EQ(any.chip_path, "/dev/gpiochip1") << "without chip, every chip is searched for the name";
  EXPECT_EQ(any.offset, 0u);
  EXPECT_EQ(by_label.describe(), "line \"estop\" (offset 4) of /dev/gpiochip0 [pinctrl-bcm2711]");
}

TEST(GpiodLookup, AWrongChipNamesTheKeyTheChipsThereAreAndThePiLabels) {
  Board b;
  const std::string e = error_of([&] { b.bank->resolve(spec("gpio.estop", "pinctrl-rp1", "estop")); });
  EXPECT_NE(e.find("[gpio.estop] chip \"pinctrl-rp1\" not found"), std::string::npos) << e;
  EXPECT_NE(e.find("gpiochip0 [pinctrl-bcm2711] (8 lines)"), std::string::npos) << e;
  EXPECT_NE(e.find("Fix: set chip"), std::string::npos) << e;
  EXPECT_NE(e.find("\"pinctrl-bcm2711\""), std::string::npos) << e;
}

TEST(GpiodLookup, AMissingLineOffsetOrKeyIsRefusedWithAFix) {
  Board b;
  std::string e = error_of([&] { b.bank->resolve(spec("gpio.power_relay", "pinctrl-bcm2711", "GPIO27")); });
  EXPECT_NE(e.find("[gpio.power_relay] no line named \"GPIO27\" on gpiochip0 [pinctrl-bcm2711]"), std::string::npos)
      << e;
  EXPECT_NE(e.find("Fix: use a name that gpioinfo lists"), std::string::npos) << e;
  e = error_of([&] { b.bank->resolve(spec("gpio.status_led", "gpiochip1", "7")); });
  EXPECT_NE(e.find("line 7 is beyond the 2 lines of gpiochip1 [gpio-expander]"), std::string::npos) << e;
  e = error_of([&] { b.bank->resolve(spec("gpio.reset", "", "7")); });
  EXPECT_NE(e.find("is an offset, which needs a chip"), std::string::npos) << e;
  e = error_of([&] { b.bank->resolve(spec("gpio.reset", "", "")); });
  EXPECT_NE(e.find("[gpio.reset] line is missing"), std::string::npos) << e;
}

TEST(GpiodLookup, NoChipsAtAllSaysToUseTheSimBackend) {
  FakeGpio gpio;
  GpiodBank bank(std::make_unique<FakeSeam>(gpio), "papilio");
  const std::string e = error_of([&] { bank.resolve(spec("gpio.estop", "", "estop")); });
  EXPECT_NE(e.find("no GPIO chips"), std::string::npos) << e;
  EXPECT_NE(e.find("backend = \"sim\""), std::string::npos) << e;
}

TEST(GpiodLookup, PermissionDeniedNamesTheGroupAndTheUdevRule) {
  FakeGpio gpio;
  gpio.add_chip("", {}, EACCES);
  GpiodBank bank(std::make_unique<FakeSeam>(gpio), "papilio");
  for (const std::string chip : {"", "pinctrl-bcm2711", "/dev/gpiochip0"}) {
    const std::string e = error_of([&] { bank.resolve(spec("gpio.estop", chip, "estop")); });
    EXPECT_NE(e.find("[gpio.estop] cannot open /dev/gpiochip0: permission denied"), std::string::npos)
        << chip << ": " << e;
    EXPECT_NE(e.find("gpio group"), std::string::npos) << e;
    EXPECT_NE(e.find("udev rule"), std::string::npos) << e;
  }
}

// EPERM on open is a device cgroup's refusal (systemd's DevicePolicy=, devices.allow), not the
// node's mode: the fix is the unit's DeviceAllow, not a group (hwlab.service-gpio stages it).
TEST(GpiodLookup, ADevicePolicyRefusalNamesDeviceAllowNotTheGroup) {
  FakeGpio gpio;
  gpio.add_chip("", {}, EPERM);
  GpiodBank bank(std::make_unique<FakeSeam>(gpio), "papilio");
  for (const std::string chip : {"", "pinctrl-bcm2711", "/dev/gpiochip0"}) {
    const std::string e = error_of([&] { bank.resolve(spec("gpio.estop", chip, "estop")); });
    EXPECT_NE(e.find("[gpio.estop] cannot open /dev/gpiochip0: operation not permitted, so a device policy forbids it"),
              std::string::npos)
        << chip << ": " << e;
    EXPECT_NE(e.find("Fix: add DeviceAllow=char-gpiochip rw to the unit"), std::string::npos) << e;
    EXPECT_EQ(e.find("gpio group"), std::string::npos) << e;
  }
}

TEST(GpiodLines, ABusyLineNamesItsHolderAndTheKey) {
  Board b;
  b.gpio.line(0, 5).holder = "gpio-fan";
  const std::string e = error_of([&] { b.bank->add_output(spec("gpio.power_relay", "pinctrl-bcm2711", "relay")); });
  EXPECT_NE(e.find("[gpio.power_relay] line \"relay\" (offset 5) of /dev/gpiochip0 [pinctrl-bcm2711] is already in use "
                   "by \"gpio-fan\""),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("Fix: stop the program that holds it"), std::string::npos) << e;
  // And papilio's own second request of a line it holds.
  b.bank->add_input(spec("gpio.estop", "", "estop"));
  const std::string twice = error_of([&] { b.bank->add_input(spec("gpio.reset", "", "estop")); });
  EXPECT_NE(twice.find("already in use by \"papilio\""), std::string::npos) << twice;
}

TEST(GpiodLines, TheKernelSeesActiveHighRequestsWithBiasAndEdgesAndSafeOutputLevels) {
  Board b;
  LineSpec in = spec("gpio.estop", "", "estop");
  in.active_low = true;
  in.bias = Bias::pull_up;
  b.bank->add_input(in);
  const auto& req = b.gpio.line(0, 4).request;
  EXPECT_FALSE(req.output);
  EXPECT_TRUE(req.edges);
  EXPECT_EQ(req.bias, Bias::pull_up);
  EXPECT_EQ(req.consumer, "papilio");
  // An active-low relay that must start open (not asserted) starts physically high.
  LineSpec relay = spec("gpio.power_relay", "", "relay");
  relay.active_low = true;
  GpiodOutput& out = b.bank->add_output(relay);
  EXPECT_TRUE(b.gpio.line(0, 5).request.output);
  EXPECT_TRUE(b.gpio.line(0, 5).request.initial_high) << "the safe level is set in the request itself";
  EXPECT_EQ(b.gpio.line(0, 5).writes, 0) << "no write was needed to get there";
  EXPECT_FALSE(out.asserted());
  ASSERT_EQ(out.write(true), Status::ok);
  EXPECT_FALSE(b.gpio.line(0, 5).high) << "asserted active-low is low on the pin";
  ASSERT_EQ(out.write(false), Status::ok);
  EXPECT_TRUE(b.gpio.line(0, 5).high);
}

TEST(GpiodLines, AFailedWriteIsReportedAndCounted) {
  Board b;
  GpiodOutput& out = b.bank->add_output(spec("gpio.status_led", "", "led"));
  b.gpio.line(0, 6).set_error = EIO;
  EXPECT_EQ(out.write(true), Status::io_error);
  EXPECT_FALSE(out.asserted()) << "the level last written, not the one asked for";
  EXPECT_EQ(out.failures(), 1);
}

TEST(GpiodLines, OutputsGoBackToTheirSafeLevelWhenReleased) {
  Board b;
  LineSpec relay = spec("gpio.power_relay", "", "relay");
  GpiodOutput& out = b.bank->add_output(relay);
  out.write(true);
  ASSERT_TRUE(b.gpio.line(0, 5).high);
  b.bank.reset();
  EXPECT_FALSE(b.gpio.line(0, 5).high) << "a released line keeps its level, so the relay is opened first";
  EXPECT_FALSE(b.gpio.line(0, 5).requested);
}

TEST(GpiodInputs, ActiveLowInvertsLevelsAndEdges) {
  Board b;
  b.gpio.line(0, 4).high = true;  // a pulled-up button, not pressed
  LineSpec s = spec("gpio.estop", "", "estop");
  s.active_low = true;
  GpiodInput& in = b.bank->add_input(s);
  bool asserted = true;
  ASSERT_EQ(in.read(asserted), Status::ok);
  EXPECT_FALSE(asserted);
  const std::int64_t t = now_ns();
  b.gpio.drive(0, 4, false, t);  // pressed: pulled low
  b.bank->service(0);
  ASSERT_EQ(in.read(asserted), Status::ok);
  EXPECT_TRUE(asserted);
  EdgeEvent ev;
  ASSERT_TRUE(in.poll_edge(ev));
  EXPECT_EQ(ev.edge, Edge::rising) << "pressing an active-low button is a rising (asserting) edge";
  EXPECT_EQ(ev.timestamp_ns, t) << "the kernel's timestamp is kept";
  EXPECT_FALSE(in.poll_edge(ev));
  b.gpio.drive(0, 4, true, t + kMs);
  b.bank->service(0);
  ASSERT_TRUE(in.poll_edge(ev));
  EXPECT_EQ(ev.edge, Edge::falling);
}

TEST(GpiodInputs, EdgesKeepTheirOrderAndAFullRingKeepsTheNewest) {
  Board b;
  LineSpec s = spec("gpio.trigger", "", "pir");
  GpiodInput& in = b.bank->add_input(s);
  const std::int64_t t0 = now_ns();
  for (int i = 0; i < 20; ++i) in.ingest({i % 2 == 0, t0 + i});
  EdgeEvent ev;
  std::vector<std::int64_t> stamps;
  std::vector<Edge> edges;
  while (in.poll_edge(ev)) {
    stamps.push_back(ev.timestamp_ns - t0);
    edges.push_back(ev.edge);
  }
  ASSERT_EQ(stamps.size(), 16u);
  EXPECT_EQ(stamps.front(), 4);
  EXPECT_EQ(stamps.back(), 19);
  EXPECT_EQ(edges.front(), Edge::rising) << "edge 4 is the third press";
  EXPECT_EQ(edges.back(), Edge::falling);
  EXPECT_EQ(in.dropped(), 4u);
}

TEST(GpiodInputs, ABouncingButtonThroughTheReaderGivesOnePress) {
  Board b;
  LineSpec s = spec("gpio.reset", "", "pir");
  s.debounce_ns = 50 * kMs;
  GpiodInput& in = b.bank->add_input(s);
  const std::int64_t t = now_ns();
  for (int i = 0; i < 9; ++i) b.gpio.drive(0, 7, i % 2 == 0, t + i * 100000);  // ends pressed
  b.bank->service(0);
  EdgeEvent ev;
  ASSERT_TRUE(in.poll_edge(ev));
  EXPECT_EQ(ev.edge, Edge::rising);
  EXPECT_FALSE(in.poll_edge(ev));
  EXPECT_EQ(in.bounces(), 8);
  bool asserted = false;
  in.read(asserted);
  EXPECT_TRUE(asserted);
}

TEST(GpiodInputs, TheReaderThreadDeliversEdgesWithoutTheTickWaiting) {
  Board b;
  GpiodInput& in = b.bank->add_input(spec("gpio.estop", "", "estop"));
  b.bank->start();
  b.gpio.drive(0, 4, true, now_ns());  // the fake's queue is written before its eventfd is signalled
  EdgeEvent ev;
  bool got = false;
  for (int i = 0; i < 2000 && !got; ++i) {  // bounded: the test fails rather than hangs
    got = in.poll_edge(ev);
    if (!got) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(got);
  EXPECT_EQ(ev.edge, Edge::rising);
  b.bank->stop();
}

TEST(GpiodInputs, AFailedLineReadsAsAnError) {
  Board b;
  GpiodInput& in = b.bank->add_input(spec("gpio.estop", "", "estop"));
  in.fail();
  bool asserted = false;
  EXPECT_EQ(in.read(asserted), Status::io_error) << "the loop counts an unreadable e-stop as pressed";
}

}  // namespace
}  // namespace papilio::hal::gpiod
