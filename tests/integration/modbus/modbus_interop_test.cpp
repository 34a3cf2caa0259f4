// papilio and its emulator against third-party Modbus peers: pymodbus 3.0 (Debian's
// python3-pymodbus, run with /usr/bin/python3, zero_mode=True) as a server that records the frames
// papilio sends, and mbpoll (Debian's mbpoll) as a client of papilio's emulator. A peer that is not
// installed fails the test with the fix; it is never skipped.
#include <gtest/gtest.h>

#include <cmath>

#include "../../support/regex.hpp"
#include "modbus_support.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/control/joint.hpp"

namespace {

using namespace papilio::testing::modbus;
using papilio::testing::read_file;
using papilio::testing::TempDir;

const std::string kPython = "/usr/bin/python3";
const std::string kMbpoll = "/usr/bin/mbpoll";

// Runs a short command to completion (bounded) and returns its exit code and output.
struct Ran {
  int code = -1;
  std::string out, err;
};
Ran run_tool(const std::vector<std::string>& args, const TempDir& dir, const std::string& tag) {
  Child c(args, dir.path(), tag);
  Ran r;
  if (!c.wait_exit(20s)) {
    ADD_FAILURE() << args[0] << " hung";
    return r;
  }
  r.code = c.exit_code();
  r.out = c.out();
  r.err = c.err();
  return r;
}

bool has_pymodbus(const TempDir& dir, std::string& why) {
  if (access(kPython.c_str(), X_OK) != 0) {
    why = kPython + " is missing";
    return false;
  }
  const Ran r =
      run_tool({kPython, "-c", "import pymodbus, pymodbus.server.async_io; print(pymodbus.__version__)"}, dir, "probe");
  if (r.code != 0) {
    why = "python3-pymodbus does not import: " + r.err;
    return false;
  }
  if (r.out.rfind("3.0", 0) != 0) {
    why = "pymodbus " + r.out + " is not 3.0";
    return false;
  }
  return true;
}

TEST(ModbusInterop, PymodbusServerReceivesPapilioFramesRegisterForRegister) {
  TempDir dir;
  std::string why;
  ASSERT_TRUE(has_pymodbus(dir, why))
      << why << ". Fix: apt-get install python3-pymodbus python3-serial-asyncio (scripts/install-deps.sh does it)";
  const auto log = dir / "writes.log";
  Child server({kPython, kSource + "/tests/integration/modbus/pymodbus_server.py", "--port", "0", "--log",
                log.string()},
               dir.path(), "pymodbus");
  const std::string said = server.wait_for_output("listening on 127.0.0.1:", 20s);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(said, m, std::regex("127\\.0\\.0\\.1:([0-9]+)"))) << server.err();
  const auto cfg = dir / "py.toml";
  // Long timeouts: an interpreted server on a busy machine may answer slowly, and this test is
  // about what it receives.
  write_text(cfg,
             edited_config("modbus-tcp.toml",
                           {{"port", std::string(m[1])}, {"response_timeout_ms", "500"}, {"watchdog_ms", "2000"}}));
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "2.5", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  ASSERT_EQ(run.exit_code(), 0) << run.err();
  server.stop(SIGTERM);
  const auto bus = bus_stats(run.err());

  // What pymodbus received, in order: "<function> <address> <values...>".
  std::vector<std::vector<long>> frames;
  std::vector<std::pair<long, long>> singles;  // (address, value) of function 6
  std::istringstream in(read_file(log));
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    long fc = 0, address = 0, v = 0;
    ls >> fc >> address;
    std::vector<long> values;
    while (ls >> v) values.push_back(v);
    if (fc == 16) {
      ASSERT_EQ(address, 0) << line;
      ASSERT_EQ(values.size(), 10u) << line;
      frames.push_back(values);
    } else {
      ASSERT_EQ(fc, 6) << "papilio wrote with function " << fc << ": " << line;
      ASSERT_EQ(values.size(), 1u);
      singles.emplace_back(address, values[0]);
    }
  }
  // One write-multiple-registers per frame, each of all ten channels.
  EXPECT_EQ(static_cast<long long>(frames.size()), bus.at("frames ok"));
  // Outputs off and the watchdog armed (2000 ms) at open, on to home, off when parked.
  const std::vector<std::pair<long, long>> expect{{64, 0}, {65, 2000}, {64, 1}, {64, 0}};
  EXPECT_EQ(singles, expect);
  // pymodbus's input registers never change, so papilio saw a heartbeat that stands still.
  EXPECT_EQ(bus.at("stale heartbeats"), 1);

  // Each frame is a trace row's commands, through the calibration, rounded to whole µs; in order.
  const auto settings = papilio::app::load_settings(cfg.string());
  const Trace t = load_trace(trace);
  ASSERT_FALSE(frames.empty());
  std::size_t row = 0, matched = 0;
  auto matches = [&](std::size_t r, const std::vector<long>& f) {
    for (std::size_t j = 0; j < settings.joints.size(); ++j) {
      const auto& js = settings.joints[j];
      const double us = papilio::control::to_pulse_us(js, settings.calibration[j], t.num(r, js.name + "_cmd_deg"));
      if (std::abs(static_cast<double>(f[static_cast<std::size_t>(js.channel)]) - us) > 0.5 + 1e-3) return false;
    }
    return true;
  };
  for (const auto& f : frames) {
    while (row < t.rows.size() && !matches(row, f)) ++row;
    ASSERT_LT(row, t.rows.size()) << "frame " << matched << " matches no later trace row";
    ++matched;
    ++row;
  }
  EXPECT_EQ(matched, frames.size());
  EXPECT_TRUE(matches(t.rows.size() - 1, frames.back())) << "the last frame is not the parked pose";
  // Every tick's frame was sent, or replaced in the mailbox by the next one.
  EXPECT_NEAR(static_cast<double>(frames.size() + static_cast<std::size_t>(bus.at("dropped frames"))),
              static_cast<double>(t.rows.size()), 1.0);
  EXPECT_EQ(bus.at("timeouts") + bus.at("io errors") + bus.at("bad replies") + bus.at("exception replies"), 0);
}

