// End to end over a pty: `papilio run` with config/maestro-serial.toml against `papilio emulate
// maestro --pty`, both as a user runs them. The sculpture flies on the Maestro with feedback, an
// error the Maestro reports is read, cleared and survived, and the Maestro's serial timeout trips
// once papilio has stopped; a Maestro that goes away mid-run ends in the controlled stop.
#include <gtest/gtest.h>

#include <cmath>

#include "../../integration/modbus/modbus_support.hpp"  // Child, edited_config, bus_stats: shared test helpers
#include "../../support/regex.hpp"

namespace {

using namespace std::chrono_literals;
using namespace papilio::testing::modbus;
using papilio::testing::TempDir;

std::map<std::string, long long> emulator_stats(const std::string& out) {
  std::map<std::string, long long> kv;
  const auto at = out.rfind("stats ");
  if (at == std::string::npos) return kv;
  const std::string line = out.substr(at, out.find('\n', at) - at);
  const std::regex item("([a-z_]+)=(0x[0-9a-f]+|[0-9]+)");
  for (auto it = std::sregex_iterator(line.begin(), line.end(), item); it != std::sregex_iterator(); ++it)
    kv[(*it)[1]] = std::stoll((*it)[2], nullptr, 0);
  return kv;
}

}  // namespace

TEST(MaestroRun, SculptureFliesOnTheSerialMaestroAndItsTimeoutTripsAfterwards) {
  TempDir dir;
  const auto tty = dir / "maestro";
  Child emu({kBin, "emulate", "maestro", "--pty", "--link", tty.string(), "--serial-timeout-ms", "1000", "--error-at",
             "2", "--error-bits", "2"},
            dir.path(), "emu");
  ASSERT_FALSE(emu.wait_for_output("serving", 10s).empty()) << emu.err();
  const auto cfg = dir / "m.toml";
  // Roomy timeouts: what this tests is behaviour, and a loaded machine answers late.
  write_text(cfg, edited_config("maestro-serial.toml", {{"device", "\"" + tty.string() + "\""},
                                                        {"serial_timeout_ms", "1000"},
                                                        {"response_timeout_ms", "200"},
                                                        {"bus_timeout_s", "2.0"}}));
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "4", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  ASSERT_EQ(run.exit_code(), 0) << run.err();
  // The injected error (serial overrun) was read, cleared, and the servos set again.
  EXPECT_NE(run.err().find("the Maestro reported serial overrun (error register 0x0002), cleared"), std::string::npos)
      << run.err();
  const auto p = bus_stats(run.err());
  EXPECT_EQ(p.at("device errors"), 1);
  EXPECT_EQ(p.at("serial timeouts"), 0);  // frames every 20 ms never let the 1 s timeout trip
  EXPECT_EQ(p.at("io errors"), 0);
  EXPECT_GE(p.at("frames ok"), 150);
  // Feedback: every joint's position came back while running, and it is a position papilio
  // commanded shortly before (the Maestro moves its outputs at once without speed limits; the
  // pipeline is a frame or more each way, more on a loaded machine, so up to 10 frames back, and
  // that many times more in a slow build: under qemu on a busy host it lagged 20 frames).
  // Around the injected error a reading may be missing: the servos were off until the next frame.
  const std::size_t window = 10 * static_cast<std::size_t>(slow_factor());
  const Trace t = load_trace(trace);
  std::size_t running = 0;
  std::map<std::string, int> missing, unmatched;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    if (t.str(r, "state") != "running") continue;
    ++running;
    for (const auto& j : kJoints) {
      if (t.str(r, j + "_fb_deg").empty()) {
        ++missing[j];
        continue;
      }
      const double fb = t.num(r, j + "_fb_deg");
      bool matched = false;
      for (std::size_t back = 0; back <= window && back <= r && !matched; ++back)
        matched = std::abs(fb - t.num(r - back, j + "_cmd_deg")) < 0.1;
      if (!matched) ++unmatched[j];
    }
  }
  for (const auto& j : kJoints) {
    EXPECT_LE(missing[j], 2) << j;
    EXPECT_LE(unmatched[j], 2) << j;
  }
  EXPECT_GT(running, 50u);
  // papilio has stopped: after 1 s without a command the Maestro's serial timeout trips.
  std::this_thread::sleep_for(2000ms);
  emu.stop(SIGTERM);
  const auto e = emulator_stats(emu.out());
  ASSERT_FALSE(e.empty()) << emu.out();
  EXPECT_GE(e.at("serial_timeouts"), 1);
  EXPECT_EQ(e.at("errors"), 0x20);               // the serial-timeout bit, set after papilio left
  EXPECT_GE(e.at("set_multiple_targets"), 150);  // one 0x9F per frame ...
  EXPECT_EQ(e.at("set_target"), 0);              // ... never one command per channel
  EXPECT_EQ(e.at("protocol_errors"), 0);
}

TEST(MaestroRun, AMaestroThatGoesAwayEndsInAControlledStop) {
  TempDir dir;
  const auto tty = dir / "maestro";
  Child emu({kBin, "emulate", "maestro", "--pty", "--link", tty.string(), "--duration", "2.5"}, dir.path(), "emu");
  ASSERT_FALSE(emu.wait_for_output("serving", 10s).empty()) << emu.err();
  const auto cfg = dir / "m.toml";
  write_text(cfg,
             edited_config("maestro-serial.toml", {{"device", "\"" + tty.string() + "\""}, {"bus_timeout_s", "0.3"}}));
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "20", "-q"}, dir.path(), "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  EXPECT_EQ(run.exit_code(), 1) << run.err();
  EXPECT_NE(run.err().find("controlled stop: bus \"servos\""), std::string::npos) << run.err();
  EXPECT_NE(run.out().find("ended parked (bus lost)"), std::string::npos) << run.out();
}
