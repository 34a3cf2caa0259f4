#include "papilio/control/safety_io.hpp"

#include <fmt/format.h>

#include "papilio/control/loop.hpp"

namespace papilio::control {

std::optional<std::string> rate_excess(double period_s, double max_hz, std::string_view bus_name) {
  const double asked = 1.0 / period_s;
  if (asked <= max_hz + 1e-9) return std::nullopt;
  return fmt::format("[loop] period_s = {:g} s asks bus \"{}\" for {:g} frames/s, more than the {:.1f} it can take",
                     period_s, bus_name, asked, max_hz);
}

SafetyIo::SafetyIo(const Sculpture& sculpture) : s_(sculpture) {}

bool SafetyIo::open(double period_s, std::string& error) {
  auto name_of = [&](std::size_t b) {
    const std::string device = s_.buses[b]->name();
    return b < s_.bus_names.size() ? fmt::format("\"{}\" ({})", s_.bus_names[b], device) : device;
  };
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    const hal::Status st = s_.buses[b]->open();
    if (st != hal::Status::ok) {
      // The bus's own words where it has them (the cause and its fix), else the status.
      const std::string why = s_.buses[b]->open_error();
      error = why.empty() ? fmt::format("cannot open bus {}: {}. Fix: check its cable, power and its [[bus]] settings",
                                        name_of(b), hal::to_string(st))
                          : fmt::format("cannot open bus {}: {}", name_of(b), why);
      return false;
    }
  }
  // What the device says once open, as the config's frame_rate_bound_hz() said before.
  for (std::size_t b = 0; b < s_.buses.size(); ++b) {
    const double most = s_.buses[b]->capabilities().max_update_hz;
    if (const auto excess =
            rate_excess(period_s, most, b < s_.bus_names.size() ? s_.bus_names[b] : s_.buses[b]->name())) {
      error = fmt::format("{}. Fix: raise period_s to at least {:.4g} s", *excess, 1.0 / most);
      return false;
    }
  }
  force_off();  // whatever a previous program left on
  return true;
}

void SafetyIo::set_power(bool on) {
  if (on == power_) return;
  if (on) {
    power_ = true;
    for (hal::ServoBus* b : s_.buses) b->set_enabled(true);
    if (s_.power_relay) s_.power_relay->write(true);  // closed last
  } else {
    force_off();
  }
}

void SafetyIo::force_off() {
  power_ = false;
  if (s_.power_relay) s_.power_relay->write(false);  // opened first
  for (hal::ServoBus* b : s_.buses) b->set_enabled(false);
}

void SafetyIo::sample(SupervisorInputs& in) {
  hal::EdgeEvent ev;
  if (s_.estop) {
    while (s_.estop->poll_edge(ev))
      if (ev.edge == hal::Edge::rising) in.estop_edge = true;
    bool held = true;  // an e-stop line that cannot be read counts as pressed
    if (s_.estop->read(held) != hal::Status::ok) held = true;
    in.estop_asserted = held;
  }
  if (estop_requested_.exchange(false)) in.estop_edge = true;
  if (s_.reset_button) {
    while (s_.reset_button->poll_edge(ev)) {
      if (ev.edge != hal::Edge::rising) continue;
      in.reset = true;  // refused by the supervisor while the e-stop is held
      ++reset_presses_;
    }
  }
  if (reset_requested_.exchange(false)) in.reset = true;
}

int SafetyIo::failing_bus(double timeout_s) const {
  for (std::size_t b = 0; b < s_.buses.size(); ++b)
    if (s_.critical(b) && static_cast<double>(s_.buses[b]->health().failing_for_ns) * 1e-9 > timeout_s)
      return static_cast<int>(b);
  return -1;
}

void SafetyIo::show(SafetyState state, StopReason reason, double t_s) {
  if (!s_.status_led) return;
  led_state_ = led_state(state, reason);
  const bool on = status_led_on(led_state_, t_s);
  if (on != led_on_ || !led_written_) {
    s_.status_led->write(on);
    led_on_ = on;
    led_written_ = true;
  }
}

}  // namespace papilio::control
