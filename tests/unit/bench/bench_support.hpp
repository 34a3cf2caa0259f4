#pragma once
// A copy of the default sculpture (config/sim.toml and its calibration) in a fresh folder, for the
// bench tests: every test calibrates its own copy, and reads back what the bench wrote there.
#include <filesystem>
#include <optional>
#include <string>

#include "../../support/process.hpp"
#include "papilio/app/bench/files.hpp"
#include "papilio/app/config/settings.hpp"

namespace papilio::testing {

struct SimSculpture {
  SimSculpture() {
    std::filesystem::copy_file(std::string(PAPILIO_SOURCE_DIR) + "/config/sim.toml", dir / "sim.toml");
    std::filesystem::copy_file(std::string(PAPILIO_SOURCE_DIR) + "/config/sim.calibration.toml",
                               dir / "sim.calibration.toml");
  }
  std::string config() const { return (dir / "sim.toml").string(); }
  std::filesystem::path calibration() const { return dir / "sim.calibration.toml"; }
  /// The config and calibration as papilio reads them now.
  app::Settings settings() const { return app::load_settings(config()); }
  std::size_t joint(const std::string& name) const {
    const auto s = settings();
    for (std::size_t j = 0; j < s.joints.size(); ++j)
      if (s.joints[j].name == name) return j;
    ADD_FAILURE() << "no joint " << name;
    return 0;
  }
  control::Calibration calibration_of(const std::string& name) const { return settings().calibration.at(joint(name)); }
  /// Where the bench left the joint (its state file); nullopt when it has not.
  std::optional<double> pulse(const std::string& name) const {
    const auto s = settings();
    std::string warning;
    return app::load_bench_state(app::bench_state_path(s), s.joints, warning).pulse_us.at(joint(name));
  }
  TempDir dir;
};

}  // namespace papilio::testing
