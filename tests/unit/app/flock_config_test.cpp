// A flock's config (docs/flock.md): [[butterfly]] tables over the room's [flight], [maneuver] and
// [target]; joints that name their butterfly; [flock]'s rules; and the errors, each naming the
// file, line, key and a fix.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

#include "../../support/paths.hpp"
#include "papilio/app/config/calibration_file.hpp"
#include "papilio/app/config/settings.hpp"

// A named namespace: the unity build joins this file with config_test.cpp, which has its own helpers.
namespace flock_config_test {

using papilio::app::ConfigError;
using papilio::app::load_settings;
using papilio::app::Settings;
using papilio::testing::TempDir;

// Two butterflies on one loop of a path, a joint each, and one bus.
const std::string kRoom =
    "[target]\nmode = \"path\"\npath_points_m = [[2, 0, 1.5], [0, 2, 1.5], [-2, 0, 1.5], [0, -2, 1.5]]\n"
    "[[bus]]\nname = \"servos\"\ntype = \"sim\"\n";
const std::string kTwo = kRoom + "[[butterfly]]\nname = \"a\"\nstart_along_m = 0.0\n"
                                 "[[butterfly]]\nname = \"b\"\nstart_along_m = 3.0\nwing_triangles = 64\nseed = 7\n"
                                 "[[joint]]\nbutterfly = \"a\"\nname = \"flap\"\nangle = \"gamma\"\nchannel = 0\n"
                                 "[[joint]]\nbutterfly = \"b\"\nname = \"flap\"\nangle = \"gamma\"\nchannel = 1\n";

Settings load(const std::string& text) {
  TempDir dir;
  const auto path = dir / "c.toml";
  std::ofstream(path) << text;
  return load_settings(path.string());
}

ConfigError error_of(const std::string& text) {
  try {
    load(text);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "loaded without error:\n" << text;
  return ConfigError("", 0, "", "");
}

// The line of `needle`'s first appearance in `text`, from 1.
int line_of(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  return at == std::string::npos ? -1 : 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

TEST(FlockConfig, ButterfliesTakeTheRoomAndSetTheirOwn) {
  const Settings s = load(kTwo);
  ASSERT_EQ(s.butterflies.size(), 2u);
  EXPECT_EQ(s.butterfly_count(), 2);
  const auto& a = s.butterflies[0].flight;
  const auto& b = s.butterflies[1].flight;
  EXPECT_EQ(a.wing_triangles, s.flight.wing_triangles) << "the room's";
  EXPECT_EQ(b.wing_triangles, 64) << "its own";
  EXPECT_EQ(b.seed, 7u);
  EXPECT_EQ(a.seed, s.flight.seed + 1) << "each its own restlessness by default";
  EXPECT_EQ(a.path.mode, papilio::flight::TargetMode::path);
  EXPECT_GT((a.start_position_m - b.start_position_m).norm(), 1.0) << "3 m apart along the path";
  // Joints are named within their butterfly, and in full outside it.
  ASSERT_EQ(s.joints.size(), 2u);
  EXPECT_EQ(s.joints[0].name, "a.flap");
  EXPECT_EQ(s.joints[1].name, "b.flap");
  EXPECT_EQ(s.joints[1].short_name(), "flap");
  EXPECT_EQ(s.joints[1].butterfly, 1);
  const auto f = s.flock_params();
  EXPECT_EQ(f.butterflies.size(), 2u);
  EXPECT_TRUE(f.places.empty() || f.places[0].leader < 0);
}

TEST(FlockConfig, AConfigWithoutButterfliesIsOneAsBefore) {
  const Settings s = load_settings(papilio::testing::kSim);
  EXPECT_TRUE(s.butterflies.empty());
  EXPECT_EQ(s.butterfly_count(), 1);
  EXPECT_EQ(s.joints[1].name, "left_fore_flap");
  EXPECT_EQ(s.joints[1].short_name(), "left_fore_flap");
  EXPECT_EQ(s.joints[1].butterfly, 0);
}

TEST(FlockConfig, TheExampleInstallationLoads) {
  const Settings s = load_settings(std::string(PAPILIO_SOURCE_DIR) + "/config/flock-24.toml");
  EXPECT_EQ(s.butterflies.size(), 24u);
  EXPECT_EQ(s.joints.size(), 96u);
  EXPECT_EQ(s.buses.size(), 6u);
  EXPECT_EQ(s.flock_threads, 2);
  for (const auto& j : s.joints) EXPECT_EQ(j.bus, j.butterfly / 4) << j.name << ": four butterflies a board";
}

TEST(FlockConfig, PlacesLeadersAndLanes) {
  const std::string text = kRoom + "[[butterfly]]\nname = \"a\"\n"
                                   "[[butterfly]]\nname = \"b\"\nleader = \"a\"\nbehind_m = 0.8\nstart_along_m = 5.0\n"
                                   "[[butterfly]]\nname = \"c\"\npath_offset_m = [0, 0, 0.5]\n"
                                   "[[joint]]\nbutterfly = \"a\"\nname = \"flap\"\nangle = \"gamma\"\nchannel = 0\n";
  const Settings s = load(text);
  ASSERT_EQ(s.butterflies.size(), 3u);
  EXPECT_EQ(s.butterflies[1].place.leader, 0);
  EXPECT_DOUBLE_EQ(s.butterflies[1].place.behind_m, 0.8);
  EXPECT_NEAR(s.butterflies[2].flight.start_position_m.z() - s.butterflies[0].flight.start_position_m.z(), 0.5, 1e-12);
  EXPECT_NEAR(s.butterflies[2].flight.path.spline.points[0].z(), 2.0, 1e-12) << "its lane, moved up";
  const auto f = s.flock_params();
  ASSERT_EQ(f.places.size(), 3u);
  EXPECT_EQ(f.places[1].leader, 0);
  EXPECT_LT(f.places[0].leader, 0);
}

TEST(FlockConfig, ErrorsNameTheLineTheKeyAndTheFix) {
  struct Case {
    std::string text, key, fix;
    std::string at;  // the text whose line the error names
  };
  const std::string j0 = "[[joint]]\nname = \"flap\"\nangle = \"gamma\"\nchannel = 0\n";
  const std::vector<Case> cases = {
      {kRoom + "[[butterfly]]\nname = \"a\"\n[[butterfly]]\nname = \"b\"\nstart_along_m = 3\n" + j0, "butterfly",
       "Fix: name the butterfly this joint moves", "[[joint]]"},
      {kRoom +
           "[[butterfly]]\nname = \"a\"\n[[joint]]\nbutterfly = \"z\"\nname = \"f\"\nangle = \"gamma\"\nchannel = 0\n",
       "butterfly", "is not a [[butterfly]] name", "butterfly = \"z\""},
      {kRoom + "[[joint]]\nbutterfly = \"a\"\nname = \"f\"\nangle = \"gamma\"\nchannel = 0\n", "butterfly",
       "the config has no [[butterfly]] table", "butterfly = \"a\""},
      {kRoom + "[[butterfly]]\nname = \"a\"\n[[butterfly]]\nname = \"a\"\nstart_along_m = 3\n" + j0, "name",
       "names two butterflies", "name = \"a\"\nstart"},
      {kRoom + "[[butterfly]]\nname = \"a\"\n[[butterfly]]\nname = \"b\"\nstart_along_m = 0.1\n" + j0, "start_m",
       "closer than [flock] min_separation_m", "[[butterfly]]\nname = \"b\""},
      {kRoom + "[[butterfly]]\nname = \"a\"\n[[butterfly]]\nname = \"b\"\nleader = \"q\"\nstart_along_m = 3\n" + j0,
       "leader", "is no [[butterfly]]", "leader = \"q\""},
      {kRoom + "[flock]\nmin_separation_m = 0.5\nseparation_range_m = 0.4\n[[butterfly]]\nname = \"a\"\n" + j0,
       "separation_range_m", "about three times min_separation_m", "separation_range_m"},
      {"[[bus]]\nname = \"servos\"\ntype = \"sim\"\n[[butterfly]]\nname = \"a\"\nstart_along_m = 1\n" + j0,
       "start_along_m", "[target] flies keypoints", "start_along_m"},
  };
  for (const Case& c : cases) {
    const ConfigError e = error_of(c.text);
    const std::string what = e.what();
    EXPECT_EQ(e.key().substr(e.key().rfind('.') + 1), c.key) << what;
    EXPECT_NE(what.find(c.fix), std::string::npos) << what;
    EXPECT_NE(what.find("Fix:"), std::string::npos) << what;
    // A key that is not in the table (start_m from start_along_m) is named at the table's header.
    EXPECT_EQ(e.line(), line_of(c.text, c.at)) << what;
  }
}

TEST(FlockConfig, ACalibrationOfAFlocksJointsReadsBackAsWritten) {
  const Settings s = load(kTwo);
  std::vector<papilio::control::Calibration> cal = papilio::app::nominal_calibrations(s.joints);
  cal[1] = {1100.0, 1480.0, 1900.0, true, false};
  const std::string text = papilio::app::format_calibration_file("c.toml", s.joints, cal);
  EXPECT_NE(text.find("[joint.\"b.flap\"]"), std::string::npos) << "a dotted name is quoted, not nested:\n" << text;
  const auto back = papilio::app::parse_calibration(text, "c.calibration.toml", s.joints);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_TRUE(back[0].nominal);
  EXPECT_DOUBLE_EQ(back[1].min_us, 1100.0);
  EXPECT_DOUBLE_EQ(back[1].center_us, 1480.0);
  EXPECT_TRUE(back[1].reversed);
}

}  // namespace flock_config_test
