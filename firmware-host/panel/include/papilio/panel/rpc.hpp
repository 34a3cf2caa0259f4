#pragma once
// The panel's JSON-RPC 2.0 API (docs/panel.md, "The API"), Moonraker-style: `status`, `info`,
// `mesh`, `subscribe` / `unsubscribe`, `set` and `estop` over one WebSocket. Pure: a frame's bytes,
// the session and what the loop last told the panel go in, the reply's bytes come out, and the
// controls the client asked for are edited in place. No sockets, no clock, no threads: the server
// calls it under its lock, the fuzz target (fuzz/panel_rpc_fuzz.cpp) calls it with anything.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/control/loop.hpp"
#include "papilio/control/supervisor.hpp"
#include "papilio/hal/servo_bus.hpp"
#include "papilio/show/show_inputs.hpp"

namespace papilio::panel {

/// Buses `status` details (more are counted, not detailed).
inline constexpr int kPanelBuses = 8;

/// The loop's state at one tick, for `status` and the `status` object of a subscription. Plain
/// data, fixed size: PanelLink fills it on the loop's thread without allocating.
struct PanelStatus {
  std::int64_t tick = -1;  ///< -1: the loop has not ticked yet
  double loop_s = 0.0;
  control::SafetyState state = control::SafetyState::idle;
  control::StopReason reason = control::StopReason::none;
  int estops = 0, refused_resets = 0;
  bool power = false;
  std::int64_t overruns = 0;
  long guard_clips = 0;
  std::int64_t lateness_p99_ns = 0, lateness_max_ns = 0, work_p99_ns = 0;
  int buses = 0;
  std::array<hal::BusHealth, kPanelBuses> bus{};
  int joints = 0;
  std::array<double, control::kMaxJoints> gain{};  ///< each joint's gain now (easing to the one asked)
};

/// What does not change during a run: `info`'s and `mesh`'s answers, gathered before it.
struct PanelModel {
  struct Joint {
    std::string name, angle, side;
    double gain_max = 1.0;  ///< its configured gain: the most `set` may give it
    double min_deg = -90.0, max_deg = 90.0;
  };
  std::string version, config, species;
  double period_s = 0.01;
  std::vector<std::string> bus_names, bus_types;
  std::vector<Joint> joints;
  std::vector<std::array<double, 3>> keypoints;  ///< [target] keypoints (m)
  std::vector<std::array<double, 3>> path;       ///< path mode's curve, sampled (m); empty otherwise
  std::vector<std::string> butterflies;          ///< a flock's names, in its order (empty: one butterfly)
  bool lockstep = false;                         ///< --fast: loop time runs faster than the wall's
  std::string mesh_json;                         ///< `mesh`'s result, made once (mesh_json())
};

/// What the panel asks of the loop. The newest wins: it crosses in a latest-value mailbox, and the
/// loop takes it at its next tick (PanelLink).
struct PanelControls {
  /// Speed, tempo, cues and the one-shot e-stop, in the form ShowDriver takes from a show console:
  /// levels.speed (empty: the model's own), levels.tempo, cue_serial/cue/cue_arg, estop_serial.
  show::ShowState show;
  double manual_speed = 0.5;      ///< the speed `drive: "manual"` goes back to
  std::uint32_t gain_serial = 0;  ///< one more each time a gain is set
  int joints = 0;
  std::array<double, control::kMaxJoints> gain{};
  std::uint32_t serial = 0;  ///< one more for every change
};

/// What a subscription sends, a bit each (docs/panel.md, "subscribe").
enum Object : std::uint32_t {
  kAngles = 1,    ///< the model's five angles and the flapping frequency
  kJoints = 2,    ///< each joint's command and feedback
  kPosition = 4,  ///< position, target, velocity, heading, keypoint
  kLimiter = 8,   ///< the limiter's amplitude and tempo scales
  kStatus = 16,   ///< the status object, once a push
};

/// A client's subscription, scheduled by the server's clock.
struct Subscription {
  bool active = false;
  std::uint32_t objects = 0;
  double rate_hz = 0.0;
  std::int64_t next_ns = 0;     ///< when the next push is due (0: at once)
  std::int64_t last_tick = -1;  ///< the newest sample pushed
  int id = 0;
};

/// One connection's state.
struct Session {
  Subscription sub;
  int next_subscription = 1;
  double budget = 0.0;  ///< requests it may still make (a token bucket)
  std::int64_t budget_ns = 0;
  bool budget_started = false;
  std::uint64_t requests = 0, errors = 0, refused = 0;
};

/// The server's own counters, for `status`.
struct PanelCounters {
  int clients = 0;
  std::uint64_t connections = 0, refused_connections = 0, dropped_clients = 0, frames_too_large = 0;
  std::uint64_t samples = 0;  ///< samples telemetry handed the panel
};

/// Everything a frame is handled against.
struct RpcContext {
  const PanelModel& model;
  const PanelStatus& status;
  const PanelCounters& counters;
  PanelControls& controls;  ///< edited by `set` and `estop`
  double max_rate_hz = 30.0;
  int max_frame_bytes = 65536;
  std::int64_t now_ns = 0;        ///< the server's monotonic clock
  std::int64_t started_ns = 0;    ///< when the panel started (uptime)
  std::int64_t newest_tick = -1;  ///< the newest sample the server holds: a subscription starts there
  bool controls_changed = false;  ///< set when `controls` changed: the server publishes them
};

/// A reply: the frame to send (empty: none, e.g. for notifications) and whether to close after it.
struct Reply {
  std::string text;
  bool close = false;
};

/// JSON-RPC 2.0's error codes, and the panel's own (-32000 and down).
enum class RpcError : int {
  parse_error = -32700,
  invalid_request = -32600,
  method_not_found = -32601,
  invalid_params = -32602,
  internal_error = -32603,
  frame_too_large = -32000,
  remote_reset = -32001,  ///< `reset`: a reset is never remote
  too_many_requests = -32002,
};

/// Requests a session may make in a burst, and per second after it.
inline constexpr double kRequestBurst = 1200.0, kRequestsPerSecond = 300.0;
/// Requests in one batch, and nesting depth of a frame's JSON, at most.
inline constexpr std::size_t kMaxBatch = 32;
inline constexpr int kMaxDepth = 16;
/// Samples one push carries at most (spread over those since the last push).
inline constexpr std::size_t kMaxSamplesPerPush = 16;

/// One WebSocket text frame from a client.
Reply handle_frame(std::string_view frame, Session& session, RpcContext& ctx);

/// The `notify_update` notification of `sub` for `samples` (oldest first, all newer than
/// sub.last_tick), with `status` when the subscription asks for it. Spreads more than
/// kMaxSamplesPerPush over that many. Empty when there is nothing to send.
/// With `flock` (a flock's positions at the newest sample, one per butterfly) and the position
/// subscribed, the update carries them as "flock": [[x, y, z], ...].
std::string format_update(const Subscription& sub, std::span<const control::TickSample> samples,
                          const PanelStatus& status, const PanelModel& model, const PanelCounters& counters,
                          std::int64_t now_ns, std::int64_t started_ns,
                          std::span<const std::array<double, 3>> flock = {});

/// The `mesh` result for wings of `fore` and `hind` (2-D vertices in each wing's frame, triangles)
/// rooted at `fore_root` and `hind_root` (body frame, m): computed once.
std::string mesh_json(std::span<const std::array<double, 2>> fore_vertices,
                      std::span<const std::array<int, 3>> fore_triangles,
                      std::span<const std::array<double, 2>> hind_vertices,
                      std::span<const std::array<int, 3>> hind_triangles, std::array<double, 3> fore_root,
                      std::array<double, 3> hind_root);

}  // namespace papilio::panel
