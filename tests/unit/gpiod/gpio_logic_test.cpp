// The pure parts of issue 7: the status LED's patterns, the trigger behaviours (wake from rest,
// flee from a sensor) on the flight model, the path's detours, and the [gpio] config keys.
#include <gtest/gtest.h>

#include <fstream>

#include "../../support/paths.hpp"
#include "../../support/process.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/control/status_led.hpp"
#include "papilio/control/triggers.hpp"
#include "papilio/flight/model.hpp"

namespace papilio {
namespace {

using control::LedState;
using control::SafetyState;
using control::StopReason;

// ---- the status LED ----

// How the LED looks over `seconds` sampled at 100 Hz: the fraction lit, and how often it lights.
struct Look {
  double lit = 0.0;
  int flashes = 0;
};
Look look(LedState s, double seconds = 2.0) {
  Look l;
  bool was = false;
  const int n = static_cast<int>(seconds * 100);
  for (int i = 0; i < n; ++i) {
    const bool on = control::status_led_on(s, i * 0.01);
    l.lit += on;
    if (on && !was) ++l.flashes;
    was = on;
  }
  l.lit /= n;
  return l;
}

TEST(StatusLed, EachStateHasItsOwnPattern) {
  EXPECT_EQ(look(LedState::idle).lit, 0.0);
  EXPECT_EQ(look(LedState::running).lit, 1.0);
  const Look homing = look(LedState::homing), stopping = look(LedState::stopping), parked = look(LedState::parked),
             estop = look(LedState::estop), fault = look(LedState::fault);
  EXPECT_EQ(homing.flashes, 2);  // 1 Hz over 2 s
  EXPECT_NEAR(homing.lit, 0.5, 1e-9);
  EXPECT_EQ(stopping.flashes, 8);        // 4 Hz
  EXPECT_NEAR(stopping.lit, 0.5, 0.03);  // 0.125 s on, sampled every 0.01 s
  EXPECT_EQ(parked.flashes, 1);          // one short flash every 2 s
  EXPECT_NEAR(parked.lit, 0.05, 1e-9);
  EXPECT_EQ(estop.flashes, 20);  // 10 Hz
  EXPECT_EQ(fault.flashes, 4);   // two per second
  EXPECT_NEAR(fault.lit, 0.2, 1e-9);
}

TEST(StatusLed, AFaultStopIsToldApartFromARequestedOne) {
  EXPECT_EQ(control::led_state(SafetyState::stopping, StopReason::requested), LedState::stopping);
  EXPECT_EQ(control::led_state(SafetyState::parked, StopReason::requested), LedState::parked);
  EXPECT_EQ(control::led_state(SafetyState::parked, StopReason::none), LedState::parked);
  for (StopReason r :
       {StopReason::bus_lost, StopReason::loop_stalled, StopReason::overruns, StopReason::tracking_lost}) {
    EXPECT_EQ(control::led_state(SafetyState::stopping, r), LedState::fault);
    EXPECT_EQ(control::led_state(SafetyState::parked, r), LedState::fault);
  }
  EXPECT_EQ(control::led_state(SafetyState::estop, StopReason::bus_lost), LedState::estop) << "e-stop wins";
  EXPECT_EQ(control::led_state(SafetyState::homing, StopReason::none), LedState::homing);
  EXPECT_EQ(control::led_state(SafetyState::running, StopReason::none), LedState::running);
  EXPECT_EQ(control::led_state(SafetyState::idle, StopReason::none), LedState::idle);
}

// ---- detours on the path ----

TEST(PathDetour, ADetourEndsOnArrivalWithoutCountingAKeypoint) {
  flight::Path p({{flight::Vec3(0, 0, 1), flight::Vec3(3, 0, 1)}, 0.5, true});
  p.divert(flight::Vec3(0, 2, 1), false);
  EXPECT_TRUE(p.diverted());
  EXPECT_EQ(p.target(), flight::Vec3(0, 2, 1));
  EXPECT_FALSE(p.update(flight::Vec3(0, 0, 1))) << "at keypoint 0, but the detour comes first";
  EXPECT_EQ(p.arrivals(), 0);
  EXPECT_FALSE(p.update(flight::Vec3(0, 1.8, 1)));
  EXPECT_FALSE(p.diverted());
  EXPECT_EQ(p.arrivals(), 0);
  EXPECT_EQ(p.target(), flight::Vec3(0, 0, 1)) << "then on to the keypoint it was flying to";
}

TEST(PathDetour, APerchHoldsUntilCleared) {
  flight::Path p({{flight::Vec3(0, 0, 1), flight::Vec3(3, 0, 1)}, 0.5, true});
  p.divert(flight::Vec3(1, 1, 1), true);
  for (int i = 0; i < 3; ++i) p.update(flight::Vec3(1, 1, 1));
  EXPECT_TRUE(p.diverted());
  p.clear_divert();
  EXPECT_EQ(p.target(), flight::Vec3(0, 0, 1));
}

// ---- the trigger behaviours ----

flight::FlightParams small_flight() {
  flight::FlightParams fp;
  fp.wing_triangles = 64;
  fp.path.keypoints = {flight::Vec3(2, 0, 1.5), flight::Vec3(2, 2, 1.5), flight::Vec3(0, 2, 1.5)};
  fp.start_position_m = flight::Vec3(0, 0, 1.5);
  return fp;
}

TEST(FleePoint, StraightAwayFromTheSensorHorizontallyInsideTheBand) {
  const flight::Vec3 p = control::flee_point({1, 0, 1.5}, {0, 0, 0.2}, 2.0, {0.8, 2.4});
  EXPECT_NEAR(p.x(), 3.0, 1e-12);
  EXPECT_NEAR(p.y(), 0.0, 1e-12);
  EXPECT_NEAR(p.z(), 1.5, 1e-12) << "no dive or climb: away is horizontal";
  const flight::Vec3 q = control::flee_point({0, 0, 3.0}, {0, -1, 3.0}, 1.0, {0.8, 2.4});
  EXPECT_NEAR(q.y(), 1.0, 1e-12);
  EXPECT_NEAR(q.z(), 2.4, 1e-12) << "kept in the altitude band";
  const flight::Vec3 r = control::flee_point({0, 0, 1.5}, {0, 0, 0.0}, 1.0, {0.8, 2.4});
  EXPECT_NEAR((r - flight::Vec3(0, 0, 1.5)).norm(), 1.0, 1e-12) << "right above the sensor it still flees";
}

TEST(VisitorBehaviour, AWakeTriggerStartsAtRestThenRampsUpAndTakesOff) {
  flight::FlightModel f(small_flight());
  control::TriggerSpec pir;
  pir.name = "pir";
  pir.action = control::TriggerAction::wake;
  control::RestParams rest;
  rest.start_at_rest = true;
  rest.ramp_s = 2.0;
  rest.awake_s = 0.0;
  control::VisitorBehaviour b({pir}, rest, {0.8, 2.4}, std::nullopt);
  b.begin(f, 1.0);
  EXPECT_EQ(b.mode(), control::VisitorBehaviour::Mode::resting);
  EXPECT_EQ(f.manual_speed(), std::optional<double>(0.0)) << "wings still at rest";
  EXPECT_EQ(f.path().target(), flight::Vec3(0, 0, 1.5)) << "perched where it is";
  EXPECT_TRUE(b.fire(0, f, 5.0));
  EXPECT_EQ(b.mode(), control::VisitorBehaviour::Mode::waking);
  EXPECT_EQ(f.path().target(), flight::Vec3(2, 0, 1.5)) << "it takes off toward its next keypoint";
  b.update(f, 5.0);
  EXPECT_NEAR(*f.manual_speed(), 0.0, 1e-12);
  b.update(f, 5.5);
  EXPECT_NEAR(*f.manual_speed(), 0.25, 1e-12);
  b.update(f, 6.5);
  EXPECT_NEAR(*f.manual_speed(), 0.75, 1e-12);
  b.update(f, 7.0);
  EXPECT_EQ(f.manual_speed(), std::nullopt) << "awake: back to its own flight speed";
  EXPECT_EQ(b.mode(), control::VisitorBehaviour::Mode::flying);
  EXPECT_EQ(b.wakes(), 1);
}

TEST(VisitorBehaviour, CooldownIgnoresRepeatsAndAwakeTriggersOnlyKeepItAwake) {
  flight::FlightModel f(small_flight());
  control::TriggerSpec pir;
  pir.name = "pir";
  pir.cooldown_s = 3.0;
  control::RestParams rest;
  rest.start_at_rest = true;
  control::VisitorBehaviour b({pir}, rest, {0.8, 2.4}, std::optional<double>(0.6));
  EXPECT_FALSE(b.fire(0, f, 0.5)) << "nothing happens before the loop runs";
  b.begin(f, 1.0);
  EXPECT_TRUE(b.fire(0, f, 2.0));
  EXPECT_FALSE(b.fire(0, f, 4.9));
  EXPECT_EQ(b.ignored(), 1);
  b.update(f, 2.0 + rest.ramp_s);
  EXPECT_EQ(f.manual_speed(), std::optional<double>(0.6)) << "it returns to the run's --speed";
  EXPECT_TRUE(b.fire(0, f, 5.0));
  EXPECT_EQ(b.wakes(), 1) << "already awake";
}

TEST(VisitorBehaviour, FleeSetsATargetAwayFromTheSensorThenResumesThePath) {
  flight::FlightModel f(small_flight());
  control::TriggerSpec scare;
  scare.name = "door";
  scare.action = control::TriggerAction::flee;
  scare.sensor_m = flight::Vec3(-1, 0, 1.5);
  scare.flee_distance_m = 2.0;
  control::VisitorBehaviour b({scare}, {}, {0.8, 2.4}, std::nullopt);
  b.begin(f, 0.0);
  EXPECT_EQ(b.mode(), control::VisitorBehaviour::Mode::flying) << "no wake trigger: no rest";
  ASSERT_TRUE(b.fire(0, f, 1.0));
  const flight::Vec3 t = f.path().target();
  EXPECT_NEAR(t.x(), 2.0, 1e-9);
  EXPECT_NEAR(t.y(), 0.0, 1e-9);
  EXPECT_GT((t - scare.sensor_m).norm(), (f.state().position_m - scare.sensor_m).norm()) << "farther from the sensor";
  EXPECT_EQ(b.flees(), 1);
  // It flies there (attraction pulls it) and the detour ends; the path's keypoint comes back.
  for (int i = 0; i < 20000 && f.path().diverted(); ++i) f.step();
  EXPECT_FALSE(f.path().diverted());
}

TEST(VisitorBehaviour, WithNoVisitorForAwhileItSettlesOnTheKeypointItReaches) {
  flight::FlightModel f(small_flight());
  control::TriggerSpec pir;
  pir.name = "pir";
  control::RestParams rest;
  rest.start_at_rest = true;
  rest.ramp_s = 1.0;
  rest.awake_s = 0.5;
  control::VisitorBehaviour b({pir}, rest, {0.8, 2.4}, std::nullopt);
  b.begin(f, 0.0);
  b.fire(0, f, 0.0);
  double t = 0.0;
  const double dt = f.params().dt_s;
  for (int i = 0; i < 100000 && b.mode() != control::VisitorBehaviour::Mode::settling; ++i) {
    f.step();
    t += dt;
    b.update(f, t);
  }
  ASSERT_EQ(b.mode(), control::VisitorBehaviour::Mode::settling);
  EXPECT_EQ(f.path().target(), flight::Vec3(2, 0, 1.5)) << "perched on the keypoint it reached";
  EXPECT_TRUE(f.path().diverted());
  ASSERT_TRUE(f.manual_speed().has_value()) << "settling drives the wings by hand from its first tick";
  const double from = *f.manual_speed();
  EXPECT_GT(from, 0.0) << "it settles from the speed it flew at";
  b.update(f, t + 0.5);
  EXPECT_LT(*f.manual_speed(), from) << "the wings slow down";
  b.update(f, t + 1.0);
  EXPECT_EQ(b.mode(), control::VisitorBehaviour::Mode::resting);
  EXPECT_EQ(f.manual_speed(), std::optional<double>(0.0));
}

// ---- the [gpio] keys ----

using app::ConfigError;
using testing::TempDir;

using papilio::testing::kSim;

// The default sim config with its [gpio] table replaced by `gpio`.
std::string sim_with_gpio(const std::string& gpio) {
  std::string text = testing::read_file(kSim);
  const auto at = text.find("[gpio]");
  const auto end = text.find("\n[", at + 1);
  text.replace(at, end - at, gpio);
  const auto cal = text.find("calibration_file");
  text.replace(cal, text.find('\n', cal) - cal,
               "calibration_file = \"" + std::string(PAPILIO_SOURCE_DIR) + "/config/sim.calibration.toml\"");
  return text;
}

app::Settings load(const std::string& text, TempDir& dir) {
  const auto path = dir / "c.toml";
  std::ofstream(path) << text;
  return app::load_settings(path.string());
}

std::string error_of(const std::string& text, int* line = nullptr, std::string* key = nullptr) {
  TempDir dir;
  try {
    load(text, dir);
  } catch (const ConfigError& e) {
    if (line) *line = e.line();
    if (key) *key = e.key();
    return e.what();
  }
  return "(loaded)";
}

const char* kGpiod = R"([gpio]
backend = "gpiod"
chip = "pinctrl-bcm2711"
wake_ramp_s = 3

[gpio.estop]
line = "GPIO17"
active_low = true
bias = "pull-up"
debounce_ms = 5

[gpio.power_relay]
line = 27

[gpio.status_led]
chip = "/dev/gpiochip1"
line = "LED0"

[gpio.reset]
line = "GPIO23"
bias = "pull-up"
active_low = true
debounce_ms = 20

[[gpio.trigger]]
name = "pir"
line = "GPIO24"
behaviour = "wake"

[[gpio.trigger]]
name = "door"
line = "GPIO25"
behaviour = "flee"
sensor_m = [0.0, -3.0, 1.0]
flee_distance_m = 2.0
cooldown_s = 5
)";

TEST(GpioConfig, ReadsEveryLineAndTrigger) {
  TempDir dir;
  const app::Settings s = load(sim_with_gpio(kGpiod), dir);
  const app::GpioSettings& g = s.gpio;
  EXPECT_EQ(g.backend, "gpiod");
  EXPECT_EQ(s.gpio.backend, "gpiod");
  ASSERT_TRUE(g.estop && g.power_relay && g.status_led && g.reset);
  EXPECT_EQ(g.estop->chip, "pinctrl-bcm2711") << "[gpio] chip is every line's default";
  EXPECT_EQ(g.estop->line, "GPIO17");
  EXPECT_TRUE(g.estop->active_low);
  EXPECT_EQ(g.estop->bias, "pull-up");
  EXPECT_DOUBLE_EQ(g.estop->debounce_s, 0.005);
  EXPECT_EQ(g.estop->key, "gpio.estop");
  EXPECT_GT(g.estop->config_line, 0);
  EXPECT_EQ(g.power_relay->line, "27") << "an offset may be a number";
  EXPECT_EQ(g.status_led->chip, "/dev/gpiochip1");
  ASSERT_EQ(g.triggers.size(), 2u);
  EXPECT_EQ(g.triggers[0].behaviour.action, control::TriggerAction::wake);
  EXPECT_EQ(g.triggers[1].behaviour.action, control::TriggerAction::flee);
  EXPECT_EQ(g.triggers[1].behaviour.sensor_m, flight::Vec3(0.0, -3.0, 1.0));
  EXPECT_DOUBLE_EQ(g.triggers[1].behaviour.cooldown_s, 5.0);
  EXPECT_EQ(g.triggers[1].line.line, "GPIO25");
  EXPECT_TRUE(g.rest.start_at_rest) << "a wake trigger means it waits at rest";
  EXPECT_DOUBLE_EQ(g.rest.ramp_s, 3.0);
}

TEST(GpioConfig, TheExampleRaspberryPiConfigLoads) {
  const app::Settings s = app::load_settings(std::string(PAPILIO_SOURCE_DIR) + "/config/gpiod-raspberrypi.toml");
  EXPECT_EQ(s.gpio.backend, "gpiod");
  ASSERT_TRUE(s.gpio.estop);
  EXPECT_FALSE(s.gpio.triggers.empty());
}

TEST(GpioConfig, ErrorsNameTheFileLineKeyAndFix) {
  int line = 0;
  std::string key;
  std::string e = error_of(sim_with_gpio("[gpio]\nbackend = \"gpiod\"\n"), &line, &key);
  EXPECT_NE(e.find("there is no [gpio.estop]. Fix: add [gpio.estop]"), std::string::npos) << e;
  EXPECT_EQ(key, "gpio.backend");
  EXPECT_GT(line, 0);
  e = error_of(sim_with_gpio("[gpio]\nbackend = \"gpiod\"\n\n[gpio.estop]\nbias = \"pull-up\"\n"), &line, &key);
  EXPECT_NE(e.find("[gpio.estop] line: is missing. Fix:"), std::string::npos) << e;
  EXPECT_EQ(key, "gpio.estop.line");
  e = error_of(sim_with_gpio("[gpio]\nbackend = \"gpiod\"\n\n[gpio.estop]\nline = \"E\"\nbias = \"up\"\n"));
  EXPECT_NE(e.find("\"up\" is not known. Fix: use one of \"as-is\", \"disabled\", \"pull-up\", \"pull-down\""),
            std::string::npos)
      << e;
  e = error_of(
      sim_with_gpio("[gpio]\nbackend = \"gpiod\"\n\n[gpio.estop]\nline = \"E\"\n\n[gpio.status_led]\nline = \"L\"\n"
                    "debounce_ms = 3\n"));
  EXPECT_NE(e.find("unknown key \"debounce_ms\" in [gpio.status_led]"), std::string::npos)
      << "outputs have no debounce: " << e;
  e = error_of(
      sim_with_gpio("[gpio]\nbackend = \"gpiod\"\n\n[gpio.estop]\nline = \"E\"\n\n[gpio.reset]\nline = \"E\"\n"));
  EXPECT_NE(e.find("[gpio.reset] line: \"E\" is also [gpio.estop]. Fix: give each role its own line"),
            std::string::npos)
      << e;
  e = error_of(sim_with_gpio("[gpio]\nbackend = \"none\"\n\n[gpio.estop]\nline = \"E\"\n"));
  EXPECT_NE(e.find("is set, but [gpio] backend = \"none\""), std::string::npos) << e;
  e = error_of(sim_with_gpio("[gpio]\nbackend = \"sim\"\n\n[[gpio.trigger]]\nname = \"door\"\nbehaviour = \"flee\"\n"));
  EXPECT_NE(e.find("[gpio.trigger \"door\"] sensor_m: is missing"), std::string::npos) << e;
  e = error_of(sim_with_gpio("[gpio]\n\n[[gpio.trigger]]\nname = \"door\"\nbehaviour = \"flee\"\nsensor_m = [0, 0, 1]\n"
                             "flee_distance_m = 9\n"));
  EXPECT_NE(e.find("not within [flight] sensory_range_m"), std::string::npos) << e;
  e = error_of(sim_with_gpio("[gpio]\n\n[[gpio.trigger]]\nname = \"pir\"\n"));
  EXPECT_NE(e.find("behaviour: is missing. Fix: behaviour = \"wake\""), std::string::npos) << e;
  e = error_of(sim_with_gpio("[gpio]\n\n[[gpio.trigger]]\nname = \"pir\"\nbehaviour = \"wake\"\n\n[[gpio.trigger]]\n"
                             "name = \"pir\"\nbehaviour = \"wake\"\n"));
  EXPECT_NE(e.find("\"pir\" names two triggers"), std::string::npos) << e;
  e = error_of(sim_with_gpio("[gpio]\nbackend = \"gpoid\"\n"));
  EXPECT_NE(e.find("\"gpoid\" is not known. Fix: use one of \"sim\", \"gpiod\", \"none\""), std::string::npos) << e;
}

TEST(GpioConfig, TheSimBackendTakesTheSameTablesWithoutLines) {
  TempDir dir;
  const app::Settings s =
      load(sim_with_gpio(
               "[gpio]\nbackend = \"sim\"\n\n[gpio.reset]\n\n[[gpio.trigger]]\nname = \"pir\"\nbehaviour = \"wake\"\n"),
           dir);
  EXPECT_TRUE(s.gpio.reset);
  EXPECT_EQ(s.gpio.triggers.size(), 1u);
}

}  // namespace
}  // namespace papilio
