// The trace tools on a flock's trace (docs/motion.md, "A flock"): a trace written by the real
// TraceWriter, one row per butterfly a tick, read back by the reader, measured by papilio motion
// per butterfly and drawn by papilio plot with one colour per butterfly.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../support/process.hpp"
#include "../../support/regex.hpp"
#include "papilio/app/run/trace.hpp"
#include "papilio/app/tools/motion.hpp"
#include "papilio/app/tools/plot.hpp"
#include "papilio/app/tools/trace_csv.hpp"

// A namespace of its own: the unity build puts the app tests in one translation unit.
namespace papilio::app::flock_tools_tests {
namespace {

using papilio::testing::read_file;
using papilio::testing::TempDir;

constexpr double kPi = std::numbers::pi;

/// A small flock: butterfly b (from 0) flaps at flap_hz(b); the second lacks the thorax.
struct FlockSpec {
  int butterflies = 3;
  double duration_s = 8.0;
  double dt_s = 0.01;
  int without_thorax = 1;  ///< this butterfly has the two flaps only (-1: none)
};

double flap_hz(int b) { return 1.0 + 0.5 * b; }
std::string name_of(int b) { return fmt::format("b{}", b + 1); }

/// Writes the flock's trace with the run's own TraceWriter; returns its path.
std::string write_flock_trace(const TempDir& dir, const FlockSpec& spec) {
  std::vector<control::JointSpec> joints;
  std::vector<std::string> names;
  for (int b = 0; b < spec.butterflies; ++b) {
    names.push_back(name_of(b));
    for (const char* j : {"left_flap", "right_flap", "thorax"}) {
      if (b == spec.without_thorax && std::string_view(j) == "thorax") continue;
      control::JointSpec js;
      js.name = fmt::format("{}.{}", name_of(b), j);
      js.local_name = j;
      js.butterfly = b;
      joints.push_back(js);
    }
  }
  const std::string path = (dir / "flock.csv").string();
  TraceWriter w(path, TraceLayout::of(joints, names));
  std::vector<control::ButterflyView> views(static_cast<std::size_t>(spec.butterflies));
  const long ticks = std::lround(spec.duration_s / spec.dt_s);
  for (long i = 0; i <= ticks; ++i) {
    const double t = static_cast<double>(i) * spec.dt_s;
    control::TickSample s;
    s.tick = i;
    s.t_s = t;
    s.state = control::SafetyState::running;
    s.joints = static_cast<int>(joints.size());
    for (std::size_t j = 0; j < joints.size(); ++j) {
      const int b = joints[j].butterfly;
      const double phase = 2.0 * kPi * flap_hz(b) * t;
      const bool right = joints[j].local_name == "right_flap";
      const bool thorax = joints[j].local_name == "thorax";
      s.cmd_deg[j] = thorax ? -10.0 + 5.0 * std::sin(phase) : (right ? -1.0 : 1.0) * 40.0 * std::cos(phase);
      s.fb_deg[j] = thorax ? std::numeric_limits<double>::quiet_NaN() : s.cmd_deg[j];
    }
    for (int b = 0; b < spec.butterflies; ++b) {
      // Each on a circle of its own, a metre apart, a lap every 4 s.
      auto& v = views[static_cast<std::size_t>(b)];
      const double a = 2.0 * kPi * t / 4.0;
      v.position = {1.0 * b + std::cos(a), std::sin(a), 1.5 + 0.2 * b};
      v.velocity = {-std::sin(a), std::cos(a), 0.0};
      v.target = {1.0 * b, 0.0, 1.5};
      v.angles_deg = {0.0, 40.0 * std::cos(2.0 * kPi * flap_hz(b) * t), 0.0, 0.0, 0.0};
      v.flap_phase_deg = std::fmod(360.0 * flap_hz(b) * t, 360.0);
      v.flap_hz = flap_hz(b);
    }
    s.butterflies = spec.butterflies;
    s.flock = views.data();
    w.write(s);
  }
  w.close();
  return path;
}

/// The message of what `f` throws ("" when it does not).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return {};
}

/// Rewrites the trace with `edit` applied to its data rows (line 1 is the header's).
std::string edited(const std::string& path, const std::function<void(std::vector<std::string>&)>& edit) {
  std::istringstream in(read_file(path));
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  edit(lines);
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

TEST(FlockTrace, TheReaderSaysWhoseEachRowIsInTheFlocksOrderAndReadsALackingJointAsNoValue) {
  TempDir dir;
  const auto path = write_flock_trace(dir, {});
  std::ifstream in(path);
  TraceCsvReader rd(in, path, "test");
  ASSERT_TRUE(rd.flock());
  const int thorax = rd.select("thorax_cmd_deg", TraceValues::finite_or_absent);
  const int flap = rd.select("left_flap_cmd_deg", TraceValues::finite_or_absent);
  std::vector<std::string> whose;
  long thorax_empty = 0, thorax_given = 0;
  while (rd.next()) {
    whose.emplace_back(rd.butterfly());
    EXPECT_EQ(rd.butterfly(), name_of(rd.butterfly_index()));
    EXPECT_TRUE(std::isfinite(rd.value(flap)));
    if (std::isnan(rd.value(thorax))) {
      EXPECT_EQ(rd.butterfly(), "b2");  // the one without a thorax, and only it
      ++thorax_empty;
    } else {
      ++thorax_given;
    }
  }
  EXPECT_EQ(rd.butterflies(), (std::vector<std::string>{"b1", "b2", "b3"}));
  ASSERT_EQ(whose.size(), 3u * 801u);
  EXPECT_EQ(std::vector<std::string>(whose.begin(), whose.begin() + 4),
            (std::vector<std::string>{"b1", "b2", "b3", "b1"}));
  EXPECT_EQ(thorax_empty, 801);
  EXPECT_EQ(thorax_given, 2 * 801);

  // One butterfly's rows only.
  std::ifstream again(path);
  TraceCsvReader one(again, path, "test");
  one.only_butterfly("b3");
  const int t = one.select("t_s");
  double last_t = -1.0;
  while (one.next()) {
    EXPECT_EQ(one.butterfly(), "b3");
    EXPECT_GT(one.value(t), last_t);
    last_t = one.value(t);
  }
  EXPECT_EQ(one.rows(), 801);
}

TEST(FlockTrace, AFlocksRowsOutOfOrderOrOutOfStepOrAJointThatComesAndGoesAreRefusedWithTheLine) {
  TempDir dir;
  const auto path = write_flock_trace(dir, {.duration_s = 0.1});
  auto read_all = [&](const std::string& text) {
    return error_of([&] {
      std::istringstream in(text);
      TraceCsvReader rd(in, "f.csv", "test");
      rd.select("thorax_cmd_deg", TraceValues::finite_or_absent);
      while (rd.next()) {
      }
    });
  };
  EXPECT_EQ(read_all(read_file(path)), "");
  // Lines 8 and 9 are b1 and b2 of the third tick: swapped, b2 comes where b1 was due.
  const auto swapped = read_all(edited(path, [](auto& l) { std::swap(l[7], l[8]); }));
  EXPECT_NE(swapped.find("f.csv:8: the row of butterfly 'b2' where 'b1' was due"), std::string::npos) << swapped;
  EXPECT_NE(swapped.find("Fix:"), std::string::npos) << swapped;
  // The same in the second tick, while the first tick's order is still being learnt.
  const auto early = read_all(edited(path, [](auto& l) { std::swap(l[4], l[5]); }));
  EXPECT_NE(early.find("f.csv:5: butterfly 'b2' has a second row in the first tick before 'b1' has its next"),
            std::string::npos)
      << early;
  // b2's row of the second tick with another tick's time.
  const auto stepped = read_all(edited(path, [](auto& l) { l[5].replace(0, l[5].find(','), "0.020"); }));
  EXPECT_NE(stepped.find("f.csv:6: t_s 0.02 of butterfly 'b2' differs from its tick's 0.01 (line 5)"),
            std::string::npos)
      << stepped;
  // b1's thorax, given on its first row, empty on its second.
  const auto gone = read_all(edited(path, [](auto& l) {
    // b1's columns: ..., left_flap cmd, fb, right_flap cmd, fb, thorax cmd, fb: the thorax is the 21st field.
    std::vector<std::string> f;
    std::stringstream ss(l[4]);
    for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
    f[20] = "";
    l[4].clear();
    for (std::size_t i = 0; i < f.size(); ++i) l[4] += (i ? "," : "") + f[i];
  }));
  EXPECT_NE(gone.find("f.csv:5: column 'thorax_cmd_deg' of butterfly 'b1' is empty here but given on its first row "
                      "(line 2)"),
            std::string::npos)
      << gone;
  // A first tick that never ends: every row another butterfly's.
  std::string endless = "t_s,butterfly\n";
  for (std::size_t b = 0; b <= TraceCsvReader::kMostButterflies; ++b) endless += fmt::format("0.01,x{}\n", b);
  EXPECT_NE(read_all(endless).find(fmt::format("f.csv:{}: the first tick has more than 4096 rows",
                                               TraceCsvReader::kMostButterflies + 2)),
            std::string::npos);
  // A butterfly the trace lacks; a one-butterfly trace has none to pick.
  const auto missing = error_of([&] {
    std::ifstream in(path);
    TraceCsvReader rd(in, path, "test");
    rd.only_butterfly("b9");
    while (rd.next()) {
    }
  });
  EXPECT_NE(missing.find("has no butterfly 'b9': its flock is b1, b2, b3 (3 butterflies). Fix:"), std::string::npos)
      << missing;
  const auto single = error_of([&] {
    std::istringstream in("t_s,pos_x_m\n0,1\n");
    TraceCsvReader rd(in, "one.csv", "test");
    rd.only_butterfly("b1");
  });
  EXPECT_NE(single.find("is one butterfly's (it has no butterfly column)"), std::string::npos) << single;
}

TEST(FlockTrace, MotionMeasuresEachButterflyAndTheFlocksWorst) {
  TempDir dir;
  const auto path = write_flock_trace(dir, {});
  const MotionTrace tr = read_motion_trace_file(path);
  ASSERT_EQ(tr.flock.size(), 3u);
  EXPECT_TRUE(tr.t.empty());
  for (int b = 0; b < 3; ++b) {
    EXPECT_EQ(tr.flock[b].butterfly, name_of(b));
    EXPECT_EQ(tr.flock[b].t.size(), 801u);
    // The joints each butterfly has: b2 lacks the thorax.
    EXPECT_EQ(tr.flock[b].joints.size(), b == 1 ? 2u : 3u) << b;
  }
  const MotionReport r = analyse_motion(tr);
  ASSERT_EQ(r.flock.size(), 3u);
  long cycles = 0;
  for (int b = 0; b < 3; ++b) {
    const auto& one = r.flock[b];
    EXPECT_EQ(one.error, "");
    EXPECT_EQ(one.butterfly, name_of(b));
    EXPECT_NEAR(one.frequency_hz.p50, flap_hz(b), 0.01) << b;
    EXPECT_NEAR(one.stroke_deg.p50, 80.0, 0.5) << b;
    cycles += one.cycles;
  }
  // The flock's cycles are all of theirs; the fewest are the slowest flapper's.
  EXPECT_EQ(r.cycles, cycles);
  EXPECT_EQ(r.worst.cycles.butterfly, "b1");
  EXPECT_EQ(r.worst.cycles.value, static_cast<double>(r.flock[0].cycles));
  EXPECT_NEAR(r.frequency_hz.p5, 1.0, 0.01);
  EXPECT_NEAR(r.frequency_hz.p95, 2.0, 0.01);

  const std::string table = motion_table(r);
  EXPECT_NE(table.find("a flock of 3 butterflies"), std::string::npos) << table;
  for (const char* row : {"\n  b1 ", "\n  b2 ", "\n  b3 ", "\n  worst ", "\n  flock "})
    EXPECT_NE(table.find(row), std::string::npos) << row << " in\n" << table;
  const std::string json = motion_json(r);
  EXPECT_NE(json.find("\"flock\": [{\"butterfly\": \"b1\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"worst\": {\"cycles\": {\"value\": "), std::string::npos) << json;

  // --butterfly: one butterfly's whole report, its own joints.
  const MotionReport b2 = analyse_motion(read_motion_trace_file(path, "b2"));
  EXPECT_TRUE(b2.flock.empty());
  EXPECT_EQ(b2.butterfly, "b2");
  EXPECT_NEAR(b2.frequency_hz.p50, 1.5, 0.01);
  ASSERT_EQ(b2.joints.size(), 2u);
  EXPECT_NE(motion_table(b2).find("motion: " + path + ", butterfly b2, 801 rows"), std::string::npos)
      << motion_table(b2);

  // With the config, its joints are "<butterfly>.<joint>": each butterfly groups its own.
  MotionConfig mc;
  mc.path = "flock.toml";
  for (int b = 0; b < 3; ++b) {
    for (const char* j : {"left_flap", "right_flap"}) {
      control::JointSpec js;
      js.name = fmt::format("{}.{}", name_of(b), j);
      js.local_name = j;
      js.butterfly = b;
      js.source = flight::Angle::gamma;
      js.sign = std::string_view(j) == "right_flap" ? -1.0 : 1.0;
      mc.joints.push_back(js);
    }
  }
  const MotionReport grouped = analyse_motion(tr, &mc);
  ASSERT_EQ(grouped.flock.size(), 3u);
  for (const auto& one : grouped.flock) {
    ASSERT_EQ(one.error, "") << one.butterfly;
    EXPECT_EQ(one.joints[1].angle, "gamma") << one.butterfly;
    EXPECT_EQ(one.joints[1].sign, -1.0) << one.butterfly;
    EXPECT_LT(one.flap_phase_error_max_deg, 0.01) << one.butterfly;  // mirrored, and exactly so
  }
}

TEST(FlockTrace, ThePlotDrawsEveryButterflysFlightInAColourOfItsOwnAndOneButterflysServos) {
  TempDir dir;
  const auto path = write_flock_trace(dir, {});
  auto svg_of = [&](const PlotOptions& o) {
    std::ifstream in(path);
    return plot_svg(in, path, o);
  };
  const std::string svg = svg_of({});
  // Two views, a path each per butterfly, the same colour in both and a different one each.
  const std::regex path_re("<path class=\"trajectory flock-path\" data-butterfly=\"(b[0-9])\" fill=\"none\" "
                           "stroke=\"(#[0-9A-F]{6})\"");
  std::map<std::string, std::set<std::string>> colours;
  int paths = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), path_re); it != std::sregex_iterator(); ++it) {
    colours[(*it)[1].str()].insert((*it)[2].str());
    ++paths;
  }
  EXPECT_EQ(paths, 6);
  ASSERT_EQ(colours.size(), 3u);
  std::set<std::string> distinct;
  for (const auto& [b, c] : colours) {
    EXPECT_EQ(c.size(), 1u) << b;
    distinct.insert(*c.begin());
  }
  EXPECT_EQ(distinct.size(), 3u);
  for (const char* entry : {">b1</text>", ">b2</text>", ">b3</text>"})
    EXPECT_NE(svg.find(entry), std::string::npos) << entry;
  // The first butterfly's angles and servos, thorax and all.
  EXPECT_NE(svg.find("b1: Maneuvering angles"), std::string::npos);
  EXPECT_NE(svg.find("id=\"servo-thorax-abdomen\""), std::string::npos);
  EXPECT_NE(svg.find("a flock of 3 butterflies; angles and servos of b1: 801 rows"), std::string::npos);

  // --butterfly b2: its angles at its own 1.5 Hz, no thorax panel (it has none).
  PlotOptions o;
  o.butterfly = "b2";
  const std::string b2 = svg_of(o);
  EXPECT_NE(b2.find("b2: Maneuvering angles, last 2 flapping cycles"), std::string::npos);
  EXPECT_NE(b2.find("s), 1.5 Hz"), std::string::npos);
  EXPECT_EQ(b2.find("id=\"servo-thorax-abdomen\""), std::string::npos);
  EXPECT_NE(b2.find("b2: Flaps: servo command"), std::string::npos);
  o.butterfly = "b7";
  EXPECT_NE(error_of([&] { svg_of(o); }).find("has no butterfly 'b7'"), std::string::npos);
}

