// papilio motion (docs/motion.md): each figure of the report on a synthetic trace whose answer is known.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../support/regex.hpp"
#include "papilio/app/tools/motion.hpp"

// A namespace of its own: the unity build puts the app tests in one translation unit.
namespace papilio::app::motion_tests {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

/// A trace at `dt` for `duration` s: every row running, speed from `speed(t)`, and one joint per
/// name with its command from `cmd(j, t)`; the position on a still point.
MotionTrace synth(
    const std::vector<std::string>& names, double duration, double dt,
    const std::function<double(std::size_t, double)>& cmd,
    const std::function<double(double)>& speed = [](double) { return 1.0; }) {
  MotionTrace tr;
  tr.path = "synthetic.csv";
  tr.has_state = true;
  for (const auto& n : names) tr.joints.push_back({n, {}, {}});
  const long n = std::lround(duration / dt);
  for (long i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) * dt;
    tr.t.push_back(t);
    tr.speed.push_back(speed(t));
    tr.x.push_back(0.0);
    tr.y.push_back(0.0);
    tr.z.push_back(1.0);
    tr.running.push_back(1);
    for (std::size_t j = 0; j < names.size(); ++j) {
      tr.joints[j].cmd.push_back(cmd(j, t));
      tr.joints[j].fb.push_back(cmd(j, t));
    }
  }
  return tr;
}

/// A flap at f Hz, stroke `stroke` peak to peak about 10°.
double flap(double t, double f, double stroke, double phase_deg = 0.0) {
  return 10.0 + 0.5 * stroke * std::cos(2 * kPi * f * t + phase_deg * kDeg);
}

TEST(Motion, PureSinusoidHasItsFrequencyStrokeAndNoChangeJerkRatioOneNoHesitation) {
  // 2.3 Hz at 100 Hz: the tops fall between samples, so the refinement is what gives the period.
  const double f = 2.3, stroke = 120.0;
  const auto tr = synth({"left_fore_flap"}, 20.0, 0.01, [&](std::size_t, double t) { return flap(t, f, stroke); });
  const auto r = analyse_motion(tr);
  EXPECT_EQ(r.reference, "left_fore_flap");
  EXPECT_NEAR(r.dt_s, 0.01, 1e-12);
  // Tops at k / f for k = 0 .. 46; those at t = 0 and t = 20 s are ends, not reversals: 44 cycles.
  EXPECT_EQ(r.cycles, 44);
  EXPECT_NEAR(r.frequency_hz.p5, f, 2e-4);
  EXPECT_NEAR(r.frequency_hz.p50, f, 2e-4);
  EXPECT_NEAR(r.frequency_hz.p95, f, 2e-4);
  // The samples miss the true extremes by at most (stroke / 2)(1 − cos(π f dt)) = 0.16° each.
  EXPECT_NEAR(r.stroke_deg.p50, stroke, 0.35);
  EXPECT_LE(r.stroke_deg.p95, stroke + 1e-9);
  EXPECT_LT(r.period_change_p95, 1e-3);
  // The third difference of a sinusoid at 100 Hz is within 0.4 % of its derivative.
  EXPECT_NEAR(r.jerk_ratio, 1.0, 0.01);
  EXPECT_NEAR(r.steady_jerk_dps3, 0.5 * stroke * std::pow(2 * kPi * f, 3), 0.01 * r.steady_jerk_dps3);
  EXPECT_EQ(r.hesitations, 0);
  EXPECT_EQ(r.hesitations_per_min, 0.0);
  // Constant speed: the correlation is undefined, never a made-up number.
  EXPECT_TRUE(std::isnan(r.frequency_vs_speed.pearson));
  EXPECT_FALSE(r.laps.has_value());
}

