#include "papilio/app/hardware/gpio_world.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "papilio/hal/gpiod/gpiod_lines.hpp"

namespace papilio::app {

namespace gp = hal::gpiod;

namespace {

gp::Bias bias_of(const std::string& b) {
  if (b == "pull-up") return gp::Bias::pull_up;
  if (b == "pull-down") return gp::Bias::pull_down;
  if (b == "disabled") return gp::Bias::disabled;
  return gp::Bias::as_is;
}

gp::LineSpec line_spec(const GpioLineSettings& l) {
  gp::LineSpec s;
  s.key = l.key;
  s.chip = l.chip;
  s.line = l.line;
  s.active_low = l.active_low;
  s.bias = bias_of(l.bias);
  s.debounce_ns = std::llround(l.debounce_s * 1e9);
  return s;
}

std::string where(const GpioSettings& g, const GpioLineSettings& l) {
  return l.config_line > 0 ? fmt::format("{}:{}", g.file, l.config_line) : g.file;
}

}  // namespace

GpioWorld::GpioWorld(const GpioSettings& g, const hal::Clock& sim_clock, sim::SimDigitalIn* sim_estop,
                     sim::SimDigitalOut* sim_relay, std::unique_ptr<gp::Seam> seam)
    : settings_(g) {
  if (g.backend == "sim") {
    estop_ = sim_estop;
    relay_ = sim_relay;
    sim_led_ = std::make_unique<sim::SimDigitalOut>();
    led_ = sim_led_.get();
    if (g.reset) {
      sim_reset_ = std::make_unique<sim::SimDigitalIn>(sim_clock);
      reset_ = sim_reset_.get();
    }
    for (std::size_t i = 0; i < g.triggers.size(); ++i) {
      sim_triggers_.push_back(std::make_unique<sim::SimDigitalIn>(sim_clock));
      triggers_.push_back(sim_triggers_.back().get());
    }
    return;
  }
  if (g.backend != "gpiod") return;  // "none"
  if (!seam) seam = gp::make_libgpiod_seam();
  if (!seam)
    throw std::runtime_error(
        fmt::format("{}: [gpio] backend = \"gpiod\", but this papilio was built without libgpiod. Fix: install it "
                    "(scripts/install-deps.sh installs libgpiod-dev) and rebuild, or use backend = \"sim\"",
                    g.file));
  if (!g.estop)
    throw std::runtime_error(
        fmt::format("{}: [gpio] backend = \"gpiod\" needs [gpio.estop]. Fix: add it (docs/gpio.md)", g.file));
  bank_ = std::make_unique<gp::GpiodBank>(std::move(seam), g.consumer);
  const GpioLineSettings* current = nullptr;
  try {
    current = &*g.estop;
    gp::GpiodInput& estop = bank_->add_input(line_spec(*g.estop));
    estop_ = &estop;
    banner_ = fmt::format("{}: e-stop {}", bank_->version(), estop.where().describe());
    if (g.power_relay) {
      current = &*g.power_relay;
      gp::GpiodOutput& o = bank_->add_output(line_spec(*g.power_relay));  // open: servo power off
      relay_ = &o;
      banner_ += fmt::format(", relay {}", o.where().describe());
    }
    if (g.status_led) {
      current = &*g.status_led;
      led_ = &bank_->add_output(line_spec(*g.status_led));
    }
    if (g.reset) {
      current = &*g.reset;
      reset_ = &bank_->add_input(line_spec(*g.reset));
    }
    for (const TriggerSettings& t : g.triggers) {
      current = &t.line;
      triggers_.push_back(&bank_->add_input(line_spec(t.line)));
    }
    // A stuck button, or a wiring or active_low mistake, would latch the e-stop on the first tick
    // and leave the sculpture waiting for a reset it cannot take. Say so now instead.
    current = &*g.estop;
    bool pressed = false;
    if (estop.read(pressed) != hal::Status::ok || pressed)
      throw gp::GpioError(fmt::format(
          "[gpio.estop] {} reads pressed at start-up, so papilio will not start. Fix: release the e-stop button "
          "and run again; if it is released, the wiring or active_low is wrong (docs/gpio.md, \"Wiring the "
          "e-stop\")",
          estop.where().describe()));
  } catch (const gp::GpioError& e) {
    bank_.reset();  // release what was requested, outputs back to their safe levels
    throw std::runtime_error(fmt::format("{}: {}", where(g, *current), e.what()));
  }
  bank_->start();
}

GpioWorld::~GpioWorld() = default;  // the bank opens the relay and darkens the LED before releasing them

sim::SimDigitalIn* GpioWorld::sim_trigger(const std::string& name) {
  for (std::size_t i = 0; i < sim_triggers_.size(); ++i)
    if (settings_.triggers[i].behaviour.name == name) return sim_triggers_[i].get();
  return nullptr;
}

// ---- between ticks ----

namespace {
std::vector<control::TriggerSpec> behaviours(const GpioSettings& g) {
  std::vector<control::TriggerSpec> out;
  for (const auto& t : g.triggers) out.push_back(t.behaviour);
  return out;
}
}  // namespace

TriggerDriver::TriggerDriver(GpioWorld& gpio, flight::FlightModel& model, const Settings& s,
                             std::optional<double> base_speed)
    : gpio_(gpio),
      visitors_(model, behaviours(s.gpio), s.gpio.rest, s.altitude_band_m, base_speed),
      fired_(s.gpio.triggers.size(), false) {}

TriggerDriver::TriggerDriver(GpioWorld& gpio, flight::Flock& flock, const Settings& s, std::optional<double> base_speed)
    : gpio_(gpio),
      visitors_(flock, behaviours(s.gpio), s.gpio.rest, s.altitude_band_m, base_speed),
      fired_(s.gpio.triggers.size(), false) {}

void TriggerDriver::on_tick(const control::TickSample& sample) {
  hal::EdgeEvent ev;
  const bool running = sample.state == control::SafetyState::running;
  const auto& triggers = gpio_.triggers();
  for (std::size_t i = 0; i < triggers.size(); ++i)
    while (triggers[i]->poll_edge(ev))
      if (ev.edge == hal::Edge::rising && running) fired_[i] = true;  // presses while not flying are dropped
  if (running) {
    if (!visitors_.begun()) visitors_.begin(sample.t_s);
    for (std::size_t i = 0; i < fired_.size(); ++i) {
      if (!fired_[i]) continue;
      visitors_.fire(i, sample.t_s);
      fired_[i] = false;
    }
    visitors_.update(sample.t_s);
  }
}

}  // namespace papilio::app
