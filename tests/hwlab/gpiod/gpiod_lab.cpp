// papilio's libgpiod backend against a real gpio-sim chip (issue 7), built once per libgpiod API
// (gpiod_lab_v1 on the system's 1.6, gpiod_lab_v2 on papilio::gpiod2): the same checks run the same
// papilio code over each seam. The "outside world" is gpio-sim's sysfs side (pull and value,
// Documentation/admin-guide/gpio/gpio-sim.rst in the kernel source).
//
//   gpiod_lab checks SYSFS CONFIG   lines by name, outputs read back, a busy line refused, a
//                                   bouncing input debounced, the e-stop latching the supervisor
//                                   and the reset sequence, a stuck e-stop refused
//   gpiod_lab run CONFIG SECONDS    `papilio run --fast -q` on CONFIG (the v2 build's papilio run)
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/gpio_world.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/app/run/run.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/hal/gpiod/gpiod_lines.hpp"

namespace {

namespace gp = papilio::hal::gpiod;
using papilio::control::SafetyState;

// The bank of the suite scripts: gpio_sim_bank gpiod papilio-lab estop power_relay status_led reset pir.
constexpr const char* kLabel = "papilio-lab";
enum Offset : unsigned { kEstop = 0, kRelay = 1, kLed = 2, kReset = 3, kPir = 4 };
const char* const kNames[] = {"estop", "power_relay", "status_led", "reset", "pir"};

void check(bool ok, const std::string& what) {
  std::printf("%s: %s\n", ok ? "ok" : "FAIL", what.c_str());
  std::fflush(stdout);
  if (!ok) std::exit(1);
}

class SimChip {
 public:
  explicit SimChip(std::string sysfs) : sysfs_(std::move(sysfs)) {}
  void pull(unsigned offset, bool up) const {
    std::ofstream f(file(offset, "pull"));
    f << (up ? "pull-up" : "pull-down");
    f.close();
    if (f.fail()) check(false, "sysfs: write " + file(offset, "pull"));
  }
  int value(unsigned offset) const {
    std::ifstream f(file(offset, "value"));
    int v = -1;
    f >> v;
    if (v != 0 && v != 1) check(false, "sysfs: read " + file(offset, "value"));
    return v;
  }

