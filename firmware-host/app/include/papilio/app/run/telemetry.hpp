#pragma once
// Telemetry off the loop's thread: the loop pushes each tick's sample into a bounded queue; a
// thread of its own writes the trace, keeps the summary's statistics and prints the status line.
#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "papilio/app/config/settings.hpp"
#include "papilio/app/run/trace.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/control/spsc_queue.hpp"

namespace papilio::app {

/// What the summary reports, gathered sample by sample.
struct RunStats {
  long samples = 0, running_samples = 0, outside_band = 0;
  double z_min = 1e300, z_max = -1e300, speed_sum = 0, speed_max = 0, distance = 0, flap_sum = 0, stroke_sum = 0;
  std::vector<long> arrivals;               ///< per keypoint
  std::vector<double> err_sq_sum, err_max;  ///< per joint, |cmd - fb| while running
  std::vector<long> err_count;
  double amp_scale_min = 1.0, tempo_scale_min = 1.0, amp_scale_sum = 0.0, tempo_scale_sum = 0.0;
  int last_keypoint = 0;
  /// Path mode: the butterfly's distance to the whole curve, sample by sample until an open path is
  /// finished; laps of a loop (the index wrapping to its first anchor); when an open path was
  /// finished (negative: not yet).
  double path_dist_sq_sum = 0.0, path_dist_max = 0.0;
  long path_samples = 0, path_laps = 0;
  double path_finished_s = -1.0;
  flight::Vec3 last_pos{0, 0, 0};
  bool have_last = false;
};

/// Work that belongs on the telemetry thread rather than in the tick (the service's watchdog and
/// status file): called there between drains of the queue, every few milliseconds; must be quick.
class TelemetryHook {
 public:
  virtual ~TelemetryHook() = default;
  /// Called on the telemetry thread.
  virtual void on_poll() = 0;
};

class Telemetry final : public control::TickObserver {
 public:
  /// `trace` may be null. `lockstep`: never drop a sample (the loop waits), so the trace is complete.
  Telemetry(const Settings& settings, TraceWriter* trace, bool lockstep, bool status);
  ~Telemetry() override;

  void on_tick(const control::TickSample& sample) override;
  /// Runs `hook` on the telemetry thread (set before start(); null: none).
  void set_hook(TelemetryHook* hook) { hook_ = hook; }
  /// Called once, on the telemetry thread, when the status line can no longer be written (standard
  /// output is a closed pipe, say): the run stops then, cleanly, instead of dying of SIGPIPE.
  void set_on_output_lost(std::function<void()> on_lost) { on_output_lost_ = std::move(on_lost); }
  /// Called on the telemetry thread with every sample the queue delivers, before the trace takes
  /// it (the live panel, docs/panel.md); must be quick and never wait on a client. Before start().
  void set_on_sample(std::function<void(const control::TickSample&)> on_sample) { on_sample_ = std::move(on_sample); }
  /// True once the status line could not be written.
  bool output_lost() const { return output_lost_.load(); }
  /// Starts the thread.
  void start();
  /// Drains the queue and joins the thread.
  void finish();

  const RunStats& stats() const { return stats_; }
  long dropped() const { return dropped_; }

 private:
  void consume(const control::TickSample& s);
  void thread_main();

  const Settings& settings_;
  TraceWriter* trace_;
  TelemetryHook* hook_ = nullptr;
  std::function<void()> on_output_lost_;
  std::function<void(const control::TickSample&)> on_sample_;
  std::atomic<bool> output_lost_{false};
  /// Prints one status line; false (once, calling on_output_lost_) when stdout is gone.
  bool print_status(const char* format, const std::string& line);
  bool lockstep_;
  bool status_;
  bool tty_;
  /// Pops the oldest sample, its flock's views beside it (s.flock points at views_).
  bool pop(control::TickSample& s);
  control::SpscQueue<control::TickSample> queue_;
  // A sample's butterflies travel beside it, as many as the sample says, in the same order; the
  // sample is pushed only once they all are, so the consumer always finds them.
  control::SpscQueue<control::ButterflyView> flock_queue_;
  std::vector<control::ButterflyView> views_;  ///< the popped sample's
  std::thread thread_;
  std::atomic<bool> done_{false};
  long dropped_ = 0;
  long traced_ticks_ = 0;
  bool warned_trace_behind_ = false;
  control::TickSample last_seen_;  ///< for safety_notices
  std::vector<std::string> bus_names_;
  std::optional<flight::SampledSpline> path_;  ///< path mode's curve, for the distance to it
  RunStats stats_;
};

/// A line for the operator about the safety chain (an e-stop, a refused reset, a reset): it goes
/// to the log, and so to the journal, where a sculpture that runs for months is looked after.
struct SafetyNotice {
  bool warning = false;  ///< else info
  std::string text;
};

/// What changed in the safety chain from `before` (the previous sample telemetry saw; a default
/// one at the start) to `now`. In real time telemetry may drop samples, so an e-stop or a refused
/// reset counts by the supervisor's counters, not by seeing the one tick the state changed. An
/// e-stop says "servo power cut" only when `now` shows power off; a sample in e-stop with power on
/// is an error line of its own, once each time it starts (the soak, tests/soak, counts both).
/// `bus_names` (the [[bus]] names, may be empty) name a bus whose joints home again to rejoin.
std::vector<SafetyNotice> safety_notices(const control::TickSample& before, const control::TickSample& now,
                                         const std::vector<std::string>& bus_names = {});

/// The status line for a sample.
std::string status_line(const control::TickSample& s, const Settings& settings, const RunStats& stats);

}  // namespace papilio::app
