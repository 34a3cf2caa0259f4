#include "papilio/app/bench/files.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "papilio/app/files/read_file.hpp"
#include "papilio/configfile/parse.hpp"

namespace papilio::app {

namespace fs = std::filesystem;

std::string format_calibration(const Settings& s, const std::vector<control::Calibration>& cal) {
  return format_calibration_file(s.file.empty() ? std::string("this sculpture") : fs::path(s.file).filename().string(),
                                 s.joints, cal);
}

void save_calibration(const Settings& s, const std::vector<control::Calibration>& cal, FileOps& ops) {
  const std::string text = format_calibration(s, cal);
  // What goes to the disk must be what `papilio run` will read back: check it through the loader's
  // own parser, from memory, before the real file is touched.
  std::vector<control::Calibration> back;
  try {
    back = parse_calibration(text, s.calibration_file, s.joints);
  } catch (const ConfigError& e) {
    throw std::logic_error(std::string("the calibration would not load back: ") + e.what());
  }
  for (std::size_t j = 0; j < back.size(); ++j) {
    if (cal[j].nominal) continue;
    if (std::abs(back[j].min_us - cal[j].min_us) > 0.051 || std::abs(back[j].center_us - cal[j].center_us) > 0.051 ||
        std::abs(back[j].max_us - cal[j].max_us) > 0.051 || back[j].reversed != cal[j].reversed)
      throw std::logic_error(fmt::format("joint \"{}\" would not read back as written", s.joints[j].name));
  }
  write_file_atomically(s.calibration_file, text, {true, 0644}, ops);
}

bool mark_calibration(control::Calibration& cal, const control::JointSpec& js, Mark mark, double pulse_us,
                      std::string& error) {
  const double us = std::round(pulse_us * 10.0) / 10.0;  // no servo resolves finer
  if (!(us >= control::kMinPulseUs && us <= control::kMaxPulseUs)) {
    error = fmt::format("{:.1f} µs for \"{}\" is outside what any command may send ({:g}..{:g} µs, a standard "
                        "servo's widest range). Fix: mark a pulse inside it",
                        us, js.name, control::kMinPulseUs, control::kMaxPulseUs);
    return false;
  }
  control::Calibration c = cal;
  double* field = mark == Mark::center ? &c.center_us : ((mark == Mark::min) != c.reversed ? &c.min_us : &c.max_us);
  *field = us;
  c.nominal = false;
  if (!(c.min_us < c.center_us && c.center_us < c.max_us)) {
    const bool looks_reversed = (mark == Mark::min && us > c.center_us) || (mark == Mark::max && us < c.center_us);
    const char* name = mark == Mark::min ? "min" : mark == Mark::max ? "max" : "center";
    error = fmt::format(
        "{} = {:.1f} µs for \"{}\" would give min_us {:.1f}, center_us {:.1f}, max_us {:.1f}, which must rise in "
        "that order. Fix: {}",
        name, us, js.name, c.min_us, c.center_us, c.max_us,
        looks_reversed ? fmt::format("the pulse falls as this joint's angle rises: reverse it first (papilio bench "
                                     "reverse {}, or r in bench interactive), then mark again",
                                     js.name)
                       : std::string("mark center first, then min and max on either side of it"));
    return false;
  }
  cal = c;
  return true;
}

std::string bench_state_path(const Settings& s, const std::function<bool(const fs::path&)>& writable) {
  const fs::path config(s.file.empty() ? std::string("papilio.toml") : s.file);
  const std::string name = config.stem().string() + ".bench-state.toml";
  auto folder = [](const fs::path& file) { return file.parent_path().empty() ? fs::path(".") : file.parent_path(); };
  // Beside the config (a checkout, a config of one's own); else beside the calibration, which the
  // bench writes anyway (an installed board: /etc/papilio is root's, /var/lib/papilio the
  // service user's); else the user's own state folder.
  for (const fs::path& dir : {folder(config), folder(fs::path(s.calibration_file))})
    if (!dir.empty() && writable(dir)) return (dir / name).string();
  const char* xdg = std::getenv("XDG_STATE_HOME");
  const char* home = std::getenv("HOME");
  const fs::path state = xdg && *xdg     ? fs::path(xdg) / "papilio"
                         : home && *home ? fs::path(home) / ".local/state/papilio"
                                         : fs::path("/tmp") / "papilio-bench-state";
  std::error_code ec;
  fs::create_directories(state, ec);
  return (state / name).string();
}

bool folder_writable(const fs::path& dir) { return ::access(dir.c_str(), W_OK) == 0; }

BenchState load_bench_state(const std::string& path, const std::vector<control::JointSpec>& joints,
                            std::string& warning) {
  std::error_code ec;
  std::optional<std::string> text;  // a missing file is an empty state
  if (fs::exists(path, ec) && !(text = read_file_whole(path)))
    warning = fmt::format("{}: cannot read the bench state ({}); ignoring it, so joints without feedback start from "
                          "their park pose. Fix: nothing (delete the file to silence this)",
                          path, std::strerror(errno));
  return parse_bench_state(text.value_or(""), path, joints, warning);
}

BenchState parse_bench_state(std::string_view text, const std::string& path,
                             const std::vector<control::JointSpec>& joints, std::string& warning) {
  BenchState st;
  st.pulse_us.assign(joints.size(), std::nullopt);
  toml::table root;
  try {
    root = configfile::parse_toml(text, path);
  } catch (const toml::parse_error& e) {
    warning = fmt::format("{}:{}: the bench state is corrupt ({}); ignoring it, so joints without feedback start "
                          "from their park pose. Fix: nothing (delete the file to silence this)",
                          path, e.source().begin.line, e.description());
    return st;
  }
  const toml::table* js = root["joint"].as_table();
  if (!js) return st;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const auto v = (*js)[joints[j].name]["pulse_us"].value<double>();
    if (v && std::isfinite(*v) && *v >= 100.0 && *v <= 3000.0) st.pulse_us[j] = *v;
  }
  return st;
}

void save_bench_state(const std::string& path, const std::vector<control::JointSpec>& joints, const BenchState& st) {
  std::string out =
      "# papilio bench state: the pulse each joint was last left at by `papilio bench`, so the next bench\n"
      "# command starts from there. Not a config; deleting it is safe.\nformat = 1\n";
  for (std::size_t j = 0; j < joints.size() && j < st.pulse_us.size(); ++j)
    if (st.pulse_us[j])
      out += fmt::format("\n[joint.{}]\npulse_us = {:.2f}\n", configfile::toml_key(joints[j].name), *st.pulse_us[j]);
  write_file_atomically(path, out, {false, 0644});
}

}  // namespace papilio::app