 private:
  std::string file(unsigned offset, const char* attr) const {
    return sysfs_ + "/sim_gpio" + std::to_string(offset) + "/" + attr;
  }
  std::string sysfs_;
};

gp::LineSpec spec(const std::string& key, const std::string& chip, const std::string& line) {
  gp::LineSpec s;
  s.key = key;
  s.chip = chip;
  s.line = line;
  return s;
}

// Waits (bounded, 10 s) until `in` reads `level`: the reader thread has taken the kernel's edge.
bool wait_level(papilio::hal::DigitalIn* in, bool level) {
  for (int i = 0; i < 100000; ++i) {
    bool now = !level;
    if (in->read(now) == papilio::hal::Status::ok && now == level) return true;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return false;
}

std::unique_ptr<gp::GpiodBank> bank(const char* consumer) {
  auto seam = gp::make_libgpiod_seam();
  check(seam != nullptr, "a libgpiod seam is linked in");
  return std::make_unique<gp::GpiodBank>(std::move(seam), consumer);
}

void lines_outputs_busy_debounce(const SimChip& sim) {
  auto b = bank("papilio-lab-test");
  std::printf("lab: seam %s (%s)\n", b->version().c_str(), gp::linked_libgpiod_api().c_str());
  for (unsigned o = 0; o < 5; ++o) {
    const gp::ResolvedLine r = b->resolve(spec("gpio.x", kLabel, kNames[o]));
    check(r.offset == o && r.chip_label == kLabel,
          std::string("line \"") + kNames[o] + "\" found by name on the chip labelled papilio-lab: " + r.describe());
  }
  const gp::ResolvedLine any = b->resolve(spec("gpio.x", "", "status_led"));
  check(any.offset == kLed, "and by name alone, searching every chip");

  gp::LineSpec relay = spec("gpio.power_relay", kLabel, "power_relay");
  relay.active_low = true;
  gp::GpiodOutput& r = b->add_output(relay);
  check(sim.value(kRelay) == 1, "active-low relay requested open: the pin reads 1 from the request on");
  r.write(true);
  check(sim.value(kRelay) == 0, "relay closed: the pin reads 0");
  gp::GpiodOutput& led = b->add_output(spec("gpio.status_led", kLabel, "status_led"));
  check(sim.value(kLed) == 0, "LED requested off: 0");
  led.write(true);
  check(sim.value(kLed) == 1, "LED lit: 1");

  auto other = bank("papilio-lab-other");
  std::string error;
  try {
    other->add_output(spec("gpio.power_relay", kLabel, "power_relay"));
  } catch (const gp::GpioError& e) {
    error = e.what();
  }
  std::printf("lab: %s\n", error.c_str());
  check(error.find("[gpio.power_relay] line \"power_relay\" (offset 1) of /dev/gpiochip") != std::string::npos &&
            error.find("is already in use by \"papilio-lab-test\"") != std::string::npos &&
            error.find("Fix: stop the program that holds it") != std::string::npos,
        "a line held by another consumer is refused, naming the key, the holder and the fix");

  // A contact that bounces five times within the window: one press, no release.
  gp::LineSpec reset = spec("gpio.reset", kLabel, "reset");
  reset.active_low = true;
  reset.bias = gp::Bias::pull_up;  // gpio-sim takes the bias as its pull: released reads 1
  reset.debounce_ns = 3'000'000'000LL;
  gp::GpiodInput& in = b->add_input(reset);
  b->start();
  bool asserted = true;
  check(in.read(asserted) == papilio::hal::Status::ok && !asserted, "reset button requested with a pull-up: released");
  for (int i = 0; i < 5; ++i) {
    sim.pull(kReset, false);
    if (i < 4) sim.pull(kReset, true);
  }
  check(wait_level(&in, true), "the first edge of the bouncing press passes");
  std::this_thread::sleep_for(std::chrono::milliseconds(3500));  // past the window
  int rises = 0, falls = 0;
  papilio::hal::EdgeEvent ev;
  while (in.poll_edge(ev)) (ev.edge == papilio::hal::Edge::rising ? rises : falls)++;
  check(rises == 1 && falls == 0, "9 raw edges in the debounce window give one press (" + std::to_string(rises) +
                                      " rising, " + std::to_string(falls) + " falling)");
  in.read(asserted);
  check(asserted, "and it reads pressed once settled");
  sim.pull(kReset, true);
  check(wait_level(&in, false), "released");
  // The bank puts outputs back to their safe levels before releasing them (a released Raspberry Pi
  // pin keeps driving its last level); gpio-sim itself sets a released line back to its pull, so
  // what the pins read now says nothing about papilio (tests/unit/gpiod covers the order).
  b.reset();
}

// The sculpture of `papilio run --fast`, GPIO on the chip through the config, as run wires it.
struct Run : papilio::control::TickObserver {
  papilio::app::Settings s;
  std::unique_ptr<papilio::app::Hardware> world;
  std::unique_ptr<papilio::flight::FlightModel> model;
  std::unique_ptr<papilio::control::ControlLoop> loop;
  std::unique_ptr<papilio::app::TriggerDriver> driver;
  std::int64_t period_ns;
  explicit Run(const std::string& config) : s(papilio::app::load_settings(config)) {
    period_ns = std::llround(s.period_s() * 1e9);
    world = std::make_unique<papilio::app::Hardware>(s, true);
    model = std::make_unique<papilio::flight::FlightModel>(s.flight);
    loop = std::make_unique<papilio::control::ControlLoop>(world->sculpture(*model), s.safety, s.limiter);
    driver = std::make_unique<papilio::app::TriggerDriver>(world->gpio(), *model, s, std::nullopt);
    std::string error;
    check(loop->start(error), "the loop starts " + error);
  }
  void on_tick(const papilio::control::TickSample& x) override {
    world->advance_to(loop->loop_elapsed_ns() + period_ns);
    driver->on_tick(x);
  }
  void ticks(int n) { loop->run(n, this); }
  SafetyState state() const { return loop->supervisor().state(); }
};

void estop_latches_the_supervisor(const SimChip& sim, const std::string& config) {
  {
    Run run(config);
    std::printf("lab: %s\n", run.world->gpio().banner().c_str());
    for (int i = 0; i < 1000 && run.state() != SafetyState::running; ++i) run.ticks(1);
    check(run.state() == SafetyState::running, "homed and running");
    check(sim.value(kRelay) == 0 && sim.value(kLed) == 1, "relay closed (active-low 0), LED lit while running");
    const auto pulled = std::chrono::steady_clock::now();
    sim.pull(kEstop, true);
    check(wait_level(run.world->gpio().estop(), true), "the e-stop press reached the reader thread");
    // Measured, not asserted (an emulated CPU): from the pin's change to the tick being able to see it.
    std::printf("lab: e-stop edge to the tick's side of the reader: %.0f us\n",
                std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - pulled).count());
    const auto before = run.loop->sample().tick;
    run.ticks(1);
    check(run.state() == SafetyState::estop && run.loop->sample().tick - before == 1,
          "a real edge latched the supervisor's e-stop on the next tick");
    check(sim.value(kRelay) == 1, "and the relay opened on that tick");
    // The reset button is refused while the e-stop is held, then homes once it is released.
    auto press_reset = [&] {
      sim.pull(kReset, false);
      check(wait_level(run.world->gpio().reset(), true), "reset pressed");
      sim.pull(kReset, true);
      check(wait_level(run.world->gpio().reset(), false), "reset released");
    };
    press_reset();
    run.ticks(2);
    check(run.state() == SafetyState::estop && run.loop->supervisor().refused_resets() == 1,
          "a reset while the e-stop is held is refused");
    sim.pull(kEstop, false);
    check(wait_level(run.world->gpio().estop(), false), "e-stop released");
    run.ticks(5);
    check(run.state() == SafetyState::estop, "released, nothing moves before a reset");
    press_reset();
    run.ticks(2);
    check(run.state() == SafetyState::homing && sim.value(kRelay) == 0,
          "the reset button homes it again, relay closed");
  }
  sim.pull(kEstop, true);
  std::string error;
  try {
    Run run(config);
  } catch (const std::exception& e) {
    error = e.what();
  }
  std::printf("lab: %s\n", error.c_str());
  check(error.find("[gpio.estop] line \"estop\" (offset 0) of /dev/gpiochip") != std::string::npos &&
            error.find("reads pressed at start-up") != std::string::npos && error.find("Fix:") != std::string::npos,
        "a stuck e-stop refuses to start, naming the line and the fix");
  sim.pull(kEstop, false);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string what = argc > 1 ? argv[1] : "";
  try {
    if (what == "checks" && argc == 4) {
      const SimChip sim(argv[2]);
      lines_outputs_busy_debounce(sim);
      estop_latches_the_supervisor(sim, argv[3]);
      return 0;
    }
    if (what == "run" && argc == 4) {
      papilio::app::RunOptions opt;
      opt.fast = true;
      opt.status = false;
      opt.duration_s = std::atof(argv[3]);
      return papilio::app::run_flight(papilio::app::load_settings(argv[2]), opt);
    }
  } catch (const std::exception& e) {
    std::printf("FAIL: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr, "usage: gpiod_lab checks SYSFS CONFIG | gpiod_lab run CONFIG SECONDS\n");
  return 2;
}
