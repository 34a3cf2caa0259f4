// The panel's JSON-RPC handling (firmware-host/panel/src/rpc.cpp, docs/panel.md "The API"), as a
// pure function: malformed JSON, unknown methods, wrong types, oversized frames, batches, the
// request budget and a thousand subscribe/unsubscribe calls each get their JSON-RPC error or
// result; `set` is taken whole or not at all and keeps every value in its bounds; `estop` only
// latches; `reset` is refused. And [panel] with its token file's checks.
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "papilio/configfile/parse.hpp"
#include "papilio/panel/panel_settings.hpp"
#include "papilio/panel/rpc.hpp"

namespace {

using namespace papilio::panel;
using nlohmann::json;
namespace control = papilio::control;

struct Fixture {
  PanelModel model;
  PanelStatus status;
  PanelCounters counters;
  PanelControls controls;
  Session session;
  std::int64_t now_ns = 1'000'000'000;
  bool changed = false;

  Fixture() {
    model.joints = {{"left_fore_flap", "gamma", "left", 1.5, -70, 90}, {"abdomen", "phi", "center", 1.0, -30, 30}};
    model.keypoints = {{0, 0, 1.5}, {1, 0, 1.5}};
    model.bus_names = {"servos"};
    model.bus_types = {"sim"};
    model.mesh_json = R"({"fore":{"vertices":[[0,0],[1,0],[0,1]],"triangles":[[0,1,2]]}})";
    controls.joints = 2;
    controls.gain = {1.5, 1.0};
    controls.show.levels.tempo = 1.0;
    status.tick = 42;
    status.buses = 1;
    status.bus[0].frames_ok = 7;
  }
  // One frame through the handler; the reply parsed (null for none).
  json call(std::string_view frame, bool* close = nullptr) {
    RpcContext ctx{model, status, counters, controls};
    ctx.now_ns = now_ns;
    ctx.max_frame_bytes = 4096;
    ctx.newest_tick = 99;
    const Reply r = handle_frame(frame, session, ctx);
    changed = ctx.controls_changed;
    if (close) *close = r.close;
    return r.text.empty() ? json(nullptr) : json::parse(r.text);
  }
  json req(const std::string& method, const json& params = nullptr, int id = 1) {
    json r = {{"jsonrpc", "2.0"}, {"method", method}, {"id", id}};
    if (!params.is_null()) r["params"] = params;
    return call(r.dump());
  }
};

int code_of(const json& reply) { return reply.at("error").at("code").get<int>(); }

TEST(PanelRpc, MalformedJsonIsAParseErrorWithANullId) {
  Fixture f;
  for (const char* bad : {"", "{", "nope", "{\"jsonrpc\":\"2.0\",", "\xff\xfe", "[1,2"}) {
    const json r = f.call(bad);
    EXPECT_EQ(code_of(r), -32700) << bad;
    EXPECT_TRUE(r.at("id").is_null());
  }
  EXPECT_EQ(f.session.errors, 6u);
}

TEST(PanelRpc, AnythingButARequestObjectIsAnInvalidRequest) {
  Fixture f;
  EXPECT_EQ(code_of(f.call("42")), -32600);
  EXPECT_EQ(code_of(f.call(R"({"method":"status","id":1})")), -32600);                    // no jsonrpc
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"1.0","method":"status","id":1})")), -32600);    // wrong version
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":7,"id":1})")), -32600);           // method not a string
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":"status","id":[1]})")), -32600);  // id a list
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":"status","params":3,"id":1})")), -32600);
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":"status","id":1,"extra":0})")), -32600);
  // Nesting past kMaxDepth is refused before the parser sees it.
  EXPECT_EQ(code_of(f.call(std::string(40, '[') + std::string(40, ']'))), -32600);
}

