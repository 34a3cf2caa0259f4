// Config loading: typed getters with bounds, and errors that name file, line, key and fix.
#include <gtest/gtest.h>

#include <fstream>

#include "../../support/process.hpp"
#include "papilio/app/config.hpp"
#include "../../support/paths.hpp"

namespace {

using papilio::app::ConfigError;
using papilio::app::load_settings;
using papilio::testing::TempDir;

using papilio::testing::kSim;

// Loads `text` from a file and returns the error it raises (fails the test if it loads).
ConfigError error_of(const std::string& text) {
  TempDir dir;
  const auto path = dir / "c.toml";
  std::ofstream(path) << text;
  try {
    load_settings(path.string());
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "loaded without error:\n" << text;
  return ConfigError("", 0, "", "");
}

TEST(Config, DefaultSimConfigLoads) {
  const auto s = load_settings(kSim);
  EXPECT_EQ(s.flight.species, papilio::flight::Species::monarch);
  EXPECT_EQ(s.flight.wing_triangles, 2096);
  EXPECT_EQ(s.flight.path.keypoints.size(), 6u);
  EXPECT_TRUE(s.flight.path.loop);
  EXPECT_DOUBLE_EQ(s.flight.path.keypoints[1].z(), 1.8);
  EXPECT_EQ(s.flight.maneuver.angle[0].follows, papilio::flight::Angle::gamma);
  EXPECT_DOUBLE_EQ(s.altitude_band_m[0], 0.8);
}

TEST(Config, EmptyFileTakesTheBuiltInDefaults) {
  TempDir dir;
  std::ofstream(dir / "e.toml") << "# nothing\n";
  const auto s = load_settings((dir / "e.toml").string());
  EXPECT_EQ(s.flight.wing_triangles, 2096);
  EXPECT_DOUBLE_EQ(s.flight.maneuver.u_max_mps, 3.0);
  EXPECT_DOUBLE_EQ(s.loop.period_s, 0.01);
}

TEST(Config, UnknownKeyNamesLineAndSuggests) {
  const auto e = error_of("[flight]\nseed = 3\n\nwing_triangels = 100\n");
  EXPECT_EQ(e.line(), 4);
  EXPECT_EQ(e.key(), "flight.wing_triangels");
  EXPECT_NE(std::string(e.what()).find("did you mean \"wing_triangles\""), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("c.toml:4"), std::string::npos) << e.what();
}

TEST(Config, UnknownSectionIsAnError) {
  const auto e = error_of("[flihgt]\nseed = 3\n");
  EXPECT_EQ(e.line(), 1);
  EXPECT_NE(std::string(e.what()).find("unknown section [flihgt]"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("did you mean \"flight\""), std::string::npos) << e.what();
}

TEST(Config, OutOfRangeNamesTheAllowedRange) {
  const auto e = error_of("[maneuver]\nu_max_mps = 0\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_EQ(e.key(), "maneuver.u_max_mps");
  EXPECT_NE(std::string(e.what()).find("from 0.05 to 50 m/s"), std::string::npos) << e.what();
}

TEST(Config, WrongTypeSaysWhatItWants) {
  const auto e = error_of("[flight]\nseed = \"one\"\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_NE(std::string(e.what()).find("whole number"), std::string::npos) << e.what();
  const auto v = error_of("[target]\nkeypoints_m = [[0, 0]]\n");
  EXPECT_NE(std::string(v.what()).find("three numbers"), std::string::npos) << v.what();
}

TEST(Config, ChoicesListTheAlternatives) {
  const auto e = error_of("[flight]\nspecies = \"moth\"\n");
  EXPECT_NE(std::string(e.what()).find("\"monarch\", \"swallowtail\""), std::string::npos) << e.what();
}

TEST(Config, SyntaxErrorGivesTheLine) {
  const auto e = error_of("[flight]\nseed = 1\nspecies = monarch\n");
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(std::string(e.what()).find("not valid TOML"), std::string::npos) << e.what();
}

TEST(Config, MissingFileIsAClearError) {
  try {
    load_settings("/nonexistent/papilio.toml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/papilio.toml"), std::string::npos);
  }
}

TEST(Config, KeypointsBeyondTheSensoryRangeAreRefused) {
  const auto e = error_of("[target]\nkeypoints_m = [[0, 0, 1], [10, 0, 1]]\n");
  EXPECT_EQ(e.key(), "target.keypoints_m");
  EXPECT_NE(std::string(e.what()).find("sensory range"), std::string::npos) << e.what();
}

TEST(Config, OddTriangleCountIsRefusedWithTheFix) {
  const auto e = error_of("[flight]\nwing_triangles = 101\n");
  EXPECT_NE(std::string(e.what()).find("use 102"), std::string::npos) << e.what();
}

TEST(Config, FollowChainsAreRefused) {
  const auto e = error_of("[maneuver.beta]\nfollows = \"beta\"\n[maneuver.phi]\nfollows = \"zeta\"\n");
  EXPECT_EQ(e.key(), "maneuver.phi.follows");
  EXPECT_EQ(e.line(), 4);
}

TEST(Config, TheTablesOwnReadingOfBetaIsAvailable) {
  TempDir dir;
  std::ofstream(dir / "t.toml") << "[maneuver.beta]\nfollows = \"beta\"\nfreq_max_hz = 3\nmean_deg = 0\n";
  const auto s = load_settings((dir / "t.toml").string());
  EXPECT_EQ(s.flight.maneuver.angle[0].follows, papilio::flight::Angle::beta);
  EXPECT_DOUBLE_EQ(s.flight.maneuver.angle[0].freq_max_hz, 3.0);
}

TEST(Config, LoopPeriodMustBeWholeModelSteps) {
  const auto e = error_of("[loop]\nperiod_s = 0.0105\n");
  EXPECT_EQ(e.key(), "loop.period_s");
  EXPECT_NE(std::string(e.what()).find("whole number of model steps"), std::string::npos) << e.what();
}

TEST(Config, PointTargetAndKeypointsAreExclusive) {
  const auto e = error_of("[target]\npoint_m = [0, 0, 1]\nkeypoints_m = [[0, 0, 1]]\n");
  EXPECT_EQ(e.key(), "target.point_m");
}

}  // namespace
