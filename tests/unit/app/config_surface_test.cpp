// The whole config surface, walked key by key: every key that a shipped config makes papilio read
// (configfile::KeyLog records each getter's key, section, line and bounds) is written again with
// values that must be refused (NaN, infinities, just past each bound, the wrong type), and each
// section gets a misspelled key. Every one must be a ConfigError naming that key and its line.
// A getter that lost its range check, or a section that lost finish()'s unknown-key check (a
// `max_velocty_dps = 50` then passes silently and the joint keeps 300 °/s), fails here by name.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../../support/process.hpp"
#include "../../support/slow_builds.hpp"
#include "papilio/app/config/settings.hpp"

namespace papilio::app {
namespace {

using configfile::KeyLog;
using configfile::KeyRead;
using papilio::testing::read_file;
using papilio::testing::TempDir;

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// The text with `key = value` in the key's section: over the key's own line(s) when the config has
// it, else right under the section's header (the top level: the first line). `line` is where it went.
std::string inject(const std::vector<std::string>& lines, const KeyRead& r, const std::string& key,
                   const std::string& value, int& line) {
  std::vector<std::string> out = lines;
  const std::string entry = key + " = " + value;
  if (r.key_line > 0 && key == r.key) {
    auto at = static_cast<std::size_t>(r.key_line - 1);
    // A value over several lines (a list of points): drop its continuation lines too.
    int depth = 0;
    std::size_t end = at;
    for (;; ++end) {
      for (char c : out[end]) depth += c == '[' ? 1 : c == ']' ? -1 : 0;
      if (depth <= 0 || end + 1 >= out.size()) break;
    }
    out.erase(out.begin() + static_cast<std::ptrdiff_t>(at) + 1, out.begin() + static_cast<std::ptrdiff_t>(end) + 1);
    out[at] = entry;
    line = r.key_line;
  } else {
    const std::size_t at = r.section.empty() ? 0 : static_cast<std::size_t>(r.section_line);
    out.insert(out.begin() + static_cast<std::ptrdiff_t>(at), entry);
    line = static_cast<int>(at) + 1;
  }
  std::string text;
  for (const auto& l : out) text += l + "\n";
  return text;
}

std::string number(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  std::string s = o.str();
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

// Values each kind of key must refuse.
std::vector<std::string> bad_values(const KeyRead& r) {
  using K = KeyRead::Kind;
  std::vector<std::string> v;
  const auto past = [](double b, int dir) { return b + dir * std::max(1.0, std::abs(b) * 0.5); };
  const bool lo = std::abs(r.min) < 1e15, hi = std::abs(r.max) < 1e15;
  switch (r.kind) {
    case K::number:
      v = {"nan", "inf", "-inf", "\"1.0\""};
      if (hi) v.push_back(number(past(r.max, +1)));
      if (lo) v.push_back(number(past(r.min, -1)));
      break;
    case K::integer:
      v = {"nan", "1.5"};  // not a quoted number: a GPIO line may be a number or a name
      if (hi) v.push_back(std::to_string(static_cast<long long>(r.max) + 1));
      if (lo) v.push_back(std::to_string(static_cast<long long>(r.min) - 1));
      break;
    case K::vec3:
      v = {"[nan, 0.0, 0.0]", "[0.0, inf, 0.0]", "[0.0, 0.0]"};
      if (hi) v.push_back("[0.0, 0.0, " + number(past(r.max, +1)) + "]");
      break;
    case K::vec3_list: v = {"[[nan, 0.0, 1.0]]", "[[0.0, -inf, 1.0]]", "7"}; break;
    case K::range: v = {"[nan, 1.0]", "[0.0, inf]", "[1.0]"}; break;
    case K::boolean: v = {"\"yes\"", "1"}; break;
    case K::choice: v = {"\"no-such-choice\"", "3"}; break;
    case K::string: v = {"3"}; break;
    case K::string_list: v = {"\"not a list\"", "[1, 2]"}; break;
  }
  return v;
}

struct Walk {
  long keys = 0, tries = 0, sections = 0;
  std::set<std::string> section_names;
};

// Loads `config` once under a KeyLog, then every bad value of every key it read, and a typo in every
// section; each must be refused naming the key (as "section.key") at the line it was written on.
Walk walk(const std::string& config) {
  Walk w;
  std::vector<KeyRead> reads;
  {
    KeyLog log;
    load_settings(config);
    for (const auto& r : log.reads())
      if (r.file == config) reads.push_back(r);  // not the calibration file's keys
  }
  const std::vector<std::string> lines = lines_of(read_file(config));
  TempDir dir;
  const std::string copy = (dir / std::filesystem::path(config).filename().string()).string();
  // The calibration beside the shipped config goes with the copy, so the walk sees the same keys.
  const std::string cal = config.substr(0, config.size() - 5) + ".calibration.toml";
  if (std::filesystem::exists(cal))
    std::filesystem::copy_file(cal, copy.substr(0, copy.size() - 5) + ".calibration.toml");

  const auto expect_refused = [&](const std::string& text, const std::string& section, const std::string& key, int line,
                                  const std::string& what) {
    std::ofstream(copy, std::ios::trunc) << text;
    ++w.tries;
    const std::string full = section.empty() ? key : section + "." + key;
    try {
      load_settings(copy);
      ADD_FAILURE() << config << ": [" << section << "] " << what << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), full) << config << ": " << what << ": " << e.what();
      EXPECT_EQ(e.line(), line) << config << ": " << what << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("Fix"), std::string::npos) << what << ": no fix: " << e.what();
    }
  };

