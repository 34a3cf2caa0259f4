// Faults injected by `papilio emulate modbus` into a real `papilio run`: each kind shows in
// papilio's counters exactly as often as the emulator injected it, the run recovers, and a bus
// that stays silent longer than [safety] bus_timeout_s ends in a controlled stop (exit 1).
//
// How libmodbus reports each (libmodbus docs, modbus_strerror and the errno values in modbus.h):
// no reply → ETIMEDOUT; an RTU reply whose CRC fails → EMBBADCRC; a TCP reply with another
// transaction id → EMBBADDATA; an exception reply → EMBX* (MODBUS_ENOBASE + code); a peer that
// closes the connection → ECONNRESET.
#include <gtest/gtest.h>
#include <modbus/modbus.h>

#include "modbus_support.hpp"

namespace {

using namespace papilio::testing::modbus;
using papilio::testing::TempDir;

// The outputs came on: papilio has opened the bus and is homing.
bool outputs_on(int port) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  modbus_set_slave(ctx, 1);
  std::uint16_t v = 0;
  const bool on = modbus_connect(ctx) == 0 && modbus_read_registers(ctx, 64, 1, &v) == 1 && v == 1;
  modbus_close(ctx);
  modbus_free(ctx);
  return on;
}

// The last half second of running has feedback on every joint: the bus recovered.
void expect_recovered(const Trace& t) {
  std::size_t last_running = 0;
  for (std::size_t i = 0; i < t.rows.size(); ++i)
    if (t.str(i, "state") == "running") last_running = i;
  ASSERT_GT(last_running, 50u);
  for (std::size_t i = last_running - 50; i <= last_running; ++i)
    for (const auto& j : kJoints)
      ASSERT_FALSE(t.str(i, j + "_fb_deg").empty()) << j << " has no feedback at t=" << t.str(i, "t_s");
}

TEST(ModbusFaults, TcpEveryFaultKindIsCountedByKindAndTheRunRecovers) {
  TempDir dir;
  // From 0.5 s to 3.5 s after the first request: lost requests, exception replies, replies 230 ms
  // late (the response timeout is 200 ms, the settle after it 60 ms), replies with a wrong
  // transaction id, and dropped connections, at most 3 of each; then 0.15 s of silence.
  TcpEmulator emu(
      dir.path(),
      {"--channels",     "10",  "--drop-rate",    "0.03", "--exception-rate",  "0.03", "--delay-rate",  "0.03",
       "--delay-ms",     "230", "--corrupt-rate", "0.03", "--disconnect-rate", "0.02", "--faults-from", "0.5",
       "--faults-until", "3.5", "--max-faults",   "3",    "--silent-at",       "4",    "--silent-for",  "0.15",
       "--seed",         "7"});
  ASSERT_GT(emu.port(), 0);
  const auto cfg = dir / "f.toml";
  write_text(cfg, edited_config("modbus-tcp.toml",
                                {{"port", std::to_string(emu.port())},
                                 {"response_timeout_ms", "200"},
                                 {"watchdog_ms", "600"},
                                 {"bus_timeout_s", "2.0"}},
                                "settle_ms = 60\nreconnect_after_timeouts = 0\n", {{"tracking_timeout_s", "0"}}));
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "5.5", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  ASSERT_EQ(run.exit_code(), 0) << run.err();
  EXPECT_NE(run.out().find("ended parked (stop requested)"), std::string::npos) << run.out();
  const auto p = bus_stats(run.err());
  const auto e = emu.stop_and_stats();
  for (const char* k : {"dropped", "exceptions", "delayed", "corrupted", "disconnects", "silenced"})
    EXPECT_GE(e.at(k), 1) << "the emulator injected no " << k;
  // Each lost, late or ignored request is one timeout; the late replies were flushed, never taken
  // for the next request's.
  EXPECT_EQ(p.at("timeouts"), e.at("dropped") + e.at("delayed") + e.at("silenced"));
  EXPECT_EQ(p.at("exception replies"), e.at("exceptions"));
  EXPECT_EQ(p.at("bad replies"), e.at("corrupted"));
  EXPECT_EQ(p.at("CRC errors"), 0);  // TCP has none
  EXPECT_EQ(p.at("io errors"), e.at("disconnects"));
  EXPECT_EQ(p.at("reconnects"), e.at("disconnects"));
  EXPECT_EQ(e.at("connections"), 1 + e.at("disconnects"));
  EXPECT_EQ(e.at("watchdog_trips"), 0);    // no outage came near the 600 ms watchdog
  EXPECT_EQ(p.at("stale heartbeats"), 0);  // each reading is stamped when its reply came, retries and all
  expect_recovered(load_trace(trace));
  // Rate-limited: not a line per fault.
  EXPECT_NE(run.err().find("warning: unit 1: timeout"), std::string::npos) << run.err();
}

