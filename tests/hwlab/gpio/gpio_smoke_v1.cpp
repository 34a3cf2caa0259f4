// Smoke test of the lab's gpio-sim bank through the system's libgpiod v1.6 C API (Debian 12):
// lines found by name, outputs driven (active-high and active-low) and read back from the
// simulator, rising and falling edge events from its pulls, a held line refused to a second
// requester. Usage: gpio_smoke_v1 /dev/gpiochipN <gpio_sim_sysfs folder>
#include <gpiod.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "smoke_support.hpp"

namespace {

using smoke::check;

gpiod_line* find(gpiod_chip* chip, const smoke::Line& expected) {
  gpiod_line* line = gpiod_chip_find_line(chip, expected.name);
  check(line != nullptr, std::string("line '") + expected.name + "' found by name");
  check(gpiod_line_offset(line) == expected.offset,
        std::string("line '") + expected.name + "' is offset " + std::to_string(expected.offset));
  return line;
}

// Waits for an edge on `line` (5 s when one is expected, 0.2 s to show none comes); returns its
// type, or 0 when none came.
int next_edge(gpiod_line* line, bool expected = true) {
  const timespec timeout = expected ? timespec{5, 0} : timespec{0, 200'000'000};
  if (gpiod_line_event_wait(line, &timeout) != 1) return 0;
  gpiod_line_event event{};
  smoke::require(gpiod_line_event_read(line, &event) == 0, "edge event read");
  return event.event_type;
}

}  // namespace

int main(int argc, char** argv) {
  smoke::require(argc == 3, "usage: gpio_smoke_v1 /dev/gpiochipN <gpio_sim_sysfs folder>");
  const smoke::SimChip sim(argv[2]);
  std::printf("libgpiod %s\n", gpiod_version_string());

  gpiod_chip* chip = gpiod_chip_open(argv[1]);
  check(chip != nullptr, std::string("open ") + argv[1]);
  check(std::strcmp(gpiod_chip_label(chip), smoke::chip_label) == 0, "chip label is papilio-lab");
  check(gpiod_chip_num_lines(chip) == 4, "chip has 4 lines");

  // Outputs: each write shows on exactly its own line.
  gpiod_line* relay = find(chip, smoke::power_relay);
  gpiod_line* led = find(chip, smoke::status_led);
  check(gpiod_line_request_output(relay, smoke::consumer, 0) == 0, "power_relay requested as output, 0");
  check(gpiod_line_request_output_flags(led, smoke::consumer, GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW, 0) == 0,
        "status_led requested as active-low output, logical 0");
  check(sim.value(smoke::power_relay.offset) == 0, "power_relay is physically 0");
  check(sim.value(smoke::status_led.offset) == 1, "active-low status_led at logical 0 is physically 1");
  check(gpiod_line_set_value(relay, 1) == 0 && sim.value(smoke::power_relay.offset) == 1 &&
            sim.value(smoke::status_led.offset) == 1,
        "power_relay set to 1 reads 1, status_led unchanged");
  check(gpiod_line_set_value(led, 1) == 0 && sim.value(smoke::status_led.offset) == 0,
        "active-low status_led set to logical 1 is physically 0");
  check(gpiod_line_set_value(relay, 0) == 0 && sim.value(smoke::power_relay.offset) == 0,
        "power_relay set to 0 reads 0");

  // Line info as another process sees it, and the kernel refusing a second requester.
  gpiod_chip* other = gpiod_chip_open(argv[1]);
  check(other != nullptr, "second handle on the chip");
  gpiod_line* relay_again = gpiod_chip_get_line(other, smoke::power_relay.offset);
  check(relay_again != nullptr && gpiod_line_is_used(relay_again) &&
            std::strcmp(gpiod_line_consumer(relay_again), smoke::consumer) == 0,
        "power_relay is used by papilio-smoke");
  errno = 0;
  check(gpiod_line_request_output(relay_again, "intruder", 1) == -1 && errno == EBUSY,
        "a second request of power_relay is refused with EBUSY");
  check(sim.value(smoke::power_relay.offset) == 0, "the refused request did not drive power_relay");
  gpiod_chip_close(other);

  // Inputs: edges come from the simulator's pulls, each after the request that should see it.
  gpiod_line* estop = find(chip, smoke::estop);
  gpiod_line* pir = find(chip, smoke::pir);
  sim.pull(smoke::estop.offset, false);
  sim.pull(smoke::pir.offset, false);
  check(gpiod_line_request_both_edges_events(estop, smoke::consumer) == 0, "estop requested for both edges");
  check(gpiod_line_request_rising_edge_events(pir, smoke::consumer) == 0, "pir requested for rising edges");
  check(gpiod_line_get_value(estop) == 0, "estop reads 0 while pulled down");
  sim.pull(smoke::estop.offset, true);
  check(next_edge(estop) == GPIOD_LINE_EVENT_RISING_EDGE, "estop pulled up: a rising edge");
  check(gpiod_line_get_value(estop) == 1, "estop reads 1 while pulled up");
  sim.pull(smoke::estop.offset, false);
  check(next_edge(estop) == GPIOD_LINE_EVENT_FALLING_EDGE, "estop pulled down: a falling edge");
  sim.pull(smoke::pir.offset, true);
  check(next_edge(pir) == GPIOD_LINE_EVENT_RISING_EDGE, "pir pulled up: a rising edge");
  sim.pull(smoke::pir.offset, false);
  check(next_edge(pir, false) == 0, "pir pulled down: no event (rising edges only)");
  check(next_edge(estop, false) == 0, "no stray estop edge");

  gpiod_chip_close(chip);  // releases every line
  std::printf("gpio_smoke_v1: all checks passed\n");
  return 0;
}
