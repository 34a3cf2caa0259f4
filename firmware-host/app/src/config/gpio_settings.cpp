// The keys of [gpio] (docs/gpio.md): the backend, the e-stop, relay, LED and reset lines, and the
// trigger inputs with their behaviours. Every error names the file, line, key and a fix.
#include "papilio/app/config/gpio_settings.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <map>

#include "papilio/app/config/settings.hpp"

namespace papilio::app {

namespace {

bool plain_name(const std::string& n) {
  return !n.empty() && n.size() <= 40 && std::all_of(n.begin(), n.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

// chip and line of one table. A line may be a name (a string) or an offset (an integer).
GpioLineSettings read_line(ConfigSection& t, const std::string& key, const std::string& default_chip, bool input,
                           bool gpiod) {
  GpioLineSettings l;
  l.key = key;
  l.config_line = t.line();
  l.chip = t.get_string("chip", default_chip);
  if (t.has("line")) {
    // A name is a string, an offset a whole number; a string is what get_int refuses.
    try {
      l.line = std::to_string(t.get_int("line", 0, 0, 100000));
    } catch (const ConfigError&) {
      l.line = t.get_string("line", "");
    }
  }
  if (l.line.empty() && t.has("line"))
    t.fail("line", "is empty. Fix: the line's name as gpioinfo lists it (e.g. line = \"GPIO17\") or its offset");
  if (l.line.empty() && gpiod)
    t.fail("line", "is missing. Fix: the line's name as gpioinfo lists it (e.g. line = \"GPIO17\"), or its offset "
                   "with chip");
  l.active_low = t.get_bool("active_low", false);
  if (input) {
    l.bias = t.get_choice("bias", "as-is", {"as-is", "disabled", "pull-up", "pull-down"});
    l.debounce_s = t.get_double("debounce_ms", 0.0, 0.0, 1000.0, "ms") * 1e-3;
  }
  return l;
}

}  // namespace

void read_gpio(ConfigSection& g, Settings& s) {
  GpioSettings& gs = s.gpio;
  gs.file = s.file;
  gs.backend = g.get_choice("backend", gs.backend, {"sim", "gpiod", "none"});
  const bool gpiod = gs.backend == "gpiod";
  const std::string chip = g.get_string("chip", "");
  gs.consumer = g.get_string("consumer", gs.consumer);
  if (!plain_name(gs.consumer))
    g.fail("consumer", "must be a plain name (letters, digits, _ or -). Fix: consumer = \"papilio\"");
  gs.rest.ramp_s = g.get_double("wake_ramp_s", gs.rest.ramp_s, 0.0, 60.0, "s");
  gs.rest.awake_s = g.get_double("awake_s", gs.rest.awake_s, 0.0, 86400.0, "s");

  struct Role {
    const char* name;
    std::optional<GpioLineSettings>* out;
    bool input;
  };
  const Role roles[] = {{"estop", &gs.estop, true},
                        {"power_relay", &gs.power_relay, false},
                        {"status_led", &gs.status_led, false},
                        {"reset", &gs.reset, true}};
  // Two roles on one line would fight over it; the kernel would refuse the second request anyway,
  // but here the message can say which two.
  std::map<std::pair<std::string, std::string>, std::string> used;
  auto claim = [&](ConfigSection& t, const GpioLineSettings& l) {
    if (l.line.empty()) return;
    const auto where = std::make_pair(l.chip, l.line);
    if (used.count(where))
      t.fail("line", fmt::format("\"{}\" is also [{}]. Fix: give each role its own line", l.line, used[where]));
    used[where] = l.key;
  };
  for (const Role& r : roles) {
    auto t = g.section(r.name);
    if (!t) continue;
    if (gs.backend == "none")
      t->fail("",
              "is set, but [gpio] backend = \"none\". Fix: set backend = \"gpiod\" (or \"sim\"), or remove the table");
    *r.out = read_line(*t, fmt::format("gpio.{}", r.name), chip, r.input, gpiod);
    claim(*t, **r.out);
    t->finish();
  }
  if (gpiod && !gs.estop)
    g.fail("backend", "is \"gpiod\", but there is no [gpio.estop]. Fix: add [gpio.estop] with the e-stop button's line "
                      "(docs/gpio.md): papilio does not drive real hardware without one");

  const flight::FlightParams& fp = s.flight;
  for (ConfigSection& t : g.section_array("trigger")) {
    if (gs.backend == "none")
      t.fail("", "is set, but [gpio] backend = \"none\". Fix: set backend = \"gpiod\" (or \"sim\"), or remove it");
    TriggerSettings tr;
    control::TriggerSpec& b = tr.behaviour;
    b.name = t.get_string("name", "");
    if (!plain_name(b.name))
      t.fail("name", "is missing or not a plain name. Fix: name each trigger, e.g. name = \"pir\" (letters, digits, _ "
                     "or -)");
    for (const auto& other : gs.triggers)
      if (other.behaviour.name == b.name)
        t.fail("name", fmt::format("\"{}\" names two triggers. Fix: rename one", b.name));
    t.rename(fmt::format("gpio.trigger \"{}\"", b.name));
    const std::string action = t.get_choice("behaviour", "", {"wake", "flee"});
    if (action.empty())
      t.fail("behaviour", "is missing. Fix: behaviour = \"wake\" (from rest, it takes off) or \"flee\" (it flies away "
                          "from the sensor)");
    b.action = action == "wake" ? control::TriggerAction::wake : control::TriggerAction::flee;
    b.cooldown_s = t.get_double("cooldown_s", b.cooldown_s, 0.0, 3600.0, "s");
    // In a flock a trigger may reach only the butterflies nearest its sensor (a PIR at one end of
    // a ceiling wakes the three above it).
    b.nearest = static_cast<int>(t.get_int("nearest", 0, 0, flight::Flock::kMaxButterflies));
    if (b.nearest > 0 && s.butterflies.empty())
      t.fail("nearest", "picks the butterflies of a flock nearest the sensor, but the config flies one butterfly. "
                        "Fix: remove it, or add the flock's [[butterfly]] tables (docs/flock.md)");
    if (b.nearest > 0 && b.action == control::TriggerAction::wake) {
      if (!t.has("sensor_m"))
        t.fail("sensor_m", "is missing: nearest = N wakes the N butterflies nearest the sensor. Fix: where the sensor "
                           "is, in the flight's coordinates, e.g. sensor_m = [0.0, -2.0, 1.0]");
      b.sensor_m = t.get_vec3("sensor_m", b.sensor_m, -1e4, 1e4, "m");
    }
    if (b.action == control::TriggerAction::flee) {
      if (!t.has("sensor_m"))
        t.fail("sensor_m",
               "is missing: a fleeing butterfly flies away from the sensor. Fix: where the sensor is, in the "
               "flight's coordinates, e.g. sensor_m = [0.0, -2.0, 1.0]");
      b.sensor_m = t.get_vec3("sensor_m", b.sensor_m, -1e4, 1e4, "m");
      b.flee_distance_m = t.get_double("flee_distance_m", b.flee_distance_m, 0.01, 1e4, "m");
      // The new target must pull (within the sensory range) and be more than an arrival away.
      if (b.flee_distance_m >= fp.sensory_range_m)
        t.fail("flee_distance_m",
               fmt::format("{:g} m is not within [flight] sensory_range_m = {:g} m, so nothing would "
                           "pull the butterfly there. Fix: use less than {:g} m",
                           b.flee_distance_m, fp.sensory_range_m, fp.sensory_range_m));
      if (b.flee_distance_m <= fp.path.arrival_radius_m)
        t.fail("flee_distance_m", fmt::format("{:g} m is within [target] arrival_radius_m = {:g} m: it would arrive at "
                                              "once. Fix: use more than {:g} m",
                                              b.flee_distance_m, fp.path.arrival_radius_m, fp.path.arrival_radius_m));
    }
    tr.line = read_line(t, t.name(), chip, true, gpiod);
    claim(t, tr.line);
    t.finish();
    if (b.action == control::TriggerAction::wake) gs.rest.start_at_rest = true;
    gs.triggers.push_back(std::move(tr));
  }
  g.finish();
}

}  // namespace papilio::app