TEST(PanelRpc, AnUnknownMethodIsMethodNotFoundAndNamesTheMethods) {
  Fixture f;
  const json r = f.req("printer.gcode.script", {{"script", "G28"}}, 9);
  EXPECT_EQ(code_of(r), -32601);
  EXPECT_EQ(r.at("id"), 9);
  EXPECT_NE(r.at("error").at("data").get<std::string>().find("subscribe"), std::string::npos);
}

TEST(PanelRpc, AResetIsNeverRemote) {
  Fixture f;
  const PanelControls before = f.controls;
  const json r = f.req("reset");
  EXPECT_EQ(code_of(r), -32001);
  EXPECT_FALSE(f.changed);
  EXPECT_EQ(f.controls.serial, before.serial);
}

TEST(PanelRpc, EstopLatchesOnceACallAndTakesNoParams) {
  Fixture f;
  EXPECT_EQ(f.req("estop").at("result").at("estop"), "latched at the next tick");
  EXPECT_TRUE(f.changed);
  EXPECT_EQ(f.controls.show.estop_serial, 1u);
  f.req("estop");
  EXPECT_EQ(f.controls.show.estop_serial, 2u);
  EXPECT_EQ(code_of(f.req("estop", {{"reset", true}})), -32602);
  EXPECT_EQ(f.controls.show.estop_serial, 2u);
}

TEST(PanelRpc, StatusSaysWhatPapilioStatusShows) {
  Fixture f;
  f.status.state = control::SafetyState::running;
  f.status.overruns = 3;
  f.counters.clients = 2;
  const json s = f.req("status").at("result");
  EXPECT_EQ(s.at("state"), "running");
  EXPECT_EQ(s.at("tick"), 42);
  EXPECT_EQ(s.at("overruns"), 3);
  EXPECT_EQ(s.at("buses").at(0).at("name"), "servos");
  EXPECT_EQ(s.at("buses").at(0).at("frames_ok"), 7);
  EXPECT_EQ(s.at("panel").at("clients"), 2);
  EXPECT_EQ(s.at("controls").at("drive"), "auto");
  EXPECT_EQ(s.at("controls").at("gain").at("left_fore_flap"), 1.5);
  EXPECT_EQ(code_of(f.req("status", {{"verbose", true}})), -32602);
}

TEST(PanelRpc, InfoAndMeshDescribeTheSculpture) {
  Fixture f;
  const json i = f.req("info").at("result");
  EXPECT_EQ(i.at("joints").at(0).at("gain_max"), 1.5);
  EXPECT_EQ(i.at("keypoints").size(), 2u);
  const json m = f.req("mesh").at("result");
  EXPECT_EQ(m.at("fore").at("triangles").at(0), json({0, 1, 2}));
}

TEST(PanelRpc, SetWithWrongTypesOrOutOfRangeChangesNothing) {
  Fixture f;
  const PanelControls before = f.controls;
  const std::vector<json> bad = {
      {{"speed", "fast"}},
      {{"speed", 1.5}},
      {{"speed", -0.1}},
      {{"tempo", 3.5}},
      {{"tempo", true}},
      {{"drive", "warp"}},
      {{"gain", {{"left_fore_flap", 1.6}}}},  // above its configured gain
      {{"gain", {{"left_fore_flap", -0.1}}}},
      {{"gain", {{"wing", 1.0}}}},  // no such joint
      {{"gain", 1.0}},
      {{"cue", "dance"}},
      {{"cue", "keypoint"}},                   // without its keypoint
      {{"cue", "keypoint"}, {"keypoint", 3}},  // there are two
      {{"keypoint", 1}},
      {{"speed", 0.5}, {"drive", "auto"}},
      {{"speed", 0.5}, {"tempo", 9}},  // one bad value spoils the whole request
      {{"warp", 9}},
      json::object(),
      json::array({1, 2}),
  };
  for (const json& p : bad) {
    EXPECT_EQ(code_of(f.req("set", p)), -32602) << p.dump();
    EXPECT_FALSE(f.changed) << p.dump();
  }
  EXPECT_EQ(f.controls.serial, before.serial);
  EXPECT_FALSE(f.controls.show.levels.speed.has_value());
  EXPECT_EQ(f.controls.show.levels.tempo, 1.0);
  EXPECT_EQ(f.controls.gain[0], 1.5);
  // NaN and infinity are no JSON numbers at all: a parse error.
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":"set","params":{"speed":NaN},"id":1})")), -32700);
  EXPECT_EQ(code_of(f.call(R"({"jsonrpc":"2.0","method":"set","params":{"tempo":1e999},"id":1})")), -32700);
  EXPECT_FALSE(f.changed);
}

