#include "papilio/panel/rpc.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

namespace papilio::panel {

namespace {

using nlohmann::json;

const char* message_of(RpcError e) {
  switch (e) {
    case RpcError::parse_error: return "parse error: the frame is not JSON";
    case RpcError::invalid_request: return "invalid request";
    case RpcError::method_not_found: return "method not found";
    case RpcError::invalid_params: return "invalid params";
    case RpcError::internal_error: return "internal error";
    case RpcError::frame_too_large: return "frame too large";
    case RpcError::remote_reset: return "a reset is never remote";
    case RpcError::too_many_requests: return "too many requests";
  }
  return "error";
}

/// A method's failure: its code and what to tell the client.
struct Failure {
  RpcError code;
  std::string detail;
};

json error_reply(const json& id, RpcError code, const std::string& detail) {
  json e = {{"code", static_cast<int>(code)}, {"message", message_of(code)}};
  if (!detail.empty()) e["data"] = detail;
  return {{"jsonrpc", "2.0"}, {"error", std::move(e)}, {"id", id}};
}

// The deepest nesting of brackets outside strings: refused before parsing, so no input can make
// the parser or the value's destructor recurse deeply.
int nesting_depth(std::string_view s) {
  int depth = 0, worst = 0;
  bool in_string = false, escaped = false;
  for (const char c : s) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      worst = std::max(worst, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return worst;
}

double us(std::int64_t ns) { return static_cast<double>(ns) * 1e-3; }

json bus_json(const PanelModel& m, int b, const hal::BusHealth& h) {
  const auto i = static_cast<std::size_t>(b);
  return {{"name", i < m.bus_names.size() ? m.bus_names[i] : std::string("?")},
          {"type", i < m.bus_types.size() ? m.bus_types[i] : std::string("?")},
          {"frames_ok", h.frames_ok},
          {"frames_written", h.frames_written},
          {"timeouts", h.timeouts},
          {"io_errors", h.io_errors},
          {"protocol_errors", h.protocol_errors},
          {"reconnects", h.reconnects},
          {"dropped_frames", h.dropped_frames},
          {"outputs_lost", h.outputs_lost},
          {"stop_faults", h.stop_faults},
          {"failing_for_s", static_cast<double>(h.failing_for_ns) * 1e-9},
          {"healthy", h.failing_for_ns == 0}};
}

json controls_json(const PanelControls& c, const PanelModel& m) {
  json gains = json::object();
  for (std::size_t j = 0; j < m.joints.size() && j < static_cast<std::size_t>(c.joints); ++j)
    gains[m.joints[j].name] = c.gain[j];
  const auto& l = c.show.levels;
  return {{"drive", l.speed ? "manual" : "auto"},
          {"speed", l.speed ? json(*l.speed) : json(nullptr)},
          {"tempo", l.tempo ? json(*l.tempo) : json(nullptr)},
          {"gain", std::move(gains)}};
}

json status_json(const PanelStatus& s, const PanelModel& m, const PanelCounters& k, const PanelControls* controls,
                 std::int64_t now_ns, std::int64_t started_ns) {
  json buses = json::array();
  for (int b = 0; b < s.buses && b < kPanelBuses; ++b)
    buses.push_back(bus_json(m, b, s.bus[static_cast<std::size_t>(b)]));
  json gains = json::array();
  for (int j = 0; j < s.joints; ++j) gains.push_back(s.gain[static_cast<std::size_t>(j)]);
  json out = {{"state", std::string(control::to_string(s.state))},
              {"reason", std::string(control::to_string(s.reason))},
              {"estop_latched", s.state == control::SafetyState::estop},
              {"estops", s.estops},
              {"refused_resets", s.refused_resets},
              {"power", s.power},
              {"tick", s.tick},
              {"loop_s", s.loop_s},
              {"uptime_s", static_cast<double>(now_ns - started_ns) * 1e-9},
              {"overruns", s.overruns},
              {"guard_clips", s.guard_clips},
              {"lateness_p99_us", us(s.lateness_p99_ns)},
              {"lateness_max_us", us(s.lateness_max_ns)},
              {"work_p99_us", us(s.work_p99_ns)},
              {"buses", std::move(buses)},
              {"bus_count", s.buses},
              {"gain", std::move(gains)},
              {"panel",
               {{"clients", k.clients},
                {"connections", k.connections},
                {"refused_connections", k.refused_connections},
                {"dropped_clients", k.dropped_clients},
                {"frames_too_large", k.frames_too_large},
                {"samples", k.samples}}}};
  if (controls) out["controls"] = controls_json(*controls, m);
  return out;
}

json info_json(const PanelModel& m) {
  json joints = json::array();
  for (const auto& j : m.joints)
    joints.push_back({{"name", j.name},
                      {"angle", j.angle},
                      {"side", j.side},
                      {"gain_max", j.gain_max},
                      {"min_deg", j.min_deg},
                      {"max_deg", j.max_deg}});
  return {{"version", m.version},
          {"config", m.config},
          {"species", m.species},
          {"period_s", m.period_s},
          {"lockstep", m.lockstep},
          {"angles", {"beta", "gamma", "zeta", "psi", "phi"}},
          {"buses", m.bus_names},
          {"joints", std::move(joints)},
          {"keypoints", m.keypoints},
          {"path", m.path},
          {"butterflies", m.butterflies},
          {"cues", {"wake", "rest", "flee", "stop", "keypoint"}},
          {"objects", {"angles", "joints", "position", "limiter", "status"}},
          {"limits", {{"speed", {0.0, 1.0}}, {"tempo", {0.0, 3.0}}, {"rate_hz", {1.0, 30.0}}}}};
}

// A finite number in [lo, hi], or the failure that says which field and why.
bool number_in(const json& v, const char* field, double lo, double hi, double& out, Failure& f) {
  if (!v.is_number()) {
    f = {RpcError::invalid_params, std::string(field) + ": expected a number"};
    return false;
  }
  out = v.get<double>();
  if (!std::isfinite(out) || out < lo || out > hi) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s: %g is outside %g..%g", field, out, lo, hi);
    f = {RpcError::invalid_params, buf};
    return false;
  }
  return true;
}

bool subscribe(const json& p, Session& session, RpcContext& ctx, json& result, Failure& f) {
  if (!p.is_object()) {
    f = {RpcError::invalid_params, "params: expected an object {\"objects\": [...], \"rate_hz\": 20}"};
    return false;
  }
  std::uint32_t objects = 0;
  double rate = std::min(10.0, ctx.max_rate_hz);
  for (const auto& [key, v] : p.items()) {
    if (key == "objects") {
      if (!v.is_array() || v.empty()) {
        f = {RpcError::invalid_params, "objects: expected a list, e.g. [\"angles\", \"joints\"]"};
        return false;
      }
      for (const json& o : v) {
        const std::string name = o.is_string() ? o.get<std::string>() : std::string();
        static constexpr std::pair<const char*, std::uint32_t> kNames[] = {{"angles", kAngles},
                                                                           {"joints", kJoints},
                                                                           {"position", kPosition},
                                                                           {"limiter", kLimiter},
                                                                           {"status", kStatus}};
        const auto* hit =
            std::find_if(std::begin(kNames), std::end(kNames), [&](const auto& n) { return name == n.first; });
        if (hit == std::end(kNames)) {
          f = {RpcError::invalid_params,
               "objects: " + o.dump() + " is not one of angles, joints, position, limiter, status"};
          return false;
        }
        objects |= hit->second;
      }
    } else if (key == "rate_hz") {
      if (!number_in(v, "rate_hz", 1.0, ctx.max_rate_hz, rate, f)) return false;
    } else {
      f = {RpcError::invalid_params, "unknown param \"" + key + "\" (objects, rate_hz)"};
      return false;
    }
  }
  if (objects == 0) {
    f = {RpcError::invalid_params, "objects: missing, e.g. [\"angles\", \"joints\"]"};
    return false;
  }
  Subscription& s = session.sub;
  s.active = true;
  s.objects = objects;
  s.rate_hz = rate;
  s.next_ns = 0;
  s.last_tick = ctx.newest_tick - 1;  // from the newest sample on, not the server's whole history
  s.id = session.next_subscription++;
  result = {{"subscription", s.id}, {"rate_hz", rate}};
  return true;
}

bool set(const json& p, RpcContext& ctx, json& result, Failure& f) {
  if (!p.is_object() || p.empty()) {
    f = {RpcError::invalid_params, "params: expected an object of speed, drive, tempo, gain, cue, keypoint"};
    return false;
  }
  // Everything is checked before anything changes: a request is taken whole or not at all.
  PanelControls next = ctx.controls;
  auto& levels = next.show.levels;
  std::optional<std::string> drive, cue;
  std::optional<double> speed;
  bool speed_null = false;
  std::optional<long> keypoint;
  for (const auto& [key, v] : p.items()) {
    if (key == "speed") {
      if (v.is_null()) {
        speed_null = true;
      } else {
        double x = 0;
        if (!number_in(v, "speed", 0.0, 1.0, x, f)) return false;
        speed = x;
      }
    } else if (key == "drive") {
      if (!v.is_string() || (v != "manual" && v != "auto")) {
        f = {RpcError::invalid_params, "drive: expected \"manual\" or \"auto\""};
        return false;
      }
      drive = v.get<std::string>();
    } else if (key == "tempo") {
      double x = 0;
      if (!number_in(v, "tempo", 0.0, 3.0, x, f)) return false;
      levels.tempo = x;
    } else if (key == "gain") {
      if (!v.is_object() || v.empty()) {
        f = {RpcError::invalid_params,
             "gain: expected an object of joint names and gains, e.g. {\"left_fore_flap\": 0.8}"};
        return false;
      }
      for (const auto& item : v.items()) {
        // Not a structured binding: clang 14 (the fuzz build) cannot capture one in a lambda.
        const std::string& name = item.key();
        const json& g = item.value();
        const auto it = std::find_if(ctx.model.joints.begin(), ctx.model.joints.end(),
                                     [&](const auto& j) { return j.name == name; });
        if (it == ctx.model.joints.end()) {
          f = {RpcError::invalid_params, "gain: no joint named \"" + name + "\""};
          return false;
        }
        const auto j = static_cast<std::size_t>(it - ctx.model.joints.begin());
        double x = 0;
        // Up to the configured gain: the limiter's envelope was sized for it ([[joint]] gain).
        if (!number_in(g, ("gain." + name).c_str(), 0.0, it->gain_max, x, f)) return false;
        if (j < next.gain.size()) next.gain[j] = x;
      }
      ++next.gain_serial;
    } else if (key == "cue") {
      if (!v.is_string() || (v != "wake" && v != "rest" && v != "flee" && v != "stop" && v != "keypoint")) {
        f = {RpcError::invalid_params, "cue: expected one of wake, rest, flee, stop, keypoint"};
        return false;
      }
      cue = v.get<std::string>();
    } else if (key == "keypoint") {
      if (!v.is_number_integer() || v.get<long long>() < 1 ||
          v.get<long long>() > static_cast<long long>(ctx.model.keypoints.size())) {
        f = {RpcError::invalid_params,
             "keypoint: expected a whole number from 1 to " + std::to_string(ctx.model.keypoints.size())};
        return false;
      }
      keypoint = static_cast<long>(v.get<long long>());
    } else {
      f = {RpcError::invalid_params, "unknown param \"" + key + "\" (speed, drive, tempo, gain, cue, keypoint)"};
      return false;
    }
  }
  if (speed && drive == "auto") {
    f = {RpcError::invalid_params, "speed with drive \"auto\": a speed is manual drive"};
    return false;
  }
  if ((cue == "keypoint") != keypoint.has_value()) {
    f = {RpcError::invalid_params, "cue \"keypoint\" goes with keypoint: N (and keypoint with it)"};
    return false;
  }
  if (speed) {
    levels.speed = *speed;
    next.manual_speed = *speed;
  } else if (speed_null || drive == "auto") {
    levels.speed.reset();
  } else if (drive == "manual" && !levels.speed) {
    levels.speed = next.manual_speed;
  }
  if (cue) {
    show::Cue c = show::Cue::none;
    if (*cue == "wake") c = show::Cue::wake;
    else if (*cue == "rest") c = show::Cue::rest;
    else if (*cue == "flee") c = show::Cue::flee;
    else if (*cue == "stop") c = show::Cue::stop;
    else c = show::Cue::path;
    next.show.cue = c;
    next.show.cue_arg = keypoint ? static_cast<std::uint8_t>(std::min(*keypoint - 1, 255L)) : 0;
    ++next.show.cue_serial;
  }
  ++next.serial;
  ctx.controls = next;
  ctx.controls_changed = true;
  result = controls_json(next, ctx.model);
  result["takes_effect"] = "at the next tick";
  result["after_tick"] = ctx.status.tick;
  return true;
}

// One request object (already parsed). Returns the reply, or null for a notification.
json handle_one(const json& req, Session& session, RpcContext& ctx) {
  if (!req.is_object()) return error_reply(nullptr, RpcError::invalid_request, "a request is an object");
  const auto id_it = req.find("id");
  const bool notification = id_it == req.end();
  json id = notification ? json(nullptr) : *id_it;
  if (!notification && !id.is_null() && !id.is_string() && !id.is_number_integer())
    return error_reply(nullptr, RpcError::invalid_request, "id: a string or a whole number");
  const auto v = req.find("jsonrpc");
  const auto m = req.find("method");
  if (v == req.end() || *v != "2.0") return error_reply(id, RpcError::invalid_request, "jsonrpc: must be \"2.0\"");
  if (m == req.end() || !m->is_string()) return error_reply(id, RpcError::invalid_request, "method: a string");
  for (const auto& [key, ignored] : req.items()) {
    (void)ignored;
    if (key != "jsonrpc" && key != "method" && key != "params" && key != "id")
      return error_reply(id, RpcError::invalid_request, "unknown member \"" + key + "\"");
  }
  const auto p_it = req.find("params");
  const json params = p_it == req.end() ? json::object() : *p_it;
  if (!params.is_object() && !params.is_array())
    return error_reply(id, RpcError::invalid_request, "params: an object or a list");
  const std::string method = m->get<std::string>();
  json result;
  Failure f{RpcError::internal_error, ""};
  bool ok = true;
  const bool no_params = params.empty();
  if (method == "status") {
    if (!no_params) ok = false, f = {RpcError::invalid_params, "status takes no params"};
    else result = status_json(ctx.status, ctx.model, ctx.counters, &ctx.controls, ctx.now_ns, ctx.started_ns);
  } else if (method == "info") {
    if (!no_params) ok = false, f = {RpcError::invalid_params, "info takes no params"};
    else result = info_json(ctx.model);
  } else if (method == "mesh") {
    if (!no_params) ok = false, f = {RpcError::invalid_params, "mesh takes no params"};
    else result = json::parse(ctx.model.mesh_json, nullptr, false);
  } else if (method == "subscribe") {
    ok = subscribe(params, session, ctx, result, f);
  } else if (method == "unsubscribe") {
    if (!no_params) {
      ok = false, f = {RpcError::invalid_params, "unsubscribe takes no params"};
    } else {
      result = {{"unsubscribed", session.sub.active ? json(session.sub.id) : json(nullptr)}};
      session.sub = Subscription{};
    }
  } else if (method == "set") {
    ok = set(params, ctx, result, f);
  } else if (method == "estop") {
    if (!no_params) {
      ok = false, f = {RpcError::invalid_params, "estop takes no params"};
    } else {
      // One-shot, as OSC's /papilio/estop: ShowDriver latches the supervisor's e-stop at the next
      // tick. Nothing here can undo it.
      ++ctx.controls.show.estop_serial;
      ++ctx.controls.serial;
      ctx.controls_changed = true;
      result = {{"estop", "latched at the next tick"},
                {"reset", "local only: the reset button, SIGUSR2 (systemctl kill -s USR2 papilio) or the sim's reset"}};
    }
  } else if (method == "reset") {
    ok = false,
    f = {RpcError::remote_reset, "reset the e-stop at the sculpture: its reset button, or SIGUSR2 on this board"};
  } else {
    ok = false, f = {RpcError::method_not_found,
                     "\"" + method + "\": the methods are status, info, mesh, subscribe, unsubscribe, set, estop"};
  }
  if (!ok) ++session.errors;
  if (notification) return nullptr;
  if (!ok) return error_reply(id, f.code, f.detail);
  return {{"jsonrpc", "2.0"}, {"result", std::move(result)}, {"id", id}};
}

// The token bucket: false when the session has spent its requests.
bool spend(Session& s, std::int64_t now_ns, std::size_t n) {
  if (!s.budget_started) {
    s.budget_started = true;
    s.budget = kRequestBurst;
    s.budget_ns = now_ns;
  }
  const double dt = std::max<std::int64_t>(0, now_ns - s.budget_ns) * 1e-9;
  s.budget = std::min(kRequestBurst, s.budget + dt * kRequestsPerSecond);
  s.budget_ns = now_ns;
  if (s.budget < static_cast<double>(n)) return false;
  s.budget -= static_cast<double>(n);
  return true;
}

}  // namespace

Reply handle_frame(std::string_view frame, Session& session, RpcContext& ctx) {
  ++session.requests;
  const auto dump = [](const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); };
  if (frame.size() > static_cast<std::size_t>(ctx.max_frame_bytes)) {
    ++session.errors;
    return {dump(error_reply(nullptr, RpcError::frame_too_large,
                             std::to_string(frame.size()) + " bytes; at most " + std::to_string(ctx.max_frame_bytes))),
            true};
  }
  if (nesting_depth(frame) > kMaxDepth) {
    ++session.errors;
    return {dump(error_reply(nullptr, RpcError::invalid_request,
                             "nested deeper than " + std::to_string(kMaxDepth) + " levels")),
            false};
  }
  json req = json::parse(frame, nullptr, false);
  if (req.is_discarded()) {
    ++session.errors;
    return {dump(error_reply(nullptr, RpcError::parse_error, "")), false};
  }
  const std::size_t n = req.is_array() ? std::max<std::size_t>(1, req.size()) : 1;
  if (!spend(session, ctx.now_ns, n)) {
    ++session.refused;
    // A client that keeps flooding after being told is closed: it is not a panel.
    const bool close = session.refused > 1000;
    return {dump(error_reply(nullptr, RpcError::too_many_requests, "at most 300 a second after a burst")), close};
  }
  if (req.is_array()) {
    if (req.empty() || req.size() > kMaxBatch) {
      ++session.errors;
      return {dump(error_reply(nullptr, RpcError::invalid_request,
                               "a batch holds 1 to " + std::to_string(kMaxBatch) + " requests")),
              false};
    }
    json out = json::array();
    for (const json& r : req) {
      json one = handle_one(r, session, ctx);
      if (!one.is_null()) out.push_back(std::move(one));
    }
    return {out.empty() ? std::string() : dump(out), false};
  }
  json one = handle_one(req, session, ctx);
  return {one.is_null() ? std::string() : dump(one), false};
}