TEST(Motion, ChirpFollowingSpeedCorrelatesPlusOne) {
  // Speed rises from 0.5 to 2.5 m/s over 40 s; the flap's frequency is 1 + speed Hz.
  const double T = 40.0;
  auto speed = [&](double t) { return 0.5 + 2.0 * t / T; };
  // Phase: 2π ∫ (1.5 + 2 t / T) dt.
  auto cmd = [&](std::size_t, double t) { return 60.0 * std::cos(2 * kPi * (1.5 * t + t * t / T)); };
  const auto r = analyse_motion(synth({"flap"}, T, 0.01, cmd, speed));
  EXPECT_GT(r.frequency_vs_speed.pearson, 0.999);
  EXPECT_GT(r.frequency_vs_speed.spearman, 0.999);
  // Percentiles are of cycles, not of time: the 50th of 100 cycles ends at 1.5 t + t² / 40 = 50,
  // t = 23.85 s, where the frequency is 2.69 Hz (not the 2.5 Hz at half the time).
  EXPECT_NEAR(r.frequency_hz.p50, 2.69, 0.03);
  // A rising frequency changes the period every cycle: the figure sees it.
  EXPECT_GT(r.period_change_p50, 0.002);
}

TEST(Motion, StrokeFallingWithSpeedCorrelatesMinusOne) {
  auto speed = [](double t) { return 0.5 + t / 20.0; };
  auto cmd = [&](std::size_t, double t) { return (80.0 - 20.0 * speed(t)) * std::cos(2 * kPi * 2.0 * t); };
  const auto r = analyse_motion(synth({"flap"}, 20.0, 0.01, cmd, speed));
  EXPECT_LT(r.stroke_vs_speed.pearson, -0.99);
  EXPECT_LT(r.stroke_vs_speed.spearman, -0.99);
}

/// A flap whose phase stalls once: its rate ω (1 − b) with b a raised cosine 80 ms wide centred at
/// `at` s, so the wing slows to a stop mid-stroke and goes on the same way.
double stalled_phase(double t, double f, double at) {
  const double w = 0.08;
  const double u = std::clamp((t - (at - w / 2)) / w, 0.0, 1.0);
  const double lost = w * (u - std::sin(2 * kPi * u) / (2 * kPi)) / 2.0;  // ∫ b dt up to t
  return 2 * kPi * f * (t - lost);
}

TEST(Motion, AnInsertedHesitationIsCountedOnceAndMakesNoCycle) {
  const double f = 2.0;
  // Mid-downstroke of the 6th cycle: a quarter period after its top at 2.5 s.
  const double at = 2.5 + 0.25 / f;
  auto cmd = [&](std::size_t, double t) { return 60.0 * std::cos(stalled_phase(t, f, at)); };
  const auto plain = analyse_motion(synth({"flap"}, 10.0, 0.01,
                                          [&](std::size_t, double t) { return 60.0 * std::cos(2 * kPi * f * t); }));
  const auto r = analyse_motion(synth({"flap"}, 10.0, 0.01, cmd));
  EXPECT_EQ(plain.hesitations, 0);
  EXPECT_EQ(r.hesitations, 1);
  EXPECT_EQ(r.joints[0].hesitations, 1);
  EXPECT_NEAR(r.hesitations_per_min, 6.0, 0.01);  // one in the 1001 rows of 10 ms
  // The stall lengthens one cycle; it splits none.
  EXPECT_EQ(r.cycles, plain.cycles);
}

TEST(Motion, AFixedPhaseOffsetBetweenTwoFlapsIsMeasuredWithinATenthOfADegree) {
  const double f = 2.37;
  auto cmd = [&](std::size_t j, double t) {
    switch (j) {
      case 0: return flap(t, f, 130.0);
      case 1: return flap(t, f, 130.0, -7.3);  // lags by 7.3°
      default: return -flap(t, f, 130.0);      // the mirror of the first: exactly in phase
    }
  };
  const auto r = analyse_motion(synth({"left_fore_flap", "left_hind_flap", "right_fore_flap"}, 20.0, 0.01, cmd));
  ASSERT_EQ(r.joints.size(), 3U);
  EXPECT_TRUE(r.joints[0].phase_against.empty());  // the reference
  EXPECT_EQ(r.joints[1].phase_against, "left_fore_flap");
  EXPECT_NEAR(r.joints[1].phase_error_mean_deg, -7.3, 0.1);
  EXPECT_NEAR(r.joints[1].phase_error_max_abs_deg, 7.3, 0.1);
  EXPECT_EQ(r.joints[2].sign, -1.0);
  EXPECT_NEAR(r.joints[2].phase_error_max_abs_deg, 0.0, 0.01);
  EXPECT_NEAR(r.flap_phase_error_max_deg, 7.3, 0.1);
}

