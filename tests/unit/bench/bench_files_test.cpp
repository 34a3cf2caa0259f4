// The bench's files: the calibration it writes reads back the same, marks land on the right field
// (min and max are the joint's ends, swapped on a reversed joint), and the bench state is a hint
// that a corrupt file cannot turn into a refusal.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../../support/process.hpp"
#include "bench_support.hpp"
#include "papilio/app/bench/files.hpp"
#include "papilio/app/config/settings.hpp"

namespace {

namespace fs = std::filesystem;
using papilio::app::Mark;
using papilio::app::mark_calibration;
using papilio::testing::read_file;

TEST(BenchFiles, TheCalibrationWrittenReadsBackTheSame) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  auto cal = s.calibration;
  cal[2].min_us = 733.3;
  cal[2].reversed = false;
  papilio::app::save_calibration(s, cal);
  const auto back = papilio::app::load_calibration(s.calibration_file, s.joints);
  ASSERT_EQ(back.size(), cal.size());
  for (std::size_t j = 0; j < cal.size(); ++j) {
    EXPECT_NEAR(back[j].min_us, cal[j].min_us, 1e-9) << s.joints[j].name;
    EXPECT_NEAR(back[j].center_us, cal[j].center_us, 1e-9) << s.joints[j].name;
    EXPECT_NEAR(back[j].max_us, cal[j].max_us, 1e-9) << s.joints[j].name;
    EXPECT_EQ(back[j].reversed, cal[j].reversed) << s.joints[j].name;
  }
  EXPECT_EQ(read_file(s.calibration_file + ".bak"),
            read_file(std::string(PAPILIO_SOURCE_DIR) + "/config/sim.calibration.toml"));
}

TEST(BenchFiles, NominalJointsAreLeftOutAndStayNominal) {
  papilio::testing::SimSculpture sim;
  auto s = sim.settings();
  auto cal = s.calibration;
  cal[0] = papilio::control::nominal_calibration(s.joints[0]);
  const std::string text = papilio::app::format_calibration(s, cal);
  EXPECT_EQ(text.find("[joint.thorax_pitch]"), std::string::npos);
  EXPECT_NE(text.find("[joint.abdomen]"), std::string::npos);
  papilio::app::save_calibration(s, cal);
  EXPECT_TRUE(papilio::app::load_calibration(s.calibration_file, s.joints)[0].nominal);
}

TEST(BenchFiles, MarksGoToTheJointsEndsAndSwapOnAReversedJoint) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  const auto& flap = s.joints[1];  // left_fore_flap: not reversed, -70..90°
  papilio::control::Calibration c = s.calibration[1];
  std::string error;
  ASSERT_TRUE(mark_calibration(c, flap, Mark::min, 730.04, error)) << error;
  EXPECT_DOUBLE_EQ(c.min_us, 730.0) << "rounded to 0.1 µs";
  ASSERT_TRUE(mark_calibration(c, flap, Mark::max, 2480.0, error)) << error;
  EXPECT_DOUBLE_EQ(c.max_us, 2480.0);
  ASSERT_TRUE(mark_calibration(c, flap, Mark::center, 1510.0, error)) << error;
  EXPECT_DOUBLE_EQ(c.center_us, 1510.0);
  // On a reversed joint min_deg meets the highest pulse: marking min sets max_us.
  papilio::control::Calibration r = s.calibration[2];  // right_fore_flap, reversed
  ASSERT_TRUE(r.reversed);
  ASSERT_TRUE(mark_calibration(r, s.joints[2], Mark::min, 2450.0, error)) << error;
  EXPECT_DOUBLE_EQ(r.max_us, 2450.0);
  EXPECT_DOUBLE_EQ(r.min_us, s.calibration[2].min_us);
  EXPECT_FALSE(r.nominal);
}

TEST(BenchFiles, AMarkOutOfOrderIsRefusedWithTheFix) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  papilio::control::Calibration c = s.calibration[1];
  const papilio::control::Calibration before = c;
  std::string error;
  // The pulse at min_deg above the centre: the servo runs the other way round.
  EXPECT_FALSE(mark_calibration(c, s.joints[1], Mark::min, 1800.0, error));
  EXPECT_NE(error.find("reverse"), std::string::npos) << error;
  EXPECT_DOUBLE_EQ(c.min_us, before.min_us) << "a refused mark changes nothing";
  EXPECT_FALSE(mark_calibration(c, s.joints[1], Mark::center, 2600.0, error));
  EXPECT_NE(error.find("center first"), std::string::npos) << error;
}

TEST(BenchFiles, TheBenchStateRoundTripsAndACorruptOneIsIgnoredWithAWarning) {
  papilio::testing::SimSculpture sim;
  const auto s = sim.settings();
  const std::string path = papilio::app::bench_state_path(s);
  EXPECT_EQ(fs::path(path).filename(), "sim.bench-state.toml");
  papilio::app::BenchState st;
  st.pulse_us.assign(s.joints.size(), std::nullopt);
  st.pulse_us[3] = 1612.25;
  papilio::app::save_bench_state(path, s.joints, st);
  std::string warning;
  auto back = papilio::app::load_bench_state(path, s.joints, warning);
  EXPECT_TRUE(warning.empty()) << warning;
  ASSERT_TRUE(back.pulse_us[3]);
  EXPECT_DOUBLE_EQ(*back.pulse_us[3], 1612.25);
  EXPECT_FALSE(back.pulse_us[0]);
  std::ofstream(path) << "format = 1\n[joint.left_hind_flap\npulse_us = 1600\n";
  back = papilio::app::load_bench_state(path, s.joints, warning);
  EXPECT_NE(warning.find(path + ":2"), std::string::npos) << warning;
  EXPECT_FALSE(back.pulse_us[3]);
}

}  // namespace