std::string format_update(const Subscription& sub, std::span<const control::TickSample> samples,
                          const PanelStatus& status, const PanelModel& model, const PanelCounters& counters,
                          std::int64_t now_ns, std::int64_t started_ns, std::span<const std::array<double, 3>> flock) {
  if (!sub.active || (samples.empty() && (sub.objects & kStatus) == 0)) return {};
  json rows = json::array();
  const std::size_t n = samples.size();
  const std::size_t keep = std::min(n, kMaxSamplesPerPush);
  for (std::size_t k = 0; k < keep; ++k) {
    // Evenly spread, the newest always last.
    const std::size_t i = keep == n ? k : (n - 1) - (keep - 1 - k) * (n - 1) / std::max<std::size_t>(1, keep - 1);
    const control::TickSample& s = samples[i];
    json r = {{"tick", s.tick}, {"t", s.t_s}, {"state", std::string(control::to_string(s.state))}};
    if (sub.objects & kAngles) {
      r["angles"] = s.angles_deg;
      r["flap_hz"] = s.flap_hz;
    }
    if (sub.objects & kJoints) {
      json cmd = json::array(), fb = json::array();
      for (int j = 0; j < s.joints && j < control::kMaxJoints; ++j) {
        cmd.push_back(s.cmd_deg[static_cast<std::size_t>(j)]);
        const double f = s.fb_deg[static_cast<std::size_t>(j)];
        fb.push_back(std::isfinite(f) ? json(f) : json(nullptr));
      }
      r["cmd"] = std::move(cmd);
      r["fb"] = std::move(fb);
    }
    if (sub.objects & kPosition) {
      r["pos"] = {s.position.x(), s.position.y(), s.position.z()};
      r["target"] = {s.target.x(), s.target.y(), s.target.z()};
      r["speed"] = s.velocity.norm();
      r["heading"] = s.heading_deg;
      r["keypoint"] = s.keypoint;
    }
    if (sub.objects & kLimiter) {
      r["amp_scale"] = s.amp_scale;
      r["tempo_scale"] = s.tempo_scale;
    }
    rows.push_back(std::move(r));
  }
  json params = {{"subscription", sub.id}, {"samples", std::move(rows)}, {"skipped", n - keep}};
  if ((sub.objects & kPosition) && !flock.empty() && n > 0) {
    json where = json::array();
    for (const auto& p : flock) where.push_back(p);
    params["flock"] = std::move(where);
  }
  if (sub.objects & kStatus) params["status"] = status_json(status, model, counters, nullptr, now_ns, started_ns);
  const json note = {{"jsonrpc", "2.0"}, {"method", "notify_update"}, {"params", std::move(params)}};
  return note.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string mesh_json(std::span<const std::array<double, 2>> fore_vertices,
                      std::span<const std::array<int, 3>> fore_triangles,
                      std::span<const std::array<double, 2>> hind_vertices,
                      std::span<const std::array<int, 3>> hind_triangles, std::array<double, 3> fore_root,
                      std::array<double, 3> hind_root) {
  const auto wing = [](auto v, auto t) {
    json verts = json::array(), tris = json::array();
    for (const auto& p : v) verts.push_back({p[0], p[1]});
    for (const auto& x : t) tris.push_back({x[0], x[1], x[2]});
    return json{{"vertices", std::move(verts)}, {"triangles", std::move(tris)}};
  };
  const json out = {{"frame", "each wing in its own frame: root at the origin, x to the leading edge, y along the "
                              "span (outward for a left wing); right wings mirror y"},
                    {"fore", wing(fore_vertices, fore_triangles)},
                    {"hind", wing(hind_vertices, hind_triangles)},
                    {"fore_root", fore_root},
                    {"hind_root", hind_root}};
  return out.dump();
}

}  // namespace papilio::panel