TEST(Motion, WithAConfigEachAngleIsComparedWithItsConfiguredOffset) {
  const double f = 2.1;
  MotionConfig cfg;
  cfg.path = "test.toml";
  // The defaults: ζ at −90° of γ, φ at −180°; a right-hand joint mirrored.
  control::JointSpec a, b, c, d;
  a.name = "wing_a";
  a.source = flight::Angle::gamma;
  b.name = "wing_b";
  b.source = flight::Angle::gamma;
  b.sign = -1.0;
  c.name = "twist";
  c.source = flight::Angle::zeta;
  d.name = "tail";
  d.source = flight::Angle::phi;
  cfg.joints = {a, b, c, d};
  auto cmd = [&](std::size_t j, double t) {
    const double th = 2 * kPi * f * t;
    switch (j) {
      case 0: return 70.0 * std::cos(th);
      case 1: return -70.0 * std::cos(th);
      case 2: return 5.0 * std::cos(th - 90.0 * kDeg + 2.0 * kDeg);  // 2° ahead of its offset
      default: return -10.0 + 17.5 * std::cos(th - kPi);
    }
  };
  const auto r = analyse_motion(synth({"wing_a", "wing_b", "twist", "tail"}, 15.0, 0.01, cmd), &cfg);
  EXPECT_EQ(r.reference, "wing_a");  // names without "flap": the config says which is the flap
  EXPECT_NEAR(r.joints[1].phase_error_max_abs_deg, 0.0, 0.01);
  EXPECT_NEAR(r.joints[2].phase_expected_deg, -90.0, 1e-9);
  EXPECT_NEAR(r.joints[2].phase_error_mean_deg, 2.0, 0.1);
  EXPECT_NEAR(r.joints[3].phase_expected_deg, -180.0, 1e-9);  // wrapped into [−180°, 180°)
  EXPECT_NEAR(r.joints[3].phase_error_max_abs_deg, 0.0, 0.05);
  EXPECT_NEAR(r.other_phase_error_max_deg, 2.0, 0.1);
  // Without the config, those names group nothing: no flap, and the error says what to do.
  try {
    analyse_motion(synth({"wing_a", "wing_b", "twist", "tail"}, 15.0, 0.01, cmd));
    ADD_FAILURE() << "no flap joint was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("synthetic.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--config"), std::string::npos) << e.what();
  }
}

