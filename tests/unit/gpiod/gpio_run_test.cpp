// The GPIO wiring of `papilio run` (issue 7), in lockstep: the libgpiod backend over the fake seam
// registered as this program's libgpiod, inside app::Hardware and the GPIO observer exactly as run
// wires them. E-stop latency in ticks, the relay's pin, the reset sequence through a reset button,
// the status LED's pin, trigger behaviours; the start-up refusals; and the binary's sim events.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "../../support/paths.hpp"
#include "../../support/process.hpp"
#include "../../support/trace.hpp"
#include "fake_seam.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/gpio_world.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/hal/gpiod/gpiod_lines.hpp"

namespace papilio {
namespace {

using control::SafetyState;
using testing::FakeGpio;
using testing::TempDir;

using papilio::testing::kSim;

FakeGpio* g_fake = nullptr;
std::unique_ptr<hal::gpiod::Seam> make_fake() { return std::make_unique<testing::FakeSeam>(*g_fake); }

// The default sim config with its [gpio] table replaced by `gpio`.
std::string with_gpio(const std::string& gpio) {
  std::string text = testing::read_file(kSim);
  const auto at = text.find("[gpio]");
  const auto end = text.find("\n[", at + 1);
  text.replace(at, end - at, gpio);
  const auto cal = text.find("calibration_file");
  text.replace(cal, text.find('\n', cal) - cal,
               "calibration_file = \"" + std::string(PAPILIO_SOURCE_DIR) + "/config/sim.calibration.toml\"");
  const auto wing = text.find("wing_triangles = 2096");
  text.replace(wing, 21, "wing_triangles = 64");  // these tests are not about the aerodynamics
  return text;
}

// A gpio-sim-like bank: e-stop (pull-down, active-high), an active-low relay, an LED, an active-low
// reset button with a pull-up, and a PIR.
const char* kLab = R"([gpio]
backend = "gpiod"
chip = "papilio-lab"
wake_ramp_s = 0.5
awake_s = 0

[gpio.estop]
line = "estop"
bias = "pull-down"

[gpio.power_relay]
line = "relay"
active_low = true

[gpio.status_led]
line = "led"

[gpio.reset]
line = "reset"
bias = "pull-up"
active_low = true

[[gpio.trigger]]
name = "pir"
line = "pir"
behaviour = "wake"
cooldown_s = 0
)";

enum Pin : unsigned { kEstop = 0, kRelay = 1, kLed = 2, kReset = 3, kPir = 4 };

struct Lab {
  FakeGpio gpio;
  TempDir dir;
  Lab() {
    gpio.add_chip("other-chip", {"x"});
    gpio.add_chip("papilio-lab", {"estop", "relay", "led", "reset", "pir"});
    gpio.line(1, kReset).high = true;  // pulled up, not pressed
    g_fake = &gpio;
    hal::gpiod::register_libgpiod(&make_fake, "fake");
  }
  ~Lab() { g_fake = nullptr; }
  bool pin(Pin p) { return gpio.line(1, p).high; }
  app::Settings settings(const std::string& gpio_text) {
    const auto path = dir / "lab.toml";
    std::ofstream(path) << with_gpio(gpio_text);
    return app::load_settings(path.string());
  }
};

// Waits (bounded) until the reader thread has handed the input's new level over.
void wait_level(hal::DigitalIn* in, bool level) {
  for (int i = 0; i < 5000; ++i) {
    bool now = !level;
    if (in->read(now) == hal::Status::ok && now == level) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  FAIL() << "the reader thread never delivered the edge";
}

// Hardware in lockstep with the GPIO observer, as run wires them.
struct Rig : control::TickObserver {
  app::Settings s;
  std::unique_ptr<app::Hardware> world;
  std::unique_ptr<flight::FlightModel> model;
  std::unique_ptr<control::ControlLoop> loop;
  std::unique_ptr<app::TriggerDriver> driver;
  std::int64_t period_ns;
  int led_writes = 0;

  explicit Rig(app::Settings settings) : s(std::move(settings)) {
    period_ns = std::llround(s.period_s() * 1e9);
    world = std::make_unique<app::Hardware>(s, true);
    model = std::make_unique<flight::FlightModel>(s.flight);
    loop = std::make_unique<control::ControlLoop>(world->sculpture(*model), s.safety, s.limiter);
    driver = std::make_unique<app::TriggerDriver>(world->gpio(), *model, s, std::nullopt);
    std::string error;
    EXPECT_TRUE(loop->start(error)) << error;
  }
  void on_tick(const control::TickSample& x) override {
    world->advance_to(loop->loop_elapsed_ns() + period_ns);
    driver->on_tick(x);
  }
  void ticks(int n) { loop->run(n, this); }
  SafetyState state() const { return loop->supervisor().state(); }
  bool run_until(SafetyState st, int max_ticks) {
    for (int i = 0; i < max_ticks && state() != st; ++i) ticks(1);
    return state() == st;
  }
  app::GpioWorld& gpio() { return world->gpio(); }
};

TEST(GpioRun, AnEStopEdgeLatchesOnTheNextTickAndDropsTheRelay) {
  Lab lab;
  Rig rig(lab.settings(kLab));
  EXPECT_TRUE(lab.pin(kRelay)) << "active-low relay requested open: its pin high from the start";
  ASSERT_TRUE(rig.run_until(SafetyState::running, 1000));
  EXPECT_FALSE(lab.pin(kRelay)) << "closed (low) while moving";
  EXPECT_TRUE(lab.pin(kLed)) << "running: lit";

  lab.gpio.drive(1, kEstop, true, 0);
  wait_level(rig.gpio().estop(), true);
  const std::int64_t pressed_at = rig.loop->sample().tick;
  rig.ticks(1);
  EXPECT_EQ(rig.state(), SafetyState::estop);
  EXPECT_EQ(rig.loop->sample().tick - pressed_at, 1) << "latched within one tick";
  EXPECT_TRUE(lab.pin(kRelay)) << "the relay opens on that same tick";
  EXPECT_EQ(rig.loop->supervisor().estops(), 1);
}

TEST(GpioRun, AResetButtonIsRefusedWhileHeldAndHomesOnceReleased) {
  Lab lab;
  Rig rig(lab.settings(kLab));
  ASSERT_TRUE(rig.run_until(SafetyState::running, 1000));
  lab.gpio.drive(1, kEstop, true, 0);
  wait_level(rig.gpio().estop(), true);
  rig.ticks(1);
  ASSERT_EQ(rig.state(), SafetyState::estop);

  auto press_reset = [&] {
    lab.gpio.drive(1, kReset, false, 0);  // active-low: pressed pulls it low
    wait_level(rig.gpio().reset(), true);
    lab.gpio.drive(1, kReset, true, 0);
    wait_level(rig.gpio().reset(), false);
  };
  press_reset();
  rig.ticks(2);
  EXPECT_EQ(rig.state(), SafetyState::estop) << "reset while the e-stop is held";
  EXPECT_EQ(rig.loop->supervisor().refused_resets(), 1);
  EXPECT_EQ(rig.loop->safety_io().reset_presses(), 1);

  lab.gpio.drive(1, kEstop, false, 0);
  wait_level(rig.gpio().estop(), false);
  rig.ticks(10);
  EXPECT_EQ(rig.state(), SafetyState::estop) << "released, but nothing moves before a reset";
  EXPECT_TRUE(lab.pin(kRelay));
  press_reset();
  rig.ticks(2);
  EXPECT_EQ(rig.state(), SafetyState::homing);
  EXPECT_FALSE(lab.pin(kRelay)) << "power back for homing";
  EXPECT_TRUE(rig.run_until(SafetyState::running, 1000));
}

TEST(GpioRun, TheLedPinFollowsThePatternOfTheState) {
  Lab lab;
  Rig rig(lab.settings(kLab));
  ASSERT_TRUE(rig.run_until(SafetyState::running, 1000));
  const int before = lab.gpio.line(1, kLed).writes;
  rig.ticks(100);
  EXPECT_EQ(lab.gpio.line(1, kLed).writes, before) << "steady while running: no writes at all";
  rig.loop->request_estop();
  rig.ticks(1);
  const int at_estop = lab.gpio.line(1, kLed).writes;
  rig.ticks(100);  // one second at 100 Hz
  EXPECT_EQ(lab.gpio.line(1, kLed).writes - at_estop, 20) << "10 Hz: ten flashes, twenty level changes";
}

TEST(GpioRun, APirPressWakesTheRestingButterfly) {
  Lab lab;
  Rig rig(lab.settings(kLab));
  ASSERT_TRUE(rig.run_until(SafetyState::running, 1000));
  rig.ticks(50);
  EXPECT_EQ(rig.driver->behaviour().mode(), control::VisitorBehaviour::Mode::resting);
  EXPECT_LT(rig.model->maneuver().flap_frequency_hz(), 0.5) << "its wings are still at rest";
  lab.gpio.drive(1, kPir, true, 0);
  wait_level(rig.gpio().triggers().at(0), true);
  rig.ticks(1);
  EXPECT_EQ(rig.driver->behaviour().wakes(), 1);
  rig.ticks(300);
  EXPECT_EQ(rig.driver->behaviour().mode(), control::VisitorBehaviour::Mode::flying);
  EXPECT_GT(rig.model->maneuver().flap_frequency_hz(), 3.0) << "flying";
}

std::string construction_error(const app::Settings& s) {
  try {
    app::Hardware world(s, true);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(started)";
}

TEST(GpioRun, AStuckEStopRefusesToStartNamingTheLineAndTheFix) {
  Lab lab;
  lab.gpio.line(1, kEstop).high = true;
  const app::Settings s = lab.settings(kLab);
  const std::string e = construction_error(s);
  EXPECT_NE(e.find("lab.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("[gpio.estop] line \"estop\" (offset 0) of /dev/gpiochip1 [papilio-lab] reads pressed at start-up"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("Fix: release the e-stop button"), std::string::npos) << e;
  EXPECT_FALSE(lab.gpio.line(1, kRelay).requested) << "everything requested was released again";
}

TEST(GpioRun, AMissingOrBusyLineRefusesToStart) {
  Lab lab;
  std::string text = kLab;
  text.replace(text.find("line = \"relay\""), 14, "line = \"relais\"");
  std::string e = construction_error(lab.settings(text));
  EXPECT_NE(e.find("[gpio.power_relay] no line named \"relais\" on gpiochip1 [papilio-lab]"), std::string::npos) << e;
  lab.gpio.line(1, kEstop).holder = "gpio-keys";
  e = construction_error(lab.settings(kLab));
  EXPECT_NE(e.find("[gpio.estop] line \"estop\" (offset 0) of /dev/gpiochip1 [papilio-lab] is already in use by "
                   "\"gpio-keys\""),
            std::string::npos)
      << e;
}

// ---- the binary ----

using papilio::testing::kBin;

TEST(GpioBinary, SimTriggersWakeAndScareTheButterflyInATrace) {
  TempDir dir;
  const auto cfg = dir / "visitors.toml";
  std::ofstream(cfg) << with_gpio(R"([gpio]
backend = "sim"
wake_ramp_s = 1.0
awake_s = 0

[[gpio.trigger]]
name = "pir"
behaviour = "wake"

[[gpio.trigger]]
name = "door"
behaviour = "flee"
sensor_m = [0.0, -3.0, 1.5]
flee_distance_m = 2.0
)");
  const auto trace = dir / "t.csv";
  const auto r =
      testing::run_process({kBin, "run", "--config", cfg.string(), "--fast", "-q", "--duration", "14", "--trace",
                            trace.string(), "--sim-event", "4:trigger:pir", "--sim-event", "10:trigger:door"},
                           dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const testing::Trace t = testing::load_trace(trace);
  double flap_before = 0.0, flap_after = 0.0;
  std::size_t at_door = 0;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const double ts = t.num(i, "t_s");
    if (t.str(i, "state") == "running" && ts < 4.0) flap_before = std::max(flap_before, t.num(i, "flap_hz"));
    if (ts > 7.0 && ts < 10.0) flap_after = std::max(flap_after, t.num(i, "flap_hz"));
    // The trigger acts on the model at 10 s; the trace shows the model as the servos perform it,
    // [safety] preview_s (0.4 s by default) later.
    if (at_door == 0 && ts >= 10.0 + control::LoopParams{}.preview_s) at_door = i;
  }
  EXPECT_LT(flap_before, 0.5) << "at rest until the visitor came";
  EXPECT_GT(flap_after, 5.0) << "flapping after the wake";
  ASSERT_GT(at_door, 0u);
  // Right after the door trigger (as performed) the target is the flee point: farther from the
  // sensor than the butterfly is.
  const std::size_t k = at_door + 2;
  const flight::Vec3 sensor(0.0, -3.0, 1.5);
  const flight::Vec3 target(t.num(k, "target_x_m"), t.num(k, "target_y_m"), t.num(k, "target_z_m"));
  const flight::Vec3 pos(t.num(k, "pos_x_m"), t.num(k, "pos_y_m"), t.num(k, "pos_z_m"));
  const flight::Vec3 away = pos - sensor;
  EXPECT_NEAR((target - pos).norm(), 2.0, 0.1);
  EXPECT_GT((target - pos).dot(flight::Vec3(away.x(), away.y(), 0.0)), 0.0) << "it flees away from the door";
}

TEST(GpioBinary, SimEStopLatchesOneTickLaterAndTheResetButtonHomesOnlyOnceReleased) {
  TempDir dir;
  const auto cfg = dir / "reset.toml";
  std::ofstream(cfg) << with_gpio("[gpio]\nbackend = \"sim\"\n\n[gpio.reset]\n");
  const auto trace = dir / "t.csv";
  // The reset at 5.5 s comes while the button is held; the one at 7 s after its release.
  const auto r = testing::run_process({kBin, "run", "--config", cfg.string(), "--fast", "-q", "--duration", "9",
                                       "--trace", trace.string(), "--sim-event", "5:estop", "--sim-event", "5.5:reset",
                                       "--sim-event", "6:release", "--sim-event", "7:reset"},
                                      dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const testing::Trace t = testing::load_trace(trace);
  std::vector<std::pair<double, std::string>> changes;
  for (std::size_t i = 0; i < t.rows.size(); ++i)
    if (changes.empty() || changes.back().second != t.str(i, "state"))
      changes.emplace_back(t.num(i, "t_s"), t.str(i, "state"));
  ASSERT_GE(changes.size(), 5u);
  EXPECT_EQ(changes[2].second, "e-stop");
  EXPECT_NEAR(changes[2].first, 5.01, 1e-6) << "pressed after the 5.00 s tick: latched on the very next one";
  EXPECT_EQ(changes[3].second, "homing");
  EXPECT_NEAR(changes[3].first, 7.01, 1e-6) << "the 5.5 s reset was refused; the 7 s one homes on the next tick";
  EXPECT_EQ(changes[4].second, "running");
  EXPECT_NE(r.out.find("e-stops 1"), std::string::npos) << r.out;
}

TEST(GpioBinary, AnUnknownTriggerIsAUsageError) {
  TempDir dir;
  const auto r = testing::run_process({kBin, "run", "--config", kSim, "--fast", "-q", "--duration", "1", "--sim-event",
                                       "1:trigger:pir"},
                                      dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no simulated [[gpio.trigger]] named \"pir\""), std::string::npos) << r.err;
}

TEST(GpioBinary, TheGpiodBackendOnAMachineWithoutChipsRefusesWithTheFix) {
  // This machine has no /dev/gpiochip*: the real seam of the binary's libgpiod looks and says so.
  TempDir dir;
  const auto cfg = dir / "pi.toml";
  std::ofstream(cfg) << with_gpio("[gpio]\nbackend = \"gpiod\"\n\n[gpio.estop]\nline = \"GPIO17\"\n");
  const auto r =
      testing::run_process({kBin, "run", "--config", cfg.string(), "--fast", "-q", "--duration", "1"}, dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("pi.toml:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[gpio.estop] this machine has no GPIO chips"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("backend = \"sim\""), std::string::npos) << r.err;
}

}  // namespace
}  // namespace papilio