  std::map<std::pair<std::string, int>, const KeyRead*> sections;
  std::set<std::pair<std::string, std::string>> seen;
  for (const KeyRead& r : reads) {
    sections.emplace(std::make_pair(r.section, r.section_line), &r);
    w.section_names.insert(r.section.substr(0, r.section.find(' ')));
    if (!seen.insert({r.section + "@" + std::to_string(r.section_line), r.key}).second) continue;
    ++w.keys;
    for (const std::string& value : bad_values(r)) {
      int line = 0;
      const std::string text = inject(lines, r, r.key, value, line);
      expect_refused(text, r.section, r.key, line, r.key + " = " + value);
    }
  }
  // A typo of a key it reads, in every section: the unknown-key check with its did-you-mean.
  for (const auto& [where, r] : sections) {
    ++w.sections;
    std::string typo = r->key;
    typo.erase(typo.size() / 2, 1);  // max_velocity_dps -> max_veloity_dps
    int line = 0;
    KeyRead absent = *r;
    absent.key_line = 0;
    const std::string text = inject(lines, absent, typo, "1", line);
    std::ofstream(copy, std::ios::trunc) << text;
    ++w.tries;
    try {
      load_settings(copy);
      ADD_FAILURE() << config << ": [" << r->section << "] the misspelled " << typo << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(typo), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(r->key), std::string::npos) << "no did-you-mean: " << e.what();
      EXPECT_EQ(e.line(), line) << e.what();
    }
  }
  return w;
}

TEST(ConfigSurface, EveryKeyOfTheDefaultSculptureRefusesNonFiniteOutOfRangeAndMistypedValues) {
  const Walk w = walk(std::string(PAPILIO_SOURCE_DIR) + "/config/sim.toml");
  // The sections the default sculpture has; a section that stopped being read would drop out here.
  for (const char* s : {"flight", "flight.vortex", "maneuver", "maneuver.beta", "target", "loop", "safety", "trace",
                        "gpio", "bus", "joint"})
    EXPECT_TRUE(w.section_names.count(s)) << "no key of [" << s << "] was walked";
  EXPECT_GT(w.keys, 100);
  std::printf("config/sim.toml: %ld keys in %ld sections, %ld bad configs refused\n", w.keys, w.sections, w.tries);
}

// Path mode's keys ([target] mode = "path"), through the shipped example that flies a path.
TEST(ConfigSurface, EveryKeyOfThePathExampleRefusesBadValuesToo) {
  const Walk w = walk(std::string(PAPILIO_SOURCE_DIR) + "/config/path.toml");
  EXPECT_TRUE(w.section_names.count("target"));
  EXPECT_GT(w.keys, 100);
  std::printf("config/path.toml: %ld keys in %ld sections, %ld bad configs refused\n", w.keys, w.sections, w.tries);
}

