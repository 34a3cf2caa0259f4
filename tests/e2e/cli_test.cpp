// The papilio command as a user runs it: exit codes, errors, trace contract, determinism.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "../support/paths.hpp"
#include "../support/process.hpp"
#include "../support/regex.hpp"
#include "../support/slow_builds.hpp"
#include "papilio/app/config/settings.hpp"

namespace {

using papilio::testing::ProcessResult;
using papilio::testing::read_file;
using papilio::testing::run_process;
using papilio::testing::TempDir;

using papilio::testing::kBin;
using papilio::testing::kSim;

ProcessResult papilio(const std::vector<std::string>& args, const TempDir& dir) {
  std::vector<std::string> full{kBin};
  full.insert(full.end(), args.begin(), args.end());
  return run_process(full, dir.path());
}

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

void write(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST(Cli, VersionAndHelpExitZero) {
  TempDir dir;
  const auto v = papilio({"--version"}, dir);
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_NE(v.out.find("papilio 0."), std::string::npos) << v.out;
  for (const char* sub : {"run", "check", "plot", "motion"}) {
    const auto h = papilio({sub, "--help"}, dir);
    EXPECT_EQ(h.exit_code, 0) << sub;
    EXPECT_NE(h.out.find("Usage"), std::string::npos) << sub << ": " << h.out;
  }
}

TEST(Cli, UsageErrorsExitTwo) {
  TempDir dir;
  EXPECT_EQ(papilio({}, dir).exit_code, 2);
  EXPECT_EQ(papilio({"fly"}, dir).exit_code, 2);
  EXPECT_EQ(papilio({"run", "--no-such-flag"}, dir).exit_code, 2);
  const auto r = papilio({"run", "--speed", "1.5", "--config", kSim}, dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("speed"), std::string::npos) << r.err;
}

TEST(Cli, BadConfigNamesFileLineKeyAndFixAndExitsTwo) {
  TempDir dir;
  const auto cfg = dir / "bad.toml";
  write(cfg, "[flight]\nspecies = \"monarch\"\natraction_force_n = 0.03\n");
  const auto r = papilio({"run", "--config", cfg.string(), "--duration", "1"}, dir);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  // The whole line, undecorated, on stderr and nowhere else: spdlog's default logger (a timestamp,
  // "[error]", stdout) would mean main.cpp logged past init_logging's.
  EXPECT_EQ(r.err.rfind("papilio: config error: " + cfg.string() + ":3: ", 0), 0u) << r.err;
  EXPECT_EQ(r.out.find("config error"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("atraction_force_n"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("did you mean \"attraction_force_n\""), std::string::npos) << r.err;
  const auto c = papilio({"check", "--config", cfg.string()}, dir);
  EXPECT_EQ(c.exit_code, 2);
  EXPECT_NE(c.err.find(":3"), std::string::npos) << c.err;

  write(cfg, "[flight]\n\nattraction_force_n = -1\n");
  const auto range = papilio({"check", "--config", cfg.string()}, dir);
  EXPECT_EQ(range.exit_code, 2);
  EXPECT_NE(range.err.find(cfg.string() + ":3"), std::string::npos) << range.err;
  EXPECT_NE(range.err.find("[flight] attraction_force_n"), std::string::npos) << range.err;
  EXPECT_NE(range.err.find("from 0 to 10 N"), std::string::npos) << range.err;
}

TEST(Cli, CheckAcceptsTheDefaultConfig) {
  TempDir dir;
  const auto r = papilio({"check", "--config", kSim}, dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("monarch"), std::string::npos);
  EXPECT_NE(r.out.find("2096 triangles"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("6 keypoints"), std::string::npos) << r.out;
}

TEST(Cli, UnwritableTraceIsARuntimeFailure) {
  TempDir dir;
  const auto r =
      papilio({"run", "--config", kSim, "--fast", "--duration", "1", "--trace", "/nonexistent-folder/t.csv"}, dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent-folder/t.csv"), std::string::npos) << r.err;
}

TEST(Cli, TraceHeaderMatchesTheContract) {
  TempDir dir;
  const auto trace = dir / "t.csv";
  const auto r = papilio({"run", "--config", kSim, "--fast", "--duration", "3", "--trace", trace.string()}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = read_file(trace);
  const std::string header = first_line(text);
  // docs/contracts.md, "Trace CSV": these come first, in this order ...
  const std::string contract =
      "t_s,target_x_m,target_y_m,target_z_m,pos_x_m,pos_y_m,pos_z_m,vel_x_mps,vel_y_mps,vel_z_mps,"
      "speed_mps,beta_deg,gamma_deg,zeta_deg,psi_deg,phi_deg";
  EXPECT_EQ(header.substr(0, contract.size()), contract);
  // ... then <joint>_cmd_deg and <joint>_fb_deg per joint in config order, then the limiter's scales.
  const std::string joints = ",thorax_pitch_cmd_deg,thorax_pitch_fb_deg,left_fore_flap_cmd_deg,left_fore_flap_fb_deg,";
  EXPECT_EQ(header.substr(contract.size(), joints.size()), joints);
  const auto abdomen = header.find(",abdomen_cmd_deg,abdomen_fb_deg,limit_amp_scale,limit_tempo_scale");
  EXPECT_NE(abdomen, std::string::npos) << header;
  // ... then keypoint, heading_deg, flap_hz, flap_pp_deg, state, flap_phase_deg, guard_clips, gliding.
  EXPECT_TRUE(header.ends_with(",keypoint,heading_deg,flap_hz,flap_pp_deg,state,flap_phase_deg,guard_clips,gliding"))
      << header;
  const auto columns = std::count(header.begin(), header.end(), ',') + 1;
  EXPECT_EQ(columns, 16 + 2 * 10 + 2 + 8);
  // One row per 10 ms tick, every row complete, through homing, running and the stop.
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  int rows = 0, running = 0;
  double last_t = -0.01;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ',') + 1, columns) << line;
    const double t = std::stod(line.substr(0, line.find(',')));
    EXPECT_NEAR(t - last_t, 0.01, 1e-9) << line;
    last_t = t;
    running += line.find(",running,") != std::string::npos;
  }
  EXPECT_GT(rows, 300);
  EXPECT_GT(running, 50);
}

TEST(Cli, SameSeedGivesByteIdenticalTracesAndAnotherSeedDoesNot) {
  TempDir dir;
  const auto a = dir / "a.csv", b = dir / "b.csv", c = dir / "c.csv";
  // 20 s of flight natively, 5 s under qemu or the sanitizers; a trace holds about 34 kB a second.
  const std::string seconds = std::to_string(papilio::testing::slow_build_share(20, 4));
  ASSERT_EQ(
      papilio({"run", "--config", kSim, "--fast", "-q", "--duration", seconds, "--trace", a.string()}, dir).exit_code,
      0);
  ASSERT_EQ(
      papilio({"run", "--config", kSim, "--fast", "-q", "--duration", seconds, "--trace", b.string()}, dir).exit_code,
      0);
  ASSERT_EQ(papilio({"run", "--config", kSim, "--fast", "-q", "--duration", seconds, "--seed", "7", "--trace",
                     c.string()},
                    dir)
                .exit_code,
            0);
  const std::string ta = read_file(a), tb = read_file(b), tc = read_file(c);
  EXPECT_GT(ta.size(), 100000u);
  EXPECT_TRUE(ta == tb) << "two runs with the same seed differ";
  EXPECT_FALSE(ta == tc) << "a different seed gave the same flight";
}

TEST(Cli, RealTimeRunMatchesLockstepRun) {
  TempDir dir;
  const auto fast = dir / "fast.csv", slow = dir / "slow.csv";
  ASSERT_EQ(
      papilio({"run", "--config", kSim, "--fast", "-q", "--duration", "1", "--trace", fast.string()}, dir).exit_code,
      0);
  ASSERT_EQ(papilio({"run", "--config", kSim, "-q", "--duration", "1", "--trace", slow.string()}, dir).exit_code, 0);
  EXPECT_TRUE(read_file(fast) == read_file(slow)) << "pacing changed the trace";
}

TEST(Cli, ManualSpeedAndTempoDriveTheFlapping) {
  TempDir dir;
  const auto trace = dir / "m.csv";
  const auto r = papilio({"run", "--config", kSim, "--fast", "-q", "--duration", "10", "--speed", "1", "--tempo", "0.5",
                          "--trace", trace.string()},
                         dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The last row's flap_hz column: 11 Hz · σ(1) · 0.5.
  const std::string text = read_file(trace);
  const std::string last = text.substr(text.rfind('\n', text.size() - 2) + 1);
  std::vector<std::string> cells;
  std::stringstream ss(last);
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
  const std::string header = first_line(text);
  std::vector<std::string> names;
  std::stringstream hs(header);
  for (std::string cell; std::getline(hs, cell, ',');) names.push_back(cell);
  const auto col = std::find(names.begin(), names.end(), "flap_hz") - names.begin();
  ASSERT_LT(static_cast<std::size_t>(col), cells.size());
  EXPECT_NEAR(std::stod(cells[col]), 11.0 * 0.5 / (1.0 + std::exp(-8.0)), 0.01);
}

TEST(Cli, SigintStopsCleanlyWithASummary) {
  TempDir dir;
  const auto r = run_process({kBin, "run", "--config", kSim, "-q"}, dir.path(), 1500, SIGINT);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ended parked (stop requested)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("summary:"), std::string::npos);
}

// SIGHUP (the terminal went away) is a stop like SIGINT: park, summary, exit 0. It killed the run
// with 129 and no park.
TEST(Cli, SighupStopsCleanlyWithASummary) {
  TempDir dir;
  const auto r = run_process({kBin, "run", "--config", kSim, "-q"}, dir.path(), 1500, SIGHUP);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ended parked (stop requested)"), std::string::npos) << r.out;
}

// `papilio run | head -c 100`: the reader goes away after the banner (lockstep, so an emulated
// build cannot overrun). The run died of SIGPIPE (141)
// with no park and an empty trace; now the failed write of a status line stops it cleanly.
TEST(Cli, AClosedStdoutEndsTheRunParkedWithItsTraceWhole) {
  TempDir dir;
  const auto trace = dir / "t.csv";
  const std::string cmd = papilio::testing::emulator_prefix() + kBin + " run --config " + kSim +
                          " --fast --duration 8 --trace " + trace.string() +
                          " | head -c 100 >/dev/null; echo ${PIPESTATUS[0]} > " + (dir / "code").string();
  const auto r = run_process({"/bin/bash", "-c", cmd}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(first_line(read_file(dir / "code")), "0") << r.err;
  EXPECT_NE(r.err.find("standard output was closed"), std::string::npos) << r.err;
  const std::string text = read_file(trace);
  ASSERT_FALSE(text.empty());
  ASSERT_EQ(text.back(), '\n') << "the last row is whole";
  const std::string last = text.substr(text.rfind('\n', text.size() - 2) + 1);
  EXPECT_NE(last.find("parked"), std::string::npos) << last;
}

TEST(Cli, RunWritesTraceAndPlot) {
  TempDir dir;
  const auto svg = dir / "f.svg";
  const auto r = papilio({"run", "--config", kSim, "--fast", "--duration", "5", "--plot", svg.string()}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "f.csv"));
  const std::string text = read_file(svg);
  EXPECT_NE(text.find("<svg"), std::string::npos);
  EXPECT_NE(text.find("</svg>"), std::string::npos);
  const auto p = papilio({"plot", (dir / "f.csv").string(), "--out", (dir / "g.svg").string()}, dir);
  EXPECT_EQ(p.exit_code, 0) << p.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "g.svg"));
  write(dir / "junk.csv", "not,a,trace\n1,2,3\n");
  const auto bad = papilio({"plot", (dir / "junk.csv").string(), "--out", (dir / "h.svg").string()}, dir);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("junk.csv"), std::string::npos) << bad.err;
}

// papilio motion on a run's own trace (docs/motion.md): every figure is there, and sane for the
// default sculpture; a trace it cannot measure is refused naming the file, exit 1.
TEST(Cli, MotionReportsWhatARunsServosPerformed) {
  TempDir dir;
  const auto trace = (dir / "m.csv").string();
  const auto r = papilio({"run", "--config", kSim, "--fast", "--duration", "30", "-q", "--trace", trace}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = papilio({"motion", trace, "--config", kSim, "--json"}, dir);
  ASSERT_EQ(j.exit_code, 0) << j.err;
  for (const char* key :
       {"\"cycles\"", "\"frequency_hz\"", "\"stroke_deg\"", "\"frequency_vs_speed\"", "\"period_change\"", "\"jerk\"",
        "\"hesitations\"", "\"laps\"", "\"deviation_m\"", "\"phase_error_max_deg\"", "\"limiter\""})
    EXPECT_NE(j.out.find(key), std::string::npos) << key << " in " << j.out;
  auto number = [&](const std::string& pattern) {
    std::smatch m;
    const std::regex re(pattern);
    if (!std::regex_search(j.out, m, re)) {
      ADD_FAILURE() << pattern << " not in " << j.out;
      return std::nan("");
    }
    return std::stod(m[1].str());
  };
  // Thirty seconds of flapping at the servos' pace (about 1–3 Hz): tens of cycles, a stroke of tens
  // of degrees, four laps or so of the 6.5 s path.
  EXPECT_GE(number("\"cycles\": ([0-9]+)"), 15);
  const double f50 = number("\"frequency_hz\": \\{\"p5\": [^,]+, \"p50\": ([0-9.e+-]+)");
  EXPECT_GT(f50, 0.2);
  EXPECT_LT(f50, 12.0);  // never above the model's own
  const double s50 = number("\"stroke_deg\": \\{\"p5\": [^,]+, \"p50\": ([0-9.e+-]+)");
  EXPECT_GT(s50, 10.0);
  EXPECT_LE(s50, 160.0);  // the flap's range
  EXPECT_GE(number("\"laps\": \\{\"keypoints\": 6, \"count\": ([0-9]+)"), 2);
  // The four flaps share one accumulator: exactly coupled on the commands.
  EXPECT_LT(number("\"flaps\": ([0-9.e+-]+)"), 0.01);
  const auto table = papilio({"motion", trace}, dir);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("cycles of left_fore_flap"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("joints grouped by joint names"), std::string::npos) << table.out;
  write(dir / "junk.csv", "t_s,speed_mps,pos_x_m,pos_y_m,pos_z_m,flap_cmd_deg\n0,1,0,0,1,5\n");
  const auto bad = papilio({"motion", (dir / "junk.csv").string()}, dir);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("junk.csv"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("Fix:"), std::string::npos) << bad.err;
}

// The example installation as a user flies it, on 1, 2 and 4 flock threads: the same seed gives
// byte-identical traces (a row per butterfly a tick, 24 a tick), and the summary gives the flock and
// the skew between its six buses.
TEST(Cli, TheFlock24InstallationFliesAndItsTracesAreTheSameOnOneTwoAndFourThreads) {
  TempDir dir;
  std::string config = read_file(std::string(PAPILIO_SOURCE_DIR) + "/config/flock-24.toml");
  const std::string two = "worker_threads = 2";
  ASSERT_NE(config.find(two), std::string::npos);
  std::vector<std::string> traces;
  for (const int threads : {1, 2, 4}) {
    std::string c = config;
    c.replace(c.find(two), two.size(), fmt::format("worker_threads = {}", threads));
    const auto cfg = dir / fmt::format("flock-{}.toml", threads);
    write(cfg, c);
    const auto trace = (dir / fmt::format("f{}.csv", threads)).string();
    // Past homing (about a second) into the flight; under qemu-user and the sanitizers less of it.
    const auto r =
        papilio({"run", "--config", cfg.string(), "--fast", "--duration",
                 papilio::testing::kEmulated || papilio::testing::kSanitized ? "1.6" : "3", "--trace", trace},
                dir);
    ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
    EXPECT_NE(r.out.find(fmt::format("a flock of 24 butterflies on {} thread", threads)), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("  flock      24 butterflies"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("  bus skew   p50"), std::string::npos) << r.out;
    traces.push_back(read_file(trace));
  }
  EXPECT_TRUE(traces[0] == traces[1]) << "2 threads fly another trace than 1";
  EXPECT_TRUE(traces[0] == traces[2]) << "4 threads fly another trace than 1";
  // A row per butterfly a tick, the butterfly named in its column.
  std::istringstream rows(traces[0]);
  std::string header, first, second;
  std::getline(rows, header);
  std::getline(rows, first);
  std::getline(rows, second);
  EXPECT_NE(header.find(",left_flap_cmd_deg,left_flap_fb_deg,"), std::string::npos) << header;
  EXPECT_EQ(header.substr(header.rfind(',') + 1), "butterfly");
  EXPECT_EQ(first.substr(first.rfind(',') + 1), "b01");
  EXPECT_EQ(second.substr(second.rfind(',') + 1), "b02");
  EXPECT_EQ(first.substr(0, first.find(',')), second.substr(0, second.find(','))) << "one tick's rows share t_s";
  const auto lines = std::count(traces[0].begin(), traces[0].end(), '\n') - 1;
  EXPECT_EQ(lines % 24, 0) << "24 rows a tick";
}

// A flock end to end (docs/motion.md, "A flock"): three butterflies of config/flock-24.toml's room,
// the second with its two flaps only. The run's own summary measures the flock; papilio motion
// gives a line per butterfly, or one butterfly's whole report; the plot draws each in its colour.
TEST(Cli, AFlocksTraceIsMeasuredPerButterflyAndDrawnOneColourEach) {
  TempDir dir;
  // The room of flock-24.toml (its [flight], [target], [flock], ...) up to its buses, with one bus.
  const std::string room = read_file(std::string(PAPILIO_SOURCE_DIR) + "/config/flock-24.toml");
  std::string config = room.substr(0, room.find("[[bus]]"));
  config.erase(0, config.find("\n[flight]") + 1);  // its calibration file is flock-24's
  config += "[[bus]]\nname = \"board1\"\ntype = \"sim\"\nchannels = 16\n";
  int channel = 0;
  for (int b = 1; b <= 3; ++b) {
    config += fmt::format("\n[[butterfly]]\nname = \"b0{}\"\nstart_along_m = {:.1f}\n", b, 2.6 * (b - 1));
    for (const char* j : {"left_flap", "right_flap", "thorax"}) {
      if (b == 2 && std::string_view(j) == "thorax") continue;
      const std::string_view jv(j);
      config += fmt::format("\n[[joint]]\nbutterfly = \"b0{}\"\nname = \"{}\"\nangle = \"{}\"\nside = \"{}\"\nbus = "
                            "\"board1\"\nchannel = {}\nmin_deg = -90\nmax_deg = 90\n",
                            b, j, jv == "thorax" ? "beta" : "gamma",
                            jv == "thorax" ? "center" : (jv == "left_flap" ? "left" : "right"), channel++);
    }
  }
  const auto cfg = dir / "flock-3.toml";
  write(cfg, config);
  const auto trace = (dir / "f.csv").string();
  const auto r = papilio({"run", "--config", cfg.string(), "--fast", "--duration", "15", "--trace", trace, "--plot",
                          (dir / "f.svg").string()},
                         dir);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("  motion     flap "), std::string::npos) << r.out;  // measured, not "n/a: ..."

  const auto table = papilio({"motion", trace, "--config", cfg.string()}, dir);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("a flock of 3 butterflies"), std::string::npos) << table.out;
  for (const char* row : {"\n  b01 ", "\n  b02 ", "\n  b03 ", "\n  worst ", "\n  flock "})
    EXPECT_NE(table.out.find(row), std::string::npos) << row << " in\n" << table.out;
  EXPECT_EQ(table.out.find("n/a:"), std::string::npos) << "every butterfly measured:\n" << table.out;

  const auto one = papilio({"motion", trace, "--butterfly", "b02"}, dir);
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_NE(one.out.find(", butterfly b02, "), std::string::npos) << one.out;
  EXPECT_NE(one.out.find("cycles of left_flap"), std::string::npos) << one.out;
  EXPECT_NE(one.out.find("    right_flap "), std::string::npos) << one.out;
  EXPECT_EQ(one.out.find("    thorax "), std::string::npos) << "b02 has no thorax:\n" << one.out;
  const auto nobody = papilio({"motion", trace, "--butterfly", "b09"}, dir);
  EXPECT_EQ(nobody.exit_code, 1);
  EXPECT_NE(nobody.err.find("no butterfly 'b09': its flock is b01, b02, b03 (3 butterflies). Fix:"), std::string::npos)
      << nobody.err;

  const auto count_paths = [](const std::string& svg) {
    std::size_t n = 0;
    for (std::size_t at = svg.find("flock-path"); at != std::string::npos; at = svg.find("flock-path", at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count_paths(read_file(dir / "f.svg")), 6u);  // three butterflies, in two views
  const auto p = papilio({"plot", trace, "--out", (dir / "b3.svg").string(), "--butterfly", "b03"}, dir);
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const std::string b3 = read_file(dir / "b3.svg");
  EXPECT_EQ(count_paths(b3), 6u);
  EXPECT_NE(b3.find("b03: Maneuvering angles"), std::string::npos);
}

// Path mode end to end: check describes the curve, run's summary says how it was followed, and the
// plot draws the curve under the track (from the run, or from plot --config).
TEST(Cli, PathModeIsCheckedRunSummarisedAndPlottedUnderTheTrack) {
  TempDir dir;
  const std::string config = std::string(PAPILIO_SOURCE_DIR) + "/config/path.toml";
  const auto check = papilio({"check", "--config", config}, dir);
  ASSERT_EQ(check.exit_code, 0) << check.err;
  EXPECT_NE(check.out.find("path       catmull-rom, looped, 12 points, 14.51 m long, look-ahead 1 m"),
            std::string::npos)
      << check.out;
  const auto svg = dir / "p.svg";
  const auto r = papilio({"run", "--config", config, "--fast", "--duration", "20", "--plot", svg.string()}, dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m,
                                std::regex(R"(path +catmull-rom, looped, 14.51 m: (\d+) laps?; distance to it )"
                                           R"(rms ([0-9.]+) m, max ([0-9.]+) m)")))
      << r.out;
  EXPECT_GE(std::stoi(m[1]), 1);
  EXPECT_LT(std::stod(m[2]), 0.4);
  const std::string text = read_file(svg);
  const auto guides = [](const std::string& t) {
    long n = 0;
    for (std::size_t at = 0; (at = t.find("class=\"guide-path\"", at)) != std::string::npos; ++at) ++n;
    return n;
  };
  EXPECT_EQ(guides(text), 2) << "the curve in the top and the side view";
  EXPECT_EQ(text.find("class=\"keypoint\""), std::string::npos) << "targets drawn as keypoints";
  // plot alone knows the curve only from --config.
  const auto alone = papilio({"plot", (dir / "p.csv").string(), "--out", (dir / "a.svg").string()}, dir);
  ASSERT_EQ(alone.exit_code, 0) << alone.err;
  EXPECT_EQ(guides(read_file(dir / "a.svg")), 0);
  const auto with =
      papilio({"plot", (dir / "p.csv").string(), "--out", (dir / "b.svg").string(), "--config", config}, dir);
  ASSERT_EQ(with.exit_code, 0) << with.err;
  EXPECT_EQ(guides(read_file(dir / "b.svg")), 2);
}

// Every option of every subcommand that takes a number, read off the --help of each (so an option
// added later is walked too): the path of subcommands, and the option's long name.
struct NumericOption {
  std::vector<std::string> path;
  std::string option;
  std::string type;  // FLOAT, INT or UINT
};

std::vector<NumericOption> numeric_options(const TempDir& dir, std::vector<std::string> path = {}) {
  std::vector<std::string> args = path;
  args.push_back("--help");
  const ProcessResult help = papilio(args, dir);
  std::vector<NumericOption> out;
  std::istringstream lines(help.out);
  std::string line;
  bool in_subcommands = false;
  std::vector<std::string> subs;
  while (std::getline(lines, line)) {
    if (line.rfind("Subcommands:", 0) == 0) {
      in_subcommands = true;
      continue;
    }
    std::smatch m;
    if (in_subcommands && std::regex_match(line, m, std::regex(R"(  ([a-z]+)\s.*)"))) {
      subs.push_back(m[1]);
      continue;
    }
    if (std::regex_search(line, m, std::regex(R"(^\s+(?:-\w,)?(--[a-z][a-z0-9-]*) (FLOAT|INT|UINT)\b)")))
      out.push_back({path, m[1], m[2]});
  }
  for (const auto& s : subs) {
    auto sub = path;
    sub.push_back(s);
    const auto more = numeric_options(dir, sub);
    out.insert(out.end(), more.begin(), more.end());
  }
  return out;
}

// Every number that comes in on the command line is checked to be finite and in range before it is
// used (issue 16, item 9: --speed nan flew 28,000 s of NaN commands, --duration nan never ended).
TEST(Cli, EveryNumericOptionOfEverySubcommandRefusesNaNAndInfinity) {
  TempDir dir;
  const auto options = numeric_options(dir);
  // The walk finds them all: run's, plot's, the bench's and both emulators'.
  ASSERT_GE(options.size(), 30u);
  int walked = 0;
  for (const auto& o : options) {
    for (const std::string bad : {"nan", "inf", "-inf", "1e999"}) {
      auto args = o.path;
      args.push_back(o.option);
      args.push_back(bad);
      const ProcessResult r = papilio(args, dir);
      const std::string what = fmt::format("papilio {} {} {}", fmt::join(o.path, " "), o.option, bad);
      EXPECT_EQ(r.exit_code, 2) << what << "\n" << r.out << r.err;
      // Refused for the number itself, naming the option, not for a missing argument.
      EXPECT_NE(r.err.find(o.option + ": "), std::string::npos) << what << "\n" << r.err;
      EXPECT_TRUE(r.err.find("not a finite number") != std::string::npos ||
                  r.err.find("not a whole number") != std::string::npos ||
                  r.err.find("out of range") != std::string::npos)
          << what << "\n"
          << r.err;
      ++walked;
    }
  }
  EXPECT_EQ(walked, static_cast<int>(options.size()) * 4);
}

TEST(Cli, ANegativeSeedIsRefusedNotWrapped) {
  TempDir dir;
  const auto r = papilio({"run", "--fast", "--duration", "1", "--seed", "-5"}, dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--seed: -5 is out of range. Fix: write a whole number from 0 to"), std::string::npos) << r.err;
  const auto t = papilio({"run", "--fast", "--duration", "1", "--tempo", "3.5"}, dir);
  EXPECT_NE(t.err.find("--tempo: 3.5 is out of range. Fix: write a number from 0 to 3"), std::string::npos) << t.err;
}

// Every registered bus type is listed with its one-line summary, as `papilio check` shows a bus's.
TEST(Cli, DevicesListsEveryBusTypeAndCheckShowsTheBussSummary) {
  TempDir dir;
  const auto d = papilio({"devices"}, dir);
  EXPECT_EQ(d.exit_code, 0) << d.err;
  for (const std::string_view type : papilio::app::bus_backends().types()) {
    const std::string summary(papilio::app::bus_backends().find(type)->summary);
    EXPECT_NE(d.out.find("  " + std::string(type) + " "), std::string::npos) << type << "\n" << d.out;
    EXPECT_NE(d.out.find(summary), std::string::npos) << summary << "\n" << d.out;
  }
  const auto c = papilio({"check", "--config", kSim}, dir);
  EXPECT_EQ(c.exit_code, 0) << c.err;
  EXPECT_NE(c.out.find("\"servos\": sim, 16 channels, up to 333 frames/s\n           a simulated servo board"),
            std::string::npos)
      << c.out;
}

// The outputs of a run (issue 16, item 13): a plot never replaces a device or the trace itself, an
// empty path is refused, and a FIFO without a reader is refused at once instead of hanging the open.
TEST(Cli, RunOutputsAreRefusedWhereTheyWouldHangOrReplaceTheWrongFile) {
  TempDir dir;
  // --plot /dev/full replaced the device node (as root) and exited 0. A FIFO of the test's own stands
  // in for the device, so a regression cannot harm the machine it runs on.
  const auto node = dir / "not-a-file";
  ASSERT_EQ(::mkfifo(node.c_str(), 0600), 0);
  const auto full = papilio({"run", "--config", kSim, "--fast", "--duration", "2", "-q", "--plot", node.string()}, dir);
  EXPECT_EQ(full.exit_code, 1) << full.err;
  EXPECT_NE(full.err.find("it exists and is not a regular file"), std::string::npos) << full.err;
  struct stat st {};
  ASSERT_EQ(::stat(node.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the node is still there";

  const auto same = dir / "x.csv";
  const auto both = papilio({"run", "--config", kSim, "--fast", "--duration", "2", "-q", "--trace", same.string(),
                             "--plot", same.string()},
                            dir);
  EXPECT_EQ(both.exit_code, 2) << both.err;
  EXPECT_NE(both.err.find("is the trace's own file"), std::string::npos) << both.err;

  for (const std::string option : {"--trace", "--plot"}) {
    const auto empty = papilio({"run", "--fast", "--duration", "1", option, ""}, dir);
    EXPECT_EQ(empty.exit_code, 2) << option;
    EXPECT_NE(empty.err.find(option + ": an empty path names no file"), std::string::npos) << empty.err;
  }

  // qemu-user's own open() of a FIFO waits for a reader even with O_NONBLOCK (Linux's does not), so
  // the arm64 run under emulation leaves this case out, and says so; natively, a Pi included, it runs.
  if (papilio::testing::kEmulated) {
    RecordProperty("fifo_case", "not run under qemu-user");
    std::printf("[   NOTE   ] the FIFO case is not run under qemu-user (its open() blocks on a FIFO)\n");
    return;
  }
  const auto fifo = dir / "trace.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // Before, the open() waited for a reader for ever (ctest's timeout now fails such a hang).
  const auto r = papilio({"run", "--config", kSim, "--fast", "--duration", "2", "-q", "--trace", fifo.string()}, dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("it is a FIFO with no reader"), std::string::npos) << r.err;
}

}  // namespace