TEST(PanelRpc, SetChangesWhatItNamesAndCountsEachChange) {
  Fixture f;
  json r = f.req("set", {{"speed", 0.8}, {"tempo", 1.25}});
  EXPECT_TRUE(f.changed);
  EXPECT_EQ(r.at("result").at("drive"), "manual");
  EXPECT_EQ(r.at("result").at("after_tick"), 42);
  EXPECT_EQ(f.controls.show.levels.speed, 0.8);
  EXPECT_EQ(f.controls.show.levels.tempo, 1.25);
  f.req("set", {{"drive", "auto"}});
  EXPECT_FALSE(f.controls.show.levels.speed.has_value());
  f.req("set", {{"drive", "manual"}});  // back to the last manual speed
  EXPECT_EQ(f.controls.show.levels.speed, 0.8);
  f.req("set", {{"speed", nullptr}});
  EXPECT_FALSE(f.controls.show.levels.speed.has_value());
  const std::uint32_t g = f.controls.gain_serial;
  f.req("set", {{"gain", {{"abdomen", 0.25}}}});
  EXPECT_EQ(f.controls.gain[1], 0.25);
  EXPECT_EQ(f.controls.gain[0], 1.5);
  EXPECT_EQ(f.controls.gain_serial, g + 1);
  const std::uint32_t c = f.controls.show.cue_serial;
  f.req("set", {{"cue", "keypoint"}, {"keypoint", 2}});
  EXPECT_EQ(f.controls.show.cue, papilio::show::Cue::path);
  EXPECT_EQ(f.controls.show.cue_arg, 1);  // counted from 1 on the wire, from 0 for the model
  EXPECT_EQ(f.controls.show.cue_serial, c + 1);
  f.req("set", {{"cue", "stop"}});
  EXPECT_EQ(f.controls.show.cue, papilio::show::Cue::stop);
  EXPECT_EQ(f.controls.serial, 7u);
}

TEST(PanelRpc, AFrameOverTheLimitIsRefusedAndClosesTheConnection) {
  Fixture f;
  bool close = false;
  const std::string big = R"({"jsonrpc":"2.0","method":"status","id":1,"pad":")" + std::string(5000, 'x') + "\"}";
  const json r = f.call(big, &close);
  EXPECT_EQ(code_of(r), -32000);
  EXPECT_TRUE(close);
  f.call(R"({"jsonrpc":"2.0","method":"status","id":1})", &close);
  EXPECT_FALSE(close);
}

TEST(PanelRpc, AThousandSubscribesAndUnsubscribesLeaveOneSubscriptionOrNone) {
  Fixture f;
  for (int i = 0; i < 1000; ++i) {
    const json s = f.req("subscribe", {{"objects", {"angles", "joints"}}, {"rate_hz", 20}}, i);
    ASSERT_EQ(s.at("result").at("subscription"), i + 1) << i;
    EXPECT_EQ(f.session.sub.last_tick, 98);  // from the newest sample on
    const json u = f.req("unsubscribe", nullptr, i);
    ASSERT_EQ(u.at("result").at("unsubscribed"), i + 1);
    EXPECT_FALSE(f.session.sub.active);
    f.now_ns += 10'000'000;  // 100 pairs a second: inside the request budget
  }
  EXPECT_EQ(f.session.errors, 0u);
  EXPECT_EQ(f.req("unsubscribe").at("result").at("unsubscribed"), nullptr);
  const json s = f.req("subscribe", {{"objects", {"status"}}, {"rate_hz", 30}});
  EXPECT_TRUE(f.session.sub.active);
  EXPECT_EQ(f.session.sub.objects, static_cast<std::uint32_t>(kStatus));
  EXPECT_EQ(s.at("result").at("rate_hz"), 30.0);
}