// Each backend's own keys, and the GPIO lines', through the shipped example of each.
TEST(ConfigSurface, EveryBackendsKeysRefuseBadValuesToo) {
  for (const char* name : {"modbus-rtu.toml", "modbus-tcp.toml", "maestro-usb.toml", "maestro-serial.toml",
                           "pca9685-mcp2221.toml", "pca9685-i2c.toml", "gpiod-raspberrypi.toml"}) {
    SCOPED_TRACE(name);
    // fmt, not operator+: GCC 12 at -O1 under TSan warns a false -Warray-bounds on the concatenation.
    const Walk w = walk(fmt::format("{}/config/{}", PAPILIO_SOURCE_DIR, name));
    EXPECT_TRUE(w.section_names.count("bus"));
    std::printf("config/%s: %ld keys in %ld sections, %ld bad configs refused\n", name, w.keys, w.sections, w.tries);
  }
}

// The ranges docs/config.md promises are the ones the code enforces, key by key. Widening a bound in
// the code (loop.period_s up to 2 s, say) without the page, or the page without the code, fails here;
// the walk above then tries values just past the bound the code enforces.
TEST(ConfigSurface, TheRangesDocsConfigMdPromisesAreTheOnesEnforced) {
  std::map<std::pair<std::string, std::string>, std::pair<double, double>> enforced;  // (section, key)
  {
    KeyLog log;
    const std::string config = std::string(PAPILIO_SOURCE_DIR) + "/config/sim.toml";
    load_settings(config);
    for (const auto& r : log.reads())
      if (r.file == config && (r.kind == KeyRead::Kind::number || r.kind == KeyRead::Kind::integer))
        enforced[{r.section.substr(0, r.section.find(' ')), r.key}] = {r.min, r.max};
  }
  // U+2212 (the docs' minus) to '-', char by char: std::string::replace here trips GCC 12's false
  // -Wstringop-overflow in some unity-build groupings.
  const auto to_double = [](const std::string& t) {
    std::string ascii;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t.compare(i, 3, "\u2212") == 0) {
        ascii += '-';
        i += 2;
      } else {
        ascii += t[i];
      }
    }
    return std::stod(ascii);
  };
  std::istringstream doc(read_file(std::string(PAPILIO_SOURCE_DIR) + "/docs/config.md"));
  std::string line, section;
  int range_column = -1, checked = 0;
  while (std::getline(doc, line)) {
    if (line.rfind("## [", 0) == 0) {
      section = line.substr(line.find_first_not_of("#[ "));
      section = section.substr(0, section.find(']'));
      range_column = -1;
      continue;
    }
    if (line.rfind("| key |", 0) == 0) {
      std::vector<std::string> heads;
      std::istringstream cells(line);
      for (std::string c; std::getline(cells, c, '|');) heads.push_back(c);
      range_column = -1;
      for (std::size_t i = 0; i < heads.size(); ++i)
        if (heads[i] == " range ") range_column = static_cast<int>(i);
      continue;
    }
    if (range_column < 0 || line.rfind("| `", 0) != 0) continue;
    std::vector<std::string> cells;
    std::istringstream in(line);
    for (std::string c; std::getline(in, c, '|');) cells.push_back(c);
    if (static_cast<int>(cells.size()) <= range_column) continue;
    const std::string key = cells[1].substr(cells[1].find('`') + 1, cells[1].rfind('`') - cells[1].find('`') - 1);
    const std::string range = cells[static_cast<std::size_t>(range_column)];
    const auto dash = range.find("\u2013");   // an en dash between the bounds: "0.001–60"
    if (dash == std::string::npos) continue;  // a choice, a bool, "≥ 1": not a closed range
    double lo = 0, hi = 0;
    try {
      lo = to_double(range.substr(1, dash - 1));
      hi = to_double(range.substr(dash + 3));
    } catch (const std::exception&) {
      continue;  // words, not numbers
    }
    // [maneuver.beta], [maneuver.gamma], ...: one table for five sections; sim.toml has [maneuver.beta].
    const std::string sec = section.rfind("maneuver.", 0) == 0 ? "maneuver.beta" : section;
    const auto it = enforced.find({sec, key});
    if (it == enforced.end()) continue;  // documented, but not read by the default sculpture
    EXPECT_NEAR(it->second.first, lo, 1e-9 * std::max(1.0, std::abs(lo))) << "[" << sec << "] " << key << ": " << range;
    EXPECT_NEAR(it->second.second, hi, 1e-9 * std::max(1.0, std::abs(hi)))
        << "[" << sec << "] " << key << ": " << range;
    ++checked;
  }
  EXPECT_GE(checked, 35) << "docs/config.md's range columns were not found";
  std::printf("docs/config.md: %d documented ranges match the code\n", checked);
}

}  // namespace
}  // namespace papilio::app
