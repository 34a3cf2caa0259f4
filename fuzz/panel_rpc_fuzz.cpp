// Fuzz target "panel_rpc": what a panel client sends on its WebSocket (docs/panel.md, "The API"),
// through papilio's JSON-RPC handling (panel::handle_frame) as the server calls it. The input is
// split at newlines into frames, all on one session, so a subscribe can meet a set, a batch an
// estop, a flood the request budget. Whatever the bytes: every reply is JSON-RPC 2.0 in valid
// JSON, the controls stay inside their bounds (speed 0..1, tempo 0..3, each gain 0..its
// configured one), the e-stop's serial only rises and nothing can reset it, and the session's
// subscription, if any, formats a valid update.
#include <cmath>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

#include "fuzz.hpp"
#include "papilio/panel/rpc.hpp"

using papilio::fuzz::require;
namespace panel = papilio::panel;
using nlohmann::json;

namespace {

void check_controls(const panel::PanelControls& c, const panel::PanelModel& m) {
  const auto& l = c.show.levels;
  require(!l.speed || (std::isfinite(*l.speed) && *l.speed >= 0.0 && *l.speed <= 1.0), "speed 0..1");
  require(!l.tempo || (std::isfinite(*l.tempo) && *l.tempo >= 0.0 && *l.tempo <= 3.0), "tempo 0..3");
  require(c.manual_speed >= 0.0 && c.manual_speed <= 1.0, "the manual speed 0..1");
  for (std::size_t j = 0; j < m.joints.size(); ++j)
    require(c.gain[j] >= 0.0 && c.gain[j] <= m.joints[j].gain_max, "each gain 0..its configured one");
  require(!l.estop && !c.show.held, "the panel never holds a level e-stop or a universe");
}

void check_reply(const std::string& text) {
  if (text.empty()) return;
  const json r = json::parse(text, nullptr, false);
  require(!r.is_discarded(), "a reply is valid JSON");
  const auto one = [](const json& x) {
    require(x.is_object() && x.value("jsonrpc", "") == "2.0", "a reply is JSON-RPC 2.0");
    require(x.contains("id"), "a reply has an id");
    require(x.contains("result") != x.contains("error"), "a result or an error, not both");
    if (x.contains("error")) require(x["error"].at("code").is_number_integer(), "an error has a code");
  };
  if (r.is_array()) {
    require(!r.empty() && r.size() <= panel::kMaxBatch, "a batch reply holds 1..32");
    for (const json& x : r) one(x);
  } else {
    one(r);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const panel::PanelModel model = [] {
    panel::PanelModel m;
    m.joints = {{"left_fore_flap", "gamma", "left", 1.5, -70, 90}, {"abdomen", "phi", "center", 1.0, -30, 30}};
    m.keypoints = {{0, 0, 1.5}, {1, 0, 1.5}, {0, 1, 1.5}};
    m.bus_names = {"servos"};
    m.bus_types = {"sim"};
    m.mesh_json = R"({"fore":{"vertices":[[0,0],[0.01,0],[0,0.02]],"triangles":[[0,1,2]]}})";
    return m;
  }();
  panel::PanelStatus status;
  status.tick = 7;
  status.buses = 1;
  panel::PanelCounters counters;
  panel::PanelControls controls;
  controls.joints = 2;
  controls.gain = {1.5, 1.0};
  controls.show.levels.tempo = 1.0;
  panel::Session session;
  std::int64_t now = 1'000'000'000;
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::uint32_t estop = 0;
  std::size_t start = 0;
  while (start <= input.size()) {
    const std::size_t nl = input.find('\n', start);
    const std::string_view frame =
        input.substr(start, nl == std::string_view::npos ? std::string_view::npos : nl - start);
    panel::RpcContext ctx{model, status, counters, controls};
    ctx.now_ns = now;
    ctx.max_frame_bytes = 2048;
    ctx.newest_tick = 7;
    const panel::Reply r = panel::handle_frame(frame, session, ctx);
    check_reply(r.text);
    check_controls(controls, model);
    require(controls.show.estop_serial >= estop, "the e-stop's serial only rises");
    estop = controls.show.estop_serial;
    if (r.close) break;
    now += 3'000'000;
    if (nl == std::string_view::npos) break;
    start = nl + 1;
  }
  if (session.sub.active) {
    require(session.sub.rate_hz >= 1.0 && session.sub.rate_hz <= 30.0, "a subscription's rate is 1..30 Hz");
    std::vector<papilio::control::TickSample> samples(3);
    for (std::size_t i = 0; i < samples.size(); ++i) samples[i].tick = 8 + static_cast<std::int64_t>(i);
    const std::string u = panel::format_update(session.sub, samples, status, model, counters, now, 0);
    require(!json::parse(u, nullptr, false).is_discarded(), "an update is valid JSON");
  }
  return 0;
}
