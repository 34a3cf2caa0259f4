// Smoke test of the lab's gpio-sim bank through libgpiod v2's C++ bindings (bookworm-backports'
// libgpiod-dev, static, via papilio::gpiodcxx2): the same checks as gpio_smoke_v1 in the v2 API,
// where one request holds several lines. Usage: gpio_smoke_v2 /dev/gpiochipN <gpio_sim_sysfs folder>
#include <cerrno>
#include <chrono>
#include <gpiod.hpp>
#include <system_error>

#include "smoke_support.hpp"

namespace {

using gpiod::line::value;
using smoke::check;
using namespace std::chrono_literals;

unsigned find(const gpiod::chip& chip, const smoke::Line& expected) {
  const int offset = chip.get_line_offset_from_name(expected.name);
  check(offset >= 0, std::string("line '") + expected.name + "' found by name");
  check(static_cast<unsigned>(offset) == expected.offset,
        std::string("line '") + expected.name + "' is offset " + std::to_string(expected.offset));
  return static_cast<unsigned>(offset);
}

// The next edge of `request` (5 s when one is expected, 0.2 s to show none comes): its line and
// type, or nothing.
struct Edge {
  bool seen = false;
  unsigned offset = 0;
  gpiod::edge_event::event_type type{};
};
Edge next_edge(gpiod::line_request& request, bool expected = true) {
  if (!request.wait_edge_events(expected ? std::chrono::nanoseconds(5s) : std::chrono::nanoseconds(200ms))) return {};
  gpiod::edge_event_buffer buffer(1);
  smoke::require(request.read_edge_events(buffer) == 1, "one edge event read");
  const auto& event = buffer.get_event(0);
  return {true, event.line_offset(), event.type()};
}

bool is(const Edge& edge, const smoke::Line& line, gpiod::edge_event::event_type type) {
  return edge.seen && edge.offset == line.offset && edge.type == type;
}

}  // namespace

int main(int argc, char** argv) {
  smoke::require(argc == 3, "usage: gpio_smoke_v2 /dev/gpiochipN <gpio_sim_sysfs folder>");
  const smoke::SimChip sim(argv[2]);
  std::printf("libgpiod %s\n", gpiod::api_version().c_str());

  gpiod::chip chip(argv[1]);
  const auto info = chip.get_info();
  check(info.label() == smoke::chip_label, "chip label is papilio-lab");
  check(info.num_lines() == 4, "chip has 4 lines");

  // Outputs in one request: the relay active-high, the LED active-low.
  const unsigned relay = find(chip, smoke::power_relay);
  const unsigned led = find(chip, smoke::status_led);
  auto outputs =
      chip.prepare_request()
          .set_consumer(smoke::consumer)
          .add_line_settings(
              relay,
              gpiod::line_settings().set_direction(gpiod::line::direction::OUTPUT).set_output_value(value::INACTIVE))
          .add_line_settings(led, gpiod::line_settings()
                                      .set_direction(gpiod::line::direction::OUTPUT)
                                      .set_active_low(true)
                                      .set_output_value(value::INACTIVE))
          .do_request();
  check(sim.value(relay) == 0, "power_relay is physically 0");
  check(sim.value(led) == 1, "active-low status_led at logical 0 is physically 1");
  outputs.set_value(relay, value::ACTIVE);
  check(sim.value(relay) == 1 && sim.value(led) == 1, "power_relay set active reads 1, status_led unchanged");
  outputs.set_value(led, value::ACTIVE);
  check(sim.value(led) == 0, "active-low status_led set active is physically 0");
  outputs.set_value(relay, value::INACTIVE);
  check(sim.value(relay) == 0, "power_relay set inactive reads 0");

  // Line info as another process sees it, and the kernel refusing a second requester.
  gpiod::chip other(argv[1]);
  const auto relay_info = other.get_line_info(relay);
  check(relay_info.used() && relay_info.consumer() == smoke::consumer, "power_relay is used by papilio-smoke");
  bool refused = false;
  try {
    other.prepare_request()
        .set_consumer("intruder")
        .add_line_settings(
            relay, gpiod::line_settings().set_direction(gpiod::line::direction::OUTPUT).set_output_value(value::ACTIVE))
        .do_request();
  } catch (const std::system_error& error) {
    refused = error.code().value() == EBUSY;
  }
  check(refused, "a second request of power_relay is refused with EBUSY");
  check(sim.value(relay) == 0, "the refused request did not drive power_relay");

  // Inputs: edges come from the simulator's pulls, each after the request that should see it.
  const unsigned estop = find(chip, smoke::estop);
  const unsigned pir = find(chip, smoke::pir);
  sim.pull(estop, false);
  sim.pull(pir, false);
  auto inputs = chip.prepare_request()
                    .set_consumer(smoke::consumer)
                    .add_line_settings(estop, gpiod::line_settings()
                                                  .set_direction(gpiod::line::direction::INPUT)
                                                  .set_edge_detection(gpiod::line::edge::BOTH))
                    .add_line_settings(pir, gpiod::line_settings()
                                                .set_direction(gpiod::line::direction::INPUT)
                                                .set_edge_detection(gpiod::line::edge::RISING))
                    .do_request();
  using type = gpiod::edge_event::event_type;
  check(inputs.get_value(estop) == value::INACTIVE, "estop reads inactive while pulled down");
  sim.pull(estop, true);
  check(is(next_edge(inputs), smoke::estop, type::RISING_EDGE), "estop pulled up: a rising edge on estop");
  check(inputs.get_value(estop) == value::ACTIVE, "estop reads active while pulled up");
  sim.pull(estop, false);
  check(is(next_edge(inputs), smoke::estop, type::FALLING_EDGE), "estop pulled down: a falling edge on estop");
  sim.pull(pir, true);
  check(is(next_edge(inputs), smoke::pir, type::RISING_EDGE), "pir pulled up: a rising edge on pir");
  sim.pull(pir, false);
  check(!next_edge(inputs, false).seen, "pir pulled down: no event (rising edges only)");

  inputs.release();
  outputs.release();
  std::printf("gpio_smoke_v2: all checks passed\n");
  return 0;
}
