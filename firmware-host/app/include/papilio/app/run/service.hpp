#pragma once
// Running as a systemd service (packaging/systemd/papilio.service): readiness and the watchdog
// through sd_notify(3), the status file `papilio status` reads, and log lines the journal files by
// level. Outside systemd every part of it is a no-op, so `papilio run` from a shell is unchanged.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "papilio/app/config/settings.hpp"
#include "papilio/app/run/status.hpp"
#include "papilio/app/run/telemetry.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/show/sacn_sender.hpp"
#include "papilio/show/show_receiver.hpp"

namespace papilio::app {

/// What the watchdog knows of the loop at one look: its tick counter and how late that tick woke.
struct LoopPulse {
  std::int64_t tick = -1;  ///< -1 before the first tick
  std::int64_t lateness_ns = 0;
};

/// Pure: whether the service may pet the systemd watchdog now. Only when the loop's tick counter has
/// advanced since the last pet and that newest tick was not a stall (woke at most `stall_ns` late).
/// A loop that stops ticking, or ticks only late, stops the pets, and systemd restarts the service.
bool watchdog_should_pet(std::int64_t last_petted_tick, const LoopPulse& now, std::int64_t stall_ns);

/// The service manager's side of sd_notify. An interface, so tests can record the messages.
class ServiceNotifier {
 public:
  virtual ~ServiceNotifier() = default;
  /// The loop is up (READY=1) with a first line for `systemctl status`.
  virtual void ready(std::string_view status) = 0;
  /// The loop is healthy (WATCHDOG=1).
  virtual void pet() = 0;
  /// A short line for `systemctl status` (STATUS=...).
  virtual void status(std::string_view text) = 0;
  /// The service is shutting down (STOPPING=1).
  virtual void stopping() = 0;
  /// The watchdog period systemd set for this process (WATCHDOG_USEC), 0 when there is none.
  virtual std::int64_t watchdog_period_ns() const = 0;
};

/// sd_notify through libsystemd. Each call is a no-op when systemd did not start us (no NOTIFY_SOCKET).
class SystemdNotifier final : public ServiceNotifier {
 public:
  void ready(std::string_view status) override;
  void pet() override;
  void status(std::string_view text) override;
  void stopping() override;
  std::int64_t watchdog_period_ns() const override;
};

/// Pets the watchdog at half systemd's period (sd_watchdog_enabled(3) advises that margin), while
/// watchdog_should_pet() says the loop is healthy.
class Watchdog {
 public:
  /// `period_ns` 0: no watchdog, never pets.
  Watchdog(ServiceNotifier& notifier, std::int64_t period_ns, std::int64_t stall_ns);
  /// Looks at the loop's newest pulse at `now_ns` (a monotonic clock); pets when one is due and the
  /// loop is healthy. True when it petted.
  bool poll(const LoopPulse& pulse, std::int64_t now_ns);
  /// Pets so far.
  long pets() const { return pets_; }

 private:
  ServiceNotifier& notifier_;
  std::int64_t interval_ns_;
  std::int64_t stall_ns_;
  std::int64_t last_tick_ = -1;
  std::int64_t last_pet_ns_ = 0;
  bool petted_ = false;
  long pets_ = 0;
};

/// The service's eyes on a run. On the loop's thread (as a TickObserver before telemetry) it keeps
/// the watchdog's pulse and, once a second of loop time, a status snapshot; both are wait-free and
/// allocate nothing. On the telemetry thread (as its hook) it writes the status file, so the tick
/// never waits on a socket or a disk. The watchdog is petted from a thread of its own that does
/// nothing else: a trace disk, a status line or a journal that stalls telemetry must not look to
/// systemd like a hung loop, or it would abort a healthy sculpture mid-flight without parking it.
class ServiceMonitor final : public control::TickObserver, public TelemetryHook {
 public:
  /// `status_path` nullopt: no status file.
  ServiceMonitor(const control::ControlLoop& loop, const Settings& settings, ServiceNotifier& notifier,
                 std::optional<std::filesystem::path> status_path);
  ~ServiceMonitor() override;

  /// Loop thread: publishes the pulse, and a snapshot once a second of loop time.
  void on_tick(const control::TickSample& sample) override;
  /// The show inputs' newest snapshot as the loop took it (ShowDriver::last()), for the status
  /// file; read on the loop's thread, where it is written. Before the loop runs.
  void set_show(const show::ShowSnapshot* show) { show_ = show; }
  /// The sACN sender ([sacn_out]), whose counters the status file shows; read (wait-free) on the
  /// loop's thread. Before the loop runs.
  void set_sender(const show::SacnSender* sender) { sender_ = sender; }
  /// Telemetry thread: rewrites the status file and the STATUS= line when due.
  void on_poll() override;
  /// One look of the watchdog at the loop's pulse: pets when due and healthy; true when it petted.
  /// The watchdog thread calls it; call it yourself only when that thread is not running.
  bool poll_watchdog();
  /// Tells systemd the loop is up (call once the loop has started), and starts the watchdog thread
  /// when systemd asked for a watchdog.
  void ready();
  /// Stops the watchdog thread, tells systemd the run is over, and removes the status file.
  void finish();

 private:
  StatusSnapshot snapshot(const control::TickSample& s) const;
  void watchdog_main();

  const control::ControlLoop& loop_;
  const show::ShowSnapshot* show_ = nullptr;
  const show::SacnSender* sender_ = nullptr;
  ServiceNotifier& notifier_;
  Watchdog watchdog_;
  std::int64_t watchdog_poll_ns_;
  std::thread watchdog_thread_;
  std::mutex watchdog_mutex_;
  std::condition_variable watchdog_stop_;
  bool watchdog_stopping_ = false;
  std::optional<std::filesystem::path> path_;
  StatusInfo info_;
  std::int64_t snapshot_every_ticks_;
  std::atomic<std::int64_t> tick_{-1}, lateness_ns_{0};
  hal::LatestMailbox<StatusSnapshot> snapshots_;
  StatusSnapshot latest_{};
  bool have_latest_ = false;
  std::int64_t next_write_ns_ = 0;
  std::string last_status_line_;
  bool warned_ = false;
  bool finished_ = false;
};

/// True when stderr is the journal's stream (JOURNAL_STREAM names its device and inode), so lines
/// may carry the "<N>" level prefixes of sd-daemon(3).
bool stderr_is_journal();

/// When stderr is the journal, swaps it for a journal stream of papilio's own on which a line
/// without a level prefix is a warning, not info (sd_journal_stream_fd(3)): so are the backends'
/// own loggers' lines. stdout stays info. True when stderr is the journal.
bool adopt_journal_stderr();

/// Makes spdlog's default logger write plain lines to stderr; with `journal_levels`, each carries
/// the journal's level prefix ("<3>" error, "<4>" warning, "<6>" info, "<7>" debug).
void init_logging(bool journal_levels);

}  // namespace papilio::app