TEST(Motion, InTheFlapPhaseA90DegreeJointIsCoupledExactlyThroughAChirpAndAChangingStroke) {
  // What the performer does: one phase θ(t) whose rate swings ±30% inside a cycle, a stroke that
  // grows and shrinks around the flap's mid-stroke (where a joint 90° behind is at its ends), and
  // joints that are functions of θ. In the trace's flap phase the coupled joint's error is nil and
  // a joint 3° off shows 3°; measured in time, the chirp alone moves the coupled one by degrees.
  MotionConfig cfg;
  cfg.path = "test.toml";
  control::JointSpec a, b, c;
  a.name = "flap";
  a.source = flight::Angle::gamma;
  b.name = "feather";
  b.source = flight::Angle::zeta;  // −90° of γ by default
  c.name = "feather_off";
  c.source = flight::Angle::zeta;
  cfg.joints = {a, b, c};
  auto theta = [](double t) { return 2 * kPi * 1.2 * t + 0.3 * std::sin(2 * kPi * 0.5 * t); };
  auto level = [](double t) { return 1.0 + 0.3 * std::sin(2 * kPi * 0.13 * t); };
  auto cmd = [&](std::size_t j, double t) {
    const double th = theta(t), l = level(t);
    switch (j) {
      case 0: return 5.0 + 60.0 * l * std::cos(th);
      case 1: return -3.0 + 8.0 * l * std::cos(th - 90.0 * kDeg);
      default: return -3.0 + 8.0 * l * std::cos(th - 90.0 * kDeg + 3.0 * kDeg);
    }
  };
  MotionTrace tr = synth({"flap", "feather", "feather_off"}, 30.0, 0.01, cmd);
  const MotionReport in_time = analyse_motion(tr, &cfg);
  for (const double t : tr.t) tr.flap_phase.push_back(theta(t));
  const MotionReport in_phase = analyse_motion(tr, &cfg);
  EXPECT_FALSE(in_time.phase_in_flap_phase);
  EXPECT_TRUE(in_phase.phase_in_flap_phase);
  ASSERT_EQ(in_phase.joints.size(), 3U);
  EXPECT_LT(in_phase.joints[1].phase_error_max_abs_deg, 0.1);
  EXPECT_NEAR(in_phase.joints[2].phase_error_mean_deg, 3.0, 0.1);
  EXPECT_NEAR(in_phase.joints[2].phase_error_max_abs_deg, 3.0, 0.1);
  EXPECT_GT(in_time.joints[1].phase_error_max_abs_deg, 1.0) << "the chirp is in the test";
}

TEST(Motion, AGlidesStrokesAndTheSecondAfterItAreLeftOutOfTheStrokeFigures) {
  // A flap at 1 Hz, held still from 10 s to 12 s: without the gliding column its halt is a long
  // cycle and a hesitation; with it, the glide's rows and 1 s after are left out.
  auto cmd = [](std::size_t, double t) {
    if (t < 10.0) return flap(t, 1.0, 100.0);
    if (t < 12.0) return flap(10.0, 1.0, 100.0);
    return flap(t - 2.0, 1.0, 100.0);
  };
  MotionTrace tr = synth({"left_fore_flap"}, 30.0, 0.01, cmd);
  const MotionReport without = analyse_motion(tr);
  for (const double t : tr.t) tr.gliding.push_back(t >= 10.0 && t < 12.0 ? 1 : 0);
  const MotionReport with = analyse_motion(tr);
  EXPECT_EQ(without.glides, -1);
  EXPECT_EQ(with.glides, 1);
  EXPECT_NEAR(with.glide_s, 2.0, 0.02);
  EXPECT_GT(without.period_change_max, 1.0) << "the glide's long cycle, counted";
  EXPECT_LT(with.period_change_max, 0.01);
  EXPECT_NEAR(with.frequency_hz.p5, 1.0, 0.01);
  EXPECT_NEAR(with.frequency_hz.p95, 1.0, 0.01);
  EXPECT_EQ(with.hesitations, 0);
  // The strokes before 10 s and after 13 s: about 9 + 16 whole cycles.
  EXPECT_GE(with.cycles, 23);
  EXPECT_LE(with.cycles, 26);
  EXPECT_NE(motion_table(with).find("glides      1 while running"), std::string::npos) << motion_table(with);
}

TEST(Motion, GuardClipsAreCountedWhileRunningAndInAll) {
  MotionTrace tr = synth({"left_fore_flap"}, 10.0, 0.01, [](std::size_t, double t) { return flap(t, 1.0, 100.0); });
  for (std::size_t i = 0; i < tr.t.size(); ++i) {
    tr.running[i] = tr.t[i] >= 1.0 ? 1 : 0;  // homing for the first second
    // Two clips while homing (rows 10 and 20), three while running (rows 400, 401, 700).
    const long before = (i >= 10) + (i >= 20) + (i >= 400) + (i >= 401) + (i >= 700);
    tr.guard_clips.push_back(static_cast<double>(before));
  }
  const MotionReport r = analyse_motion(tr);
  EXPECT_EQ(r.guard_clips_running, 3);
  EXPECT_EQ(r.guard_clips_total, 5);
  EXPECT_NE(motion_table(r).find("3 clips while running, 5 in all"), std::string::npos) << motion_table(r);
  tr.guard_clips.clear();
  EXPECT_EQ(analyse_motion(tr).guard_clips_total, -1);
}