// mbpoll's one-shot output: "[ref]: \tvalue" lines.
std::map<int, long> mbpoll_values(const std::string& out) {
  std::map<int, long> v;
  const std::regex line("\\[([0-9]+)\\]:\\s+(-?[0-9]+)");
  for (auto it = std::sregex_iterator(out.begin(), out.end(), line); it != std::sregex_iterator(); ++it)
    v[std::stoi((*it)[1])] = std::stol((*it)[2]);
  return v;
}

TEST(ModbusInterop, MbpollReadsAndWritesTheEmulatorAsTheRegisterMapSays) {
  TempDir dir;
  ASSERT_EQ(access(kMbpoll.c_str(), X_OK), 0)
      << kMbpoll << " is missing. Fix: apt-get install mbpoll (scripts/install-deps.sh does it)";
  TcpEmulator emu(dir.path(), {"--channels", "4"});
  ASSERT_GT(emu.port(), 0);
  // -0: PDU addressing, register N is address N (docs/modbus.md); -1: poll once.
  auto mbpoll = [&](const std::vector<std::string>& args) {
    std::vector<std::string> full{kMbpoll, "-m", "tcp", "-p", std::to_string(emu.port()), "-a", "1",
                                  "-0",    "-1", "-o",  "2"};
    full.insert(full.end(), args.begin(), args.end());
    return run_tool(full, dir, "mbpoll");
  };
  // Holding registers 0..3: the targets, 0 (no pulse) at power-up; 64 the outputs (off); 65 the
  // watchdog (off until a host arms it).
  Ran r = mbpoll({"-t", "4", "-r", "0", "-c", "4", "127.0.0.1"});
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(mbpoll_values(r.out), (std::map<int, long>{{0, 0}, {1, 0}, {2, 0}, {3, 0}}));
  r = mbpoll({"-t", "4", "-r", "64", "-c", "2", "127.0.0.1"});
  EXPECT_EQ(mbpoll_values(r.out), (std::map<int, long>{{64, 0}, {65, 0}}));
  // Input registers: fault bits 0, the heartbeat counting, the horns at 1500 µs.
  r = mbpoll({"-t", "3", "-r", "0", "-c", "6", "127.0.0.1"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto in = mbpoll_values(r.out);
  EXPECT_EQ(in[0], 0);
  const long heartbeat = in[1];
  for (int c = 2; c < 6; ++c) EXPECT_EQ(in[c], 1500) << c;
  // Targets for three channels (one write-multiple request), then the outputs on.
  r = mbpoll({"-t", "4", "-r", "0", "127.0.0.1", "1200", "1800", "1650", "0"});
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  r = mbpoll({"-t", "4", "-r", "64", "127.0.0.1", "1"});
  ASSERT_EQ(r.code, 0) << r.err;
  // The servos move there (within their 2 µs deadband); the one without a pulse stays.
  std::map<int, long> pos;
  for (int tries = 0; tries < 50 * slow_factor(); ++tries) {
    pos = mbpoll_values(mbpoll({"-t", "3", "-r", "2", "-c", "4", "127.0.0.1"}).out);
    if (std::abs(pos[2] - 1200) <= 3 && std::abs(pos[3] - 1800) <= 3 && std::abs(pos[4] - 1650) <= 3) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_NEAR(pos[2], 1200, 3);
  EXPECT_NEAR(pos[3], 1800, 3);
  EXPECT_NEAR(pos[4], 1650, 3);
  EXPECT_EQ(pos[5], 1500);
  in = mbpoll_values(mbpoll({"-t", "3", "-r", "0", "-c", "2", "127.0.0.1"}).out);
  EXPECT_EQ(in[0], 0);
  EXPECT_NE(in[1], heartbeat) << "the heartbeat stands still";
  // Arm a 100 ms watchdog, then write nothing: fault bit 0, and the outputs off.
  ASSERT_EQ(mbpoll({"-t", "4", "-r", "65", "127.0.0.1", "100"}).code, 0);
  std::map<int, long> faults;
  for (int tries = 0; tries < 50 * slow_factor(); ++tries) {
    std::this_thread::sleep_for(20ms);
    faults = mbpoll_values(mbpoll({"-t", "3", "-r", "0", "127.0.0.1"}).out);
    if (faults[0] == 1) break;
  }
  EXPECT_EQ(faults[0], 1) << "the watchdog never tripped";
  EXPECT_EQ(mbpoll_values(mbpoll({"-t", "4", "-r", "64", "127.0.0.1"}).out)[64], 0);
  // Outside the map: exception 2, illegal data address (MB Application Protocol V1.1b3, 7).
  r = mbpoll({"-t", "4", "-r", "200", "127.0.0.1"});
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("Illegal data address"), std::string::npos) << r.out << r.err;
  r = mbpoll({"-t", "0", "-r", "0", "127.0.0.1"});  // the generic profile has no coils
  EXPECT_NE(r.err.find("Illegal data address"), std::string::npos) << r.out << r.err;
  const auto e = emu.stop_and_stats();
  EXPECT_EQ(e.at("write_registers"), 1);
  EXPECT_EQ(e.at("write_registers_max"), 4);
  EXPECT_EQ(e.at("write_register"), 2);
  EXPECT_EQ(e.at("watchdog_trips"), 1);
}

}  // namespace
