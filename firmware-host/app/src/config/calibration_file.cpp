#include "papilio/app/config/calibration_file.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <optional>

#include "papilio/app/files/read_file.hpp"
#include "papilio/configfile/parse.hpp"
#include "papilio/configfile/section.hpp"

namespace papilio::app {

using configfile::ConfigError;
using configfile::ConfigSection;

namespace {

constexpr std::string_view kSealPrefix = "# checksum crc32:";
// A calibration for 32 joints is about 3 KB; anything this large is not one, and zlib's crc32()
// takes a 32-bit length.
constexpr std::size_t kMaxBytes = 1 << 20;
// The four keys papilio bench writes for every joint it calibrates: a table missing one is torn.
constexpr std::string_view kJointKeys[] = {"min_us", "center_us", "max_us", "reversed"};

std::uint32_t crc32_of(std::string_view bytes) {
  const uLong start = ::crc32(0L, Z_NULL, 0);
  return static_cast<std::uint32_t>(::crc32(start, reinterpret_cast<const Bytef*>(bytes.data()),
                                            static_cast<uInt>(bytes.size())));
}

/// The last line, when it is a seal: what it covers, its line number, and the sum it states
/// (nullopt when the line is there but cut short or garbled).
struct Seal {
  std::string_view body;
  int line = 0;
  std::optional<std::uint32_t> crc;
};

std::optional<Seal> find_seal(std::string_view text) {
  std::string_view t = text;
  if (!t.empty() && t.back() == '\n') t.remove_suffix(1);
  const std::size_t nl = t.rfind('\n');
  const std::size_t start = nl == std::string_view::npos ? 0 : nl + 1;
  const std::string_view last = t.substr(start);
  if (last.substr(0, kSealPrefix.size()) != kSealPrefix) return std::nullopt;
  Seal seal;
  seal.body = text.substr(0, start);
  seal.line = static_cast<int>(std::count(seal.body.begin(), seal.body.end(), '\n')) + 1;
  const std::string_view hex = last.substr(kSealPrefix.size());
  if (hex.size() == 8 && std::all_of(hex.begin(), hex.end(), [](char c) { return std::isxdigit(c) != 0; }))
    seal.crc = static_cast<std::uint32_t>(std::stoul(std::string(hex), nullptr, 16));
  return seal;
}

std::string restore_fix(const std::string& path) {
  return fmt::format("It was not used. Fix: restore it from its backup ({}.bak), or move it aside and recalibrate "
                     "with papilio bench",
                     path);
}

}  // namespace

std::vector<control::Calibration> nominal_calibrations(const std::vector<control::JointSpec>& joints) {
  std::vector<control::Calibration> out;
  for (const auto& j : joints) out.push_back(control::nominal_calibration(j));
  return out;
}

std::string format_calibration_file(std::string_view config_name, const std::vector<control::JointSpec>& joints,
                                    const std::vector<control::Calibration>& cal) {
  std::string listed, tables;
  for (std::size_t j = 0; j < joints.size() && j < cal.size(); ++j) {
    const control::Calibration& c = cal[j];
    if (c.nominal) continue;
    listed += fmt::format("{}\"{}\"", listed.empty() ? "" : ", ", joints[j].name);
    tables += fmt::format("\n[joint.{}]\nmin_us = {:.1f}\ncenter_us = {:.1f}\nmax_us = {:.1f}\nreversed = {}\n",
                          configfile::toml_key(joints[j].name), c.min_us, c.center_us, c.max_us,
                          c.reversed ? "true" : "false");
  }
  std::string body = fmt::format(
      "# papilio calibration for {}, written by `papilio bench`. Edit it only with papilio bench: the last\n"
      "# line is a checksum of every byte above it, and a file that does not match it is refused.\n"
      "# min_us / max_us: the pulses (µs) at the joint's min_deg / max_deg, swapped when reversed = true (the\n"
      "# pulse then falls as the angle rises); center_us: the pulse at 0°. The previous version is in .bak.\n"
      "format = {}\n"
      "joints = [{}]\n",
      config_name, kCalibrationFormat, listed);
  body += tables;
  body += '\n';
  return seal_calibration(body);
}

std::string seal_calibration(std::string_view body) {
  return fmt::format("{}{}{:08x}\n", body, kSealPrefix, crc32_of(body));
}

std::vector<control::Calibration> parse_calibration(std::string_view text, const std::string& path,
                                                    const std::vector<control::JointSpec>& joints,
                                                    std::vector<std::string>* warnings) {
  std::vector<control::Calibration> out = nominal_calibrations(joints);
  if (text.size() > kMaxBytes)
    throw ConfigError(path, 0, "",
                      fmt::format("the calibration file is {} bytes, far more than a calibration. {}", text.size(),
                                  restore_fix(path)));

  // The seal first: a torn or edited copy is refused whole, before any of it is believed.
  const std::optional<Seal> seal = find_seal(text);
  if (seal && !seal->crc)
    throw ConfigError(path, seal->line, "",
                      fmt::format("the calibration file is cut short: its checksum line is incomplete. {}",
                                  restore_fix(path)));
  if (seal && *seal->crc != crc32_of(seal->body))
    throw ConfigError(path, seal->line, "",
                      fmt::format("the calibration file does not match its checksum: it was damaged, or edited by "
                                  "hand (only papilio bench may write it). {}",
                                  restore_fix(path)));

  toml::table root;
  try {
    root = configfile::parse_toml(text, path);
  } catch (const toml::parse_error& e) {
    throw ConfigError(path, static_cast<int>(e.source().begin.line), "",
                      fmt::format("the calibration file is corrupt ({}). {}", e.description(), restore_fix(path)));
  }
  ConfigSection top(path, "", &root, 1);
  const long long format = top.get_int("format", 0, 1, kCalibrationFormat);
  if (format == 0)
    top.fail("format", fmt::format("is missing: the file is cut short, or was not written by papilio bench. {}",
                                   restore_fix(path)));
  std::optional<std::vector<std::string>> listed;
  if (format >= 2) {
    if (!seal) {
      // Where it stops: the last line there is.
      const auto lines = std::count(text.begin(), text.end(), '\n') + (text.empty() || text.back() == '\n' ? 0 : 1);
      throw ConfigError(path, static_cast<int>(std::max<std::ptrdiff_t>(lines, 1)), "",
                        fmt::format("the calibration file is cut short: it ends here, and its last line, the "
                                    "checksum, is missing. {}",
                                    restore_fix(path)));
    }
    listed = top.get_string_list("joints");
    if (!listed) top.fail("joints", fmt::format("is missing. {}", restore_fix(path)));
  } else if (warnings) {
    warnings->push_back(fmt::format("{}: a calibration of format 1 (the first papilio's) has no checksum, so a torn "
                                    "copy could pass. Fix: papilio bench save -c <config> writes it again as format "
                                    "{}, with one",
                                    path, kCalibrationFormat));
  }

  std::optional<ConfigSection> tables = top.section("joint");
  // Every joint the file lists has its table: a tear between tables cannot leave one nominal unseen.
  if (listed)
    for (const std::string& name : *listed)
      if (!tables || !tables->has(name))
        top.fail("joints", fmt::format("lists joint \"{}\", but the file has no [joint.{}] table: it is cut short or "
                                       "damaged. {}",
                                       name, name, restore_fix(path)));
  if (tables) {
    for (std::size_t i = 0; i < joints.size(); ++i) {
      auto c = tables->section(joints[i].name);
      if (!c) continue;
      if (listed && std::find(listed->begin(), listed->end(), joints[i].name) == listed->end())
        c->fail("", fmt::format("is not in the file's joints = [...] list. {}", restore_fix(path)));
      for (const std::string_view key : kJointKeys)
        if (!c->has(key))
          c->fail(key, fmt::format("is missing from joint \"{}\": the file is cut short or damaged. {}", joints[i].name,
                                   restore_fix(path)));
      control::Calibration& cal = out[i];
      cal.min_us = c->get_double("min_us", cal.min_us, control::kMinPulseUs, control::kMaxPulseUs, "µs");
      cal.center_us = c->get_double("center_us", cal.center_us, control::kMinPulseUs, control::kMaxPulseUs, "µs");
      cal.max_us = c->get_double("max_us", cal.max_us, control::kMinPulseUs, control::kMaxPulseUs, "µs");
      cal.reversed = c->get_bool("reversed", false);
      cal.nominal = false;
      if (!(cal.min_us < cal.center_us && cal.center_us < cal.max_us))
        c->fail("center_us", fmt::format("needs min_us < center_us < max_us, but they are {:g}, {:g}, {:g}. Fix: "
                                         "recalibrate the joint with papilio bench",
                                         cal.min_us, cal.center_us, cal.max_us));
      c->finish();
    }
    // A calibration for a joint the config does not have: the joint was removed. Refusing it would
    // lock out run and the bench alike, and only the bench should write this file.
    for (const auto& [name, line] : tables->unread_keys())
      if (warnings)
        warnings->push_back(fmt::format("{}:{}: [joint.{}] calibrates a joint this config does not have; it is "
                                        "ignored, and papilio bench drops it at its next save",
                                        path, line, name));
  }
  top.finish();
  return out;
}

std::vector<control::Calibration> load_calibration(const std::string& path,
                                                   const std::vector<control::JointSpec>& joints,
                                                   std::vector<std::string>* warnings) {
  const std::string text =
      read_regular_file(path, "the calibration file",
                        "name the file papilio bench wrote (calibration_file), or recalibrate with papilio bench");
  return parse_calibration(text, path, joints, warnings);
}

}  // namespace papilio::app