TEST(Motion, LapsOfKnownDeviation) {
  // A 5 s lap round a circle of radius 1 m through three keypoints; every other lap rises in its
  // middle by h sin²(π u), u the share of the lap: the rms distance between neighbours is
  // h √(3/8) (to the arc length's small change).
  const double P = 5.0, h = 0.2, dt = 0.01;
  MotionTrace tr = synth({"flap"}, 31.0, dt, [](std::size_t, double t) { return 50.0 * std::cos(2 * kPi * 2 * t); });
  for (std::size_t i = 0; i < tr.t.size(); ++i) {
    const double t = tr.t[i];
    const double phase = t / P - std::floor(t / P);  // 0 at keypoint 0... which is reached at 1/3
    const int kp = static_cast<int>(std::floor(3.0 * phase));
    tr.keypoint.push_back(kp);
    // Laps start when keypoint 0 is reached (phase 1/3); u from there.
    const double since = t - P / 3.0;
    const double lap = std::floor(since / P);
    const double u = since / P - lap;
    tr.x[i] = std::cos(2 * kPi * phase);
    tr.y[i] = std::sin(2 * kPi * phase);
    tr.z[i] = 1.0 + (static_cast<long>(lap) % 2 != 0 ? h * std::pow(std::sin(kPi * u), 2) : 0.0);
  }
  const auto r = analyse_motion(tr);
  ASSERT_TRUE(r.laps.has_value());
  EXPECT_EQ(r.laps->keypoints, 3);
  EXPECT_EQ(r.laps->laps, 5);  // reached at 5/3, 20/3, ... 80/3 s: six arrivals, five laps
  EXPECT_EQ(r.laps->laps_every_keypoint, 5);
  EXPECT_NEAR(r.laps->time_mean_s, P, dt);
  EXPECT_LT(r.laps->time_sd_s, dt);
  EXPECT_NEAR(r.laps->deviation_p50_m, h * std::sqrt(3.0 / 8.0), 0.02 * h);
  EXPECT_NEAR(r.laps->deviation_min_m, h * std::sqrt(3.0 / 8.0), 0.02 * h);
}

TEST(Motion, OnlyRunningRowsCount) {
  // Homing for the first 3 s at a different frequency: its cycles are not the sculpture's.
  auto cmd = [](std::size_t, double t) { return 50.0 * std::cos(2 * kPi * (t < 3.0 ? 4.0 : 2.0) * t); };
  MotionTrace tr = synth({"flap"}, 13.0, 0.01, cmd);
  for (std::size_t i = 0; i < tr.t.size(); ++i) tr.running[i] = tr.t[i] >= 3.0;
  const auto r = analyse_motion(tr);
  EXPECT_NEAR(r.frequency_hz.p5, 2.0, 1e-3);
  EXPECT_NEAR(r.running_s, 10.01, 0.02);
}

TEST(Motion, TooFewCyclesSaysSoAndHowToFix) {
  const auto tr = synth({"flap"}, 1.0, 0.01, [](std::size_t, double t) { return 50.0 * std::cos(2 * kPi * t); });
  try {
    analyse_motion(tr);
    ADD_FAILURE() << "a trace without cycles was measured";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("synthetic.csv"), std::string::npos) << m;
    EXPECT_NE(m.find("cycle"), std::string::npos) << m;
    EXPECT_NE(m.find("Fix:"), std::string::npos) << m;
  }
}

const std::string kHeader =
    "t_s,speed_mps,pos_x_m,pos_y_m,pos_z_m,left_fore_flap_cmd_deg,left_fore_flap_fb_deg,state\n";