TEST(ModbusFaults, RtuCrcErrorsGarbageLossAndExceptionsAreCountedAndTheRunRecovers) {
  TempDir dir;
  PtyCable cable;
  const auto cfg = dir / "rtu.toml";
  write_text(cfg, edited_config("modbus-rtu.toml",
                                {{"device", "\"" + cable.end_a() + "\""},
                                 {"response_timeout_ms", "200"},
                                 {"byte_timeout_ms", "20"},
                                 {"watchdog_ms", "600"},
                                 {"bus_timeout_s", "2.0"}},
                                "settle_ms = 60\n", {{"tracking_timeout_s", "0"}}));
  Child emu({kBin,          "emulate",          "modbus", "--config",       cfg.string(), "--rtu",
             cable.end_b(), "--corrupt-rate",   "0.04",   "--garbage-rate", "0.04",       "--drop-rate",
             "0.03",        "--exception-rate", "0.03",   "--faults-from",  "0.5",        "--faults-until",
             "3",           "--max-faults",     "3",      "--seed",         "3"},
            dir.path(), "emu");
  ASSERT_FALSE(emu.wait_for_output("serving", 10s).empty()) << emu.err();
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "4.5", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  ASSERT_EQ(run.exit_code(), 0) << run.err();
  const auto p = bus_stats(run.err());
  emu.stop(SIGTERM);
  const auto e = TcpEmulator::stats(emu.out());
  for (const char* k : {"corrupted", "garbage", "dropped", "exceptions"})
    EXPECT_GE(e.at(k), 1) << "the emulator injected no " << k;
  // A damaged reply fails its CRC check; random bytes fail it too, or name another slave, or
  // announce more bytes than come (a timeout): one failed request each, whichever it was.
  EXPECT_GE(p.at("CRC errors"), e.at("corrupted"));
  EXPECT_GE(p.at("timeouts"), e.at("dropped"));
  EXPECT_EQ(p.at("CRC errors") + p.at("bad replies") + p.at("timeouts"),
            e.at("corrupted") + e.at("garbage") + e.at("dropped"));
  EXPECT_EQ(p.at("exception replies"), e.at("exceptions"));
  EXPECT_EQ(p.at("io errors"), 0);
  EXPECT_EQ(e.at("bad_requests"), 0);  // papilio never put garbage on the line itself
  expect_recovered(load_trace(trace));
}

TEST(ModbusFaults, ABoardSilentLongerThanTheBusTimeoutEndsInAControlledStop) {
  TempDir dir;
  TcpEmulator emu(dir.path(), {"--channels", "10", "--silent-at", "2.5", "--silent-for", "30"});
  ASSERT_GT(emu.port(), 0);
  const auto cfg = dir / "s.toml";
  write_text(cfg, edited_config("modbus-tcp.toml", {{"port", std::to_string(emu.port())}, {"bus_timeout_s", "0.3"}}));
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "8", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  EXPECT_EQ(run.exit_code(), 1);
  EXPECT_NE(run.err().find("controlled stop: bus \"servos\" stopped answering for longer than [safety] bus_timeout_s "
                           "= 0.3 s"),
            std::string::npos)
      << run.err();
  EXPECT_NE(run.out().find("ended parked (bus lost)"), std::string::npos) << run.out();
  const Trace t = load_trace(trace);
  ASSERT_FALSE(t.rows.empty());
  EXPECT_EQ(t.str(t.rows.size() - 1, "state"), "parked");
  EXPECT_LT(t.num(t.rows.size() - 1, "t_s"), 7.0) << "it ran on to its duration";
  const auto p = bus_stats(run.err());
  EXPECT_GE(p.at("timeouts"), 2);
  const auto e = emu.stop_and_stats();
  EXPECT_GE(e.at("silenced"), 2);
  // With papilio alive but the line dead, the board failed safe by itself.
  EXPECT_EQ(e.at("watchdog_trips"), 1);
}

TEST(ModbusFaults, ABoardThatVanishesAndComesBackIsReconnectedAndReArmed) {
  TempDir dir;
  auto first = std::make_unique<TcpEmulator>(dir.path(), std::vector<std::string>{"--channels", "10"}, "emu1");
  const int port = first->port();
  ASSERT_GT(port, 0);
  const auto cfg = dir / "v.toml";
  write_text(cfg, edited_config("modbus-tcp.toml", {{"port", std::to_string(port)}, {"bus_timeout_s", "3.0"}}, "",
                                {{"tracking_timeout_s", "0"}}));
  const auto trace = dir / "t.csv";
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "5", "-q", "--trace", trace.string()}, dir.path(),
            "run");
  ASSERT_TRUE(eventually([&] { return outputs_on(port); }, 10s)) << run.err();
  std::this_thread::sleep_for(1s);
  first->child().signal(SIGKILL);  // the board vanishes: its connection is reset
  ASSERT_TRUE(first->child().wait_exit(5s));
  TcpEmulator second(dir.path(), port, {"--channels", "10"}, "emu2");
  ASSERT_TRUE(run.wait_exit(60s)) << "papilio run hung";
  ASSERT_EQ(run.exit_code(), 0) << run.err();
  const auto p = bus_stats(run.err());
  EXPECT_GE(p.at("io errors"), 1);
  EXPECT_GE(p.at("reconnects"), 1);
  EXPECT_NE(run.err().find("reconnected to modbus-tcp 127.0.0.1:" + std::to_string(port)), std::string::npos)
      << run.err();
  const auto e = second.stop_and_stats();
  EXPECT_EQ(e.at("connections"), 1);
  EXPECT_GT(e.at("write_registers"), 50);
  // The new board was set up again: the watchdog armed, the outputs on, and off when parked.
  EXPECT_EQ(e.at("write_register"), 3);
  expect_recovered(load_trace(trace));
}

}  // namespace
