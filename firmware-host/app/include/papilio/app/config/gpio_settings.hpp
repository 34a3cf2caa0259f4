#pragma once
// The [gpio] section (docs/gpio.md, docs/config.md): which backend drives the sculpture's e-stop,
// servo power relay, status LED, reset and trigger inputs, and on which lines.
#include <optional>
#include <string>
#include <vector>

#include "papilio/configfile/section.hpp"
#include "papilio/control/triggers.hpp"

namespace papilio::app {

struct Settings;

/// One line: a [gpio.<role>] table or a [[gpio.trigger]].
struct GpioLineSettings {
  std::string key;      ///< e.g. "gpio.estop", for messages
  int config_line = 0;  ///< where its table starts in the config file
  std::string chip;     ///< label, path, gpiochipN or N; empty: [gpio] chip, else any chip
  std::string line;     ///< a line name or an offset; required with backend "gpiod"
  bool active_low = false;
  std::string bias = "as-is";  ///< inputs: "as-is", "disabled", "pull-up", "pull-down"
  double debounce_s = 0.0;     ///< inputs
};

/// A [[gpio.trigger]]: its line and what it does.
struct TriggerSettings {
  control::TriggerSpec behaviour;
  GpioLineSettings line;
};

struct GpioSettings {
  std::string backend = "sim";  ///< "sim", "gpiod" or "none"
  std::string consumer = "papilio";
  std::optional<GpioLineSettings> estop, power_relay, status_led, reset;
  std::vector<TriggerSettings> triggers;
  control::RestParams rest;  ///< start_at_rest when a wake trigger exists
  std::string file;          ///< the config file, for messages
};

/// Reads [gpio] into s.gpio. Throws ConfigError naming the file, line, key and
/// a fix. Called by load_settings after [target] and [flight].
void read_gpio(configfile::ConfigSection& section, Settings& s);

}  // namespace papilio::app