TEST(PanelRpc, ASubscriptionIsCheckedWhole) {
  Fixture f;
  EXPECT_EQ(code_of(f.req("subscribe", {{"objects", {"angles"}}, {"rate_hz", 31}})), -32602);  // over 30 Hz
  EXPECT_EQ(code_of(f.req("subscribe", {{"objects", {"angles"}}, {"rate_hz", 0}})), -32602);
  EXPECT_EQ(code_of(f.req("subscribe", {{"objects", {"everything"}}})), -32602);
  EXPECT_EQ(code_of(f.req("subscribe", {{"objects", json::array()}})), -32602);
  EXPECT_EQ(code_of(f.req("subscribe", {{"rate_hz", 10}})), -32602);
  EXPECT_EQ(code_of(f.req("subscribe", {{"objects", "angles"}})), -32602);
  EXPECT_FALSE(f.session.sub.active);
}

TEST(PanelRpc, ABatchGetsAReplyPerRequestAndNoneForNotifications) {
  Fixture f;
  const json r = f.call(R"([{"jsonrpc":"2.0","method":"status","id":1},{"jsonrpc":"2.0","method":"estop"},
                            {"jsonrpc":"2.0","method":"nope","id":"x"},7])");
  ASSERT_TRUE(r.is_array());
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0].at("id"), 1);
  EXPECT_EQ(code_of(r[1]), -32601);
  EXPECT_EQ(r[1].at("id"), "x");
  EXPECT_EQ(code_of(r[2]), -32600);
  EXPECT_EQ(f.controls.show.estop_serial, 1u);  // the notification was acted on
  EXPECT_EQ(code_of(f.call("[]")), -32600);
  json many = json::array();
  for (int i = 0; i < 33; ++i) many.push_back({{"jsonrpc", "2.0"}, {"method", "status"}, {"id", i}});
  EXPECT_EQ(code_of(f.call(many.dump())), -32600);
  // Notifications alone get no reply at all.
  EXPECT_TRUE(f.call(R"({"jsonrpc":"2.0","method":"status"})").is_null());
}

TEST(PanelRpc, AFloodSpendsTheBudgetThenIsToldThenClosed) {
  Fixture f;
  int refused = 0;
  bool close = false;
  for (int i = 0; i < 3000 && !close; ++i) {
    const json r = f.call(R"({"jsonrpc":"2.0","method":"status","id":1})", &close);
    if (r.contains("error")) {
      EXPECT_EQ(code_of(r), -32002);
      ++refused;
    }
  }
  EXPECT_EQ(refused, 1001);  // after the burst of 1200, in no time at all
  EXPECT_TRUE(close);
  // Time refills it.
  Fixture g;
  for (int i = 0; i < 1200; ++i) g.call(R"({"jsonrpc":"2.0","method":"status","id":1})");
  EXPECT_EQ(code_of(g.call(R"({"jsonrpc":"2.0","method":"status","id":1})")), -32002);
  g.now_ns += 1'000'000'000;
  EXPECT_TRUE(g.call(R"({"jsonrpc":"2.0","method":"status","id":1})").contains("result"));
}