std::string csv_rows(int n) {
  std::ostringstream out;
  out << kHeader;
  for (int i = 0; i < n; ++i) {
    const double t = 0.01 * i;
    out << t << ",1,0,0,1," << 50.0 * std::cos(2 * kPi * 2.0 * t) << ",," << (i < 10 ? "homing" : "running") << "\n";
  }
  return out.str();
}

TEST(MotionRead, ReadsByNameWithEmptyFeedbackAndTheState) {
  std::istringstream in(csv_rows(600));
  const auto tr = read_motion_trace(in, "t.csv");
  ASSERT_EQ(tr.joints.size(), 1U);
  EXPECT_EQ(tr.joints[0].name, "left_fore_flap");
  EXPECT_TRUE(std::isnan(tr.joints[0].fb[0]));
  EXPECT_FALSE(tr.running[0]);
  EXPECT_TRUE(tr.running[10]);
  EXPECT_TRUE(tr.keypoint.empty());
  const auto r = analyse_motion(tr);
  EXPECT_NEAR(r.frequency_hz.p50, 2.0, 1e-3);
  // The JSON has every figure, and NaN (no laps, constant speed) as null, never "nan".
  const std::string j = motion_json(r);
  for (const char* key : {"\"frequency_hz\"", "\"stroke_deg\"", "\"frequency_vs_speed\"", "\"period_change\"",
                          "\"jerk\"", "\"hesitations\"", "\"laps\": null", "\"phase_error_max_deg\"", "\"joints\""})
    EXPECT_NE(j.find(key), std::string::npos) << key << " in " << j;
  EXPECT_EQ(j.find("nan"), std::string::npos) << j;
  EXPECT_NE(motion_table(r).find("frequency   p5 / p50 / p95  2.00 / 2.00 / 2.00 Hz"), std::string::npos)
      << motion_table(r);
}

void expect_read_error(const std::string& csv, const std::vector<std::string>& parts) {
  std::istringstream in(csv);
  try {
    read_motion_trace(in, "bad.csv");
    ADD_FAILURE() << "accepted: " << csv.substr(0, 200);
  } catch (const std::runtime_error& e) {
    for (const auto& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

TEST(MotionRead, BadTracesAreRefusedNamingFileLineAndColumn) {
  expect_read_error("", {"bad.csv", "empty"});
  expect_read_error("t_s,speed_mps,pos_x_m,pos_y_m\n", {"bad.csv", "'pos_z_m'", "Fix:"});
  expect_read_error("t_s,speed_mps,pos_x_m,pos_y_m,pos_z_m\n0,1,0,0,1\n", {"bad.csv", "_cmd_deg"});
  std::string nan = csv_rows(50);
  nan.replace(nan.find("\n0.1,1,") + 5, 1, "nan");
  expect_read_error(nan, {"bad.csv:12:", "non-finite", "'speed_mps'"});
  expect_read_error(fmt::format("{}{}", kHeader, "0,1,0,0,1,5,,running\n0,1,0,0,1,5,,running\n"),
                    {"bad.csv:3:", "does not rise"});
  expect_read_error(fmt::format("{}{}", kHeader, "0,1,0,0\n"), {"bad.csv:2:", "4 fields", "'pos_z_m'"});
}

TEST(MotionNames, JointsAreGroupedByTheirNames) {
  EXPECT_EQ(angle_by_name("left_fore_flap"), flight::Angle::gamma);
  EXPECT_EQ(angle_by_name("Right_Feather"), flight::Angle::zeta);
  EXPECT_EQ(angle_by_name("left_sweep"), flight::Angle::psi);
  EXPECT_EQ(angle_by_name("thorax_pitch"), flight::Angle::beta);
  EXPECT_EQ(angle_by_name("abdomen"), flight::Angle::phi);
  EXPECT_FALSE(angle_by_name("antenna").has_value());
}

}  // namespace
}  // namespace papilio::app::motion_tests