TEST(FlockTrace, TwentyFourButterfliesGetTwentyFourColours) {
  TempDir dir;
  const auto path = write_flock_trace(dir, {.butterflies = 24, .duration_s = 0.5});
  std::ifstream in(path);
  const std::string svg = plot_svg(in, path);
  const std::regex path_re("class=\"trajectory flock-path\" data-butterfly=\"(b[0-9]+)\" fill=\"none\" "
                           "stroke=\"(#[0-9A-F]{6})\"");
  std::set<std::string> names, colours;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), path_re); it != std::sregex_iterator(); ++it) {
    names.insert((*it)[1].str());
    colours.insert((*it)[2].str());
  }
  EXPECT_EQ(names.size(), 24u);
  EXPECT_EQ(colours.size(), 24u);
}

TEST(FlockTrace, AOneButterflyTraceIsDrawnAndMeasuredAsBefore) {
  TempDir dir;
  const std::string path = (dir / "one.csv").string();
  {
    TraceWriter w(path, std::vector<std::string>{"left_flap"});
    for (long i = 0; i <= 600; ++i) {
      control::TickSample s;
      s.t_s = 0.01 * static_cast<double>(i);
      s.state = control::SafetyState::running;
      s.joints = 1;
      s.cmd_deg[0] = 40.0 * std::cos(2.0 * kPi * 1.2 * s.t_s);
      s.fb_deg[0] = std::numeric_limits<double>::quiet_NaN();
      s.angles_deg[1] = s.cmd_deg[0];
      w.write(s);
    }
    w.close();
  }
  std::ifstream in(path);
  const std::string svg = plot_svg(in, path);
  EXPECT_EQ(svg.find("flock"), std::string::npos);
  EXPECT_NE(svg.find("<path class=\"trajectory\" fill=\"none\" stroke=\"#3b6ea8\""), std::string::npos);
  const MotionReport r = analyse_motion(read_motion_trace_file(path));
  EXPECT_TRUE(r.flock.empty());
  EXPECT_EQ(r.butterfly, "");
  EXPECT_NEAR(r.frequency_hz.p50, 1.2, 0.01);
  EXPECT_NE(error_of([&] { read_motion_trace_file(path, "b1"); }).find("no butterfly column"), std::string::npos);
}

}  // namespace
}  // namespace papilio::app::flock_tools_tests