TEST(PanelRpc, AnUpdateCarriesTheObjectsAskedForSpreadOverItsSamples) {
  Fixture f;
  f.req("subscribe", {{"objects", {"angles", "joints"}}, {"rate_hz", 20}});
  std::vector<control::TickSample> samples(40);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    samples[i].tick = static_cast<std::int64_t>(i);
    samples[i].joints = 2;
    samples[i].cmd_deg[0] = static_cast<double>(i);
    samples[i].fb_deg[1] = std::numeric_limits<double>::quiet_NaN();
  }
  const json u = json::parse(format_update(f.session.sub, samples, f.status, f.model, f.counters, 0, 0));
  EXPECT_EQ(u.at("method"), "notify_update");
  const json& rows = u.at("params").at("samples");
  ASSERT_EQ(rows.size(), kMaxSamplesPerPush);
  EXPECT_EQ(rows.front().at("tick"), 0);
  EXPECT_EQ(rows.back().at("tick"), 39);  // the newest always last
  EXPECT_EQ(u.at("params").at("skipped"), 40 - kMaxSamplesPerPush);
  EXPECT_TRUE(rows[0].at("fb").at(1).is_null());  // no feedback: null, not NaN
  EXPECT_FALSE(rows[0].contains("pos"));
  EXPECT_FALSE(u.at("params").contains("status"));
  Subscription none;
  EXPECT_TRUE(format_update(none, samples, f.status, f.model, f.counters, 0, 0).empty());
}

// A flock's update: with `position` asked for, every butterfly where it is now, in info's order.
TEST(PanelRpc, AFlocksUpdateCarriesEveryButterflysPositionWithThePositionAskedFor) {
  Fixture f;
  f.model.butterflies = {"b01", "b02", "b03"};
  const std::vector<std::array<double, 3>> flock{{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  std::vector<control::TickSample> samples(2);
  samples[1].tick = 1;
  EXPECT_EQ(f.req("info").at("result").at("butterflies"), json({"b01", "b02", "b03"}));
  f.req("subscribe", {{"objects", {"angles"}}, {"rate_hz", 20}});
  json u = json::parse(format_update(f.session.sub, samples, f.status, f.model, f.counters, 0, 0, flock));
  EXPECT_FALSE(u.at("params").contains("flock")) << "not without position";
  f.req("subscribe", {{"objects", {"position"}}, {"rate_hz", 20}});
  u = json::parse(format_update(f.session.sub, samples, f.status, f.model, f.counters, 0, 0, flock));
  ASSERT_TRUE(u.at("params").contains("flock"));
  EXPECT_EQ(u.at("params").at("flock"), json({{1.0, 2.0, 3.0}, {4.0, 5.0, 6.0}, {7.0, 8.0, 9.0}}));
  u = json::parse(format_update(f.session.sub, samples, f.status, f.model, f.counters, 0, 0));
  EXPECT_FALSE(u.at("params").contains("flock")) << "one butterfly: no flock";
}

// ---- [panel] ----------------------------------------------------------------------------------

PanelSettings read(const std::string& text) {
  const toml::table root = papilio::configfile::parse_toml(text, "panel.toml");
  papilio::configfile::ConfigSection top("panel.toml", "", &root, 1);
  PanelSettings s;
  if (auto c = top.section("panel")) read_panel(*c, s);
  return s;
}

std::string error_of(const std::string& text) {
  try {
    read(text);
  } catch (const papilio::configfile::ConfigError& e) {
    return e.key() + ": " + e.what();
  }
  return "no error";
}

std::filesystem::path token_file(const std::string& name, const std::string& text, unsigned mode) {
  const auto p = std::filesystem::temp_directory_path() / fmt::format("papilio-panel-{}-{}", getpid(), name);
  std::ofstream(p) << text;
  chmod(p.c_str(), mode);
  return p;
}

TEST(PanelSettings, OffUnlessConfiguredAndLoopbackNeedsNoToken) {
  EXPECT_FALSE(read("").enabled);
  EXPECT_NE(describe(read("")).find("nothing listens"), std::string::npos);
  const PanelSettings s = read("[panel]\nlisten = \"127.0.0.1:8080\"\n");
  EXPECT_TRUE(s.enabled);
  EXPECT_TRUE(s.loopback);
  EXPECT_EQ(s.port, 8080);
  EXPECT_TRUE(s.token.empty());
  EXPECT_EQ(s.max_clients, 4);
}

TEST(PanelSettings, EveryErrorNamesTheKeyAndAFix) {
  const std::string missing = error_of("[panel]\nmax_clients = 2\n");
  EXPECT_NE(missing.find("panel.listen: panel.toml:1: [panel] listen: is missing"), std::string::npos) << missing;
  EXPECT_NE(missing.find("Fix: listen = \"127.0.0.1:8080\""), std::string::npos) << missing;
  for (const char* bad : {"localhost:80", "127.0.0.1", "127.0.0.1:http", "127.0.0.1:70000", "::1:80"})
    EXPECT_NE(error_of(fmt::format("[panel]\nlisten = \"{}\"\n", bad)).find("Fix: e.g. listen"), std::string::npos)
        << bad;
  const std::string open = error_of("[panel]\nlisten = \"10.0.0.20:8080\"\n");
  EXPECT_NE(open.find("token_file:"), std::string::npos) << open;
  EXPECT_NE(open.find("Fix: token_file ="), std::string::npos) << open;
  EXPECT_NE(error_of("[panel]\nlisten = \"127.0.0.1:1\"\nmax_clients = 99\n").find("max_clients"), std::string::npos);
  EXPECT_NE(error_of("[panel]\nlisten = \"127.0.0.1:1\"\nmax_rate_hz = 60\n").find("max_rate_hz"), std::string::npos);
  EXPECT_NE(error_of("[panel]\nlisten = \"127.0.0.1:1\"\nlistne = 1\n").find("did you mean \"listen\""),
            std::string::npos);
}

TEST(PanelSettings, ANetworkAddressTakesATokenOnlyItsUserCanRead) {
  const auto good = token_file("good", "abcdefghijklmnopqrstuvwx\n", 0600);
  const PanelSettings s =
      read(fmt::format("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"{}\"\n", good.string()));
  EXPECT_FALSE(s.loopback);
  EXPECT_EQ(s.token, "abcdefghijklmnopqrstuvwx");  // the newline is not the token's
  EXPECT_NE(describe(s).find("reachable from the network"), std::string::npos);

  const auto wide = token_file("wide", "abcdefghijklmnopqrstuvwx\n", 0640);
  const std::string e1 =
      error_of(fmt::format("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"{}\"\n", wide.string()));
  EXPECT_NE(e1.find("mode 640"), std::string::npos) << e1;
  EXPECT_NE(e1.find("Fix: `chown` it to that user and `chmod 600"), std::string::npos) << e1;

  const auto shorty = token_file("short", "abc\n", 0600);
  EXPECT_NE(error_of(fmt::format("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"{}\"\n", shorty.string()))
                .find("needs 16 to 256"),
            std::string::npos);
  const auto spaced = token_file("spaced", "abcdefgh ijklmnopqrstu\n", 0600);
  EXPECT_NE(error_of(fmt::format("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"{}\"\n", spaced.string()))
                .find("holds a space"),
            std::string::npos);
  EXPECT_NE(error_of("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"/nonexistent/token\"\n")
                .find("cannot open \"/nonexistent/token\""),
            std::string::npos);
  // A link is not followed: its target's mode is not what was checked.
  const auto link = std::filesystem::temp_directory_path() / fmt::format("papilio-panel-{}-link", getpid());
  std::filesystem::remove(link);
  std::filesystem::create_symlink(good, link);
  EXPECT_NE(error_of(fmt::format("[panel]\nlisten = \"10.0.0.20:8080\"\ntoken_file = \"{}\"\n", link.string()))
                .find("cannot open"),
            std::string::npos);
  for (const auto& p : {good, wide, shorty, spaced, link}) std::filesystem::remove(p);
}

}  // namespace
