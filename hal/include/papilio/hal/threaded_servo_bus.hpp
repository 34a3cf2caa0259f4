#pragma once
// hal::ThreadedServoBus: what every servo bus with an I/O thread of its own (Modbus, Maestro,
// PCA9685) does the same way, after ros2_control's hardware_interface::SystemInterface. The base
// owns the lifecycle (open, close), the bus thread (through BusWorker) and its loop, the reconnect
// back-off, the feedback mailbox behind read(), the health counters and their folding into
// BusHealth, open_error(), stats_line(), the rate-limited warnings and the logger. A derived bus
// supplies only what its device does, through the protected virtuals below; the loop's calls
// (write, set_enabled, read, health) stay wait-free and allocation-free.
//
// The states, and what each means for servo POWER:
//
// - CLOSED (before open()): no thread, no link. write() and set_enabled() return not_open. The
//   outputs are whatever the device does unattended: a Modbus board's communication watchdog and
//   a Maestro's serial timeout switch them off once frames stop; a PCA9685 has no watchdog and
//   holds its last pulses, which is why its servo supply goes through the e-stop relay.
// - OPEN, CONNECTING OR BACKING OFF: open() returns ok only once the device answered and its
//   outputs are OFF (watchdog armed where it has one), so power is never on at open: it comes
//   with set_enabled(true), which the loop's safety gate grants. When the link is lost later, the
//   thread reconnects at once, then after a back-off from reconnect_min_s doubling up to
//   reconnect_max_s; frames taken meanwhile count as dropped, and health() reports the bus failing,
//   so the loop makes its controlled stop after [safety] bus_timeout_s. Meanwhile the device's own
//   watchdog or timeout decides (a PCA9685's servos hold their last pulse). A reconnect sets the
//   device up again (outputs off or unknown), and the next cycle switches the outputs as wanted.
// - OPEN AND HEALTHY: the thread sends every frame it takes, and the outputs are on exactly while
//   the loop wants them on: off before new targets, on only after them, so a device never jumps
//   to stale ones.
// - FAILING: requests time out or are refused: each is counted by kind and retried, and health()
//   reports failing since the first (or since a request stuck on the wire). The outputs are as the
//   last request that got through left them; if none gets through long enough, the device's
//   watchdog switches them off (Modbus, Maestro) and the loop stops the sculpture.
// - CLOSED AGAIN (close()): the thread's last act, where the link works, leaves the outputs off
//   (Modbus: the last frame, then outputs off; Maestro: no pulses); then disconnect() switches off
//   what only the caller can (PCA9685: every output), closes the link, and the counters are logged
//   in one line.
//
// DELIVERY. Every frame the loop hands over is counted (BusHealth::frames_written); each either
// reaches the device (frames_ok), is replaced by a newer one before it was sent (dropped_frames),
// or is lost to a failure. The bus thread watches the share delivered over windows of
// watch_rate()'s length and warns, rate-limited, when it falls under the fraction given (a device
// that answers, only slowly: the failures of a window have warnings of their own, so a window with
// failures is not judged). The loop makes the stop (control::LoopParams::bus_rate_stop_fraction).
//
// WIRE TIMES. For each frame it sends, the bus thread notes its tick (ServoFrame::tick) and the
// time just before the cycle that carried it began (WireLog; the loop reads it through
// wire_time()), so the loop can tell how far apart the buses put one tick on the wire. A frame
// counts as sent when its cycle delivered it (frames_ok went up); one replaced in the mailbox, or
// lost to a failure, is never noted, and the loop sees it `missed`. Why the START of the cycle: it
// is where the bus thread's schedule (its wake-up, a previous transaction still on the wire) ends
// and the device's own time begins, and it means the same on every backend: the base notes it
// around cycle(), which no backend can place differently. The end of the transaction would add
// each device's own duration (a PCA9685's one I2C write, a Modbus board's write then its feedback
// reads, a slow serial link), a per-bus constant that `papilio check` reports as the bus's load.
// A retry within a cycle puts the frame on the wire later than noted; retries are counted.
//
// Destruction: a derived bus's members die before the base's, and the thread's body calls the
// derived bus's virtuals and uses its members, so EVERY DERIVED DESTRUCTOR CALLS close() (which
// joins the thread). The base's destructor never calls close(): disconnect() would be a pure
// virtual call there.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

#include "papilio/hal/bus_worker.hpp"
#include "papilio/hal/failure_tracker.hpp"
#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/hal/limited_warnings.hpp"
#include "papilio/hal/servo_bus.hpp"
#include "papilio/hal/wire_log.hpp"

namespace spdlog {
class logger;
}

namespace papilio::hal {

class ThreadedServoBus : public ServoBus {
 public:
  /// The derived destructor has called close(): the thread is joined already (see the top).
  ~ThreadedServoBus() override;
  ThreadedServoBus(const ThreadedServoBus&) = delete;
  ThreadedServoBus& operator=(const ThreadedServoBus&) = delete;

  /// Before the loop: open_device(), the reading it published for read(), then the bus thread. Ok
  /// at once when open already.
  Status open() final;
  /// Ends the bus thread (its finish() leaves the outputs off), logs stats_line() if the bus was
  /// open, then disconnect(). Safe to call twice.
  void close() final;
  /// The loop's wish for the outputs, handed to the thread: wait-free.
  Status set_enabled(bool enabled) final;
  /// The loop's newest frame, handed to the thread: wait-free, never touches the wire.
  Status write(const ServoFrame& frame) final;
  /// The newest feedback the thread published, aged: wait-free. `unsupported` where the device
  /// gives none (Settings::has_feedback).
  Status read(ServoFeedback& feedback) override;
  /// The counters and how long the bus has been failing: wait-free (atomics).
  BusHealth health() const final;
  /// When the frame of `tick` went on the wire (WIRE TIMES, at the top): wait-free.
  WireTime wire_time(std::int64_t tick) const final { return wire_.lookup(tick); }
  /// The delivery warning's threshold and window (the loop's [safety] keys); before open(), or from
  /// any thread. A fraction of 0 turns it off. By default 0.8 over 1 s.
  void watch_rate(double warn_fraction, double window_s) final;

  /// Why open() failed, in words with the fix (empty after a successful open).
  std::string open_error() const override { return open_error_; }
  /// The counters as one line, for the end of a run: `bus "NAME" (DESCRIPTION): ` and stats_text().
  std::string stats_line() const;

 protected:
  /// What the base needs of a bus's config.
  struct Settings {
    std::string bus_name;             ///< the [[bus]] name, in every log line
    double reconnect_min_s = 0.05;    ///< back-off after a lost link: doubles from here ...
    double reconnect_max_s = 2.0;     ///< ... up to here
    std::int64_t stuck_after_ns = 0;  ///< a request on the wire longer than this counts as failing
    bool has_feedback = false;        ///< the device reports positions: read() gives them
  };
  /// One reading of the device, and when it was taken (monotonic_ns()).
  struct StampedFeedback {
    ServoFeedback fb{};
    std::int64_t stamp_ns = 0;
  };
  /// The counters every threaded bus keeps. health() and the derived stats() read them.
  struct Counters {
    std::atomic<std::uint64_t> frames_ok{0};       ///< note_success(true)
    std::atomic<std::uint64_t> frames_written{0};  ///< write() calls that handed a frame over
    std::atomic<std::uint64_t> reconnects{0};      ///< links re-established by the thread
    std::atomic<std::uint64_t> dropped_frames{0};  ///< replaced in the mailbox, or taken and never sent
  };

  explicit ThreadedServoBus(const Settings& settings);

  // ---- The seam: what a derived bus supplies ----

  /// open(), on the caller's thread before the loop: connects, checks the device answers, and
  /// leaves its outputs OFF (watchdog armed where it has one). When it cannot: open_failed() says
  /// why, the link is left closed, and the Status is returned.
  virtual Status open_device() = 0;
  /// The bus thread, the link down and the back-off waited: connects again and sets the device up.
  /// False when it cannot, with `error` in words for reconnect_failed(); the derived bus has counted
  /// the failure by kind and noted it (note_failure()) itself.
  virtual bool connect(std::string& error) = 0;
  /// close(), the thread ended: switches off the outputs that only the caller can (PCA9685), then
  /// closes and frees the link. Safe when nothing is open.
  virtual void disconnect() = 0;
  /// The bus thread (and open/close): whether the link is up.
  virtual bool link_up() const = 0;
  /// The bus thread, once a turn, before any I/O: whether this turn needs the wire, with `fresh` a
  /// new frame taken and `want_enabled` the loop's wish. False: the thread sleeps until the loop's
  /// next write() or change of set_enabled().
  virtual bool has_work(bool fresh, bool want_enabled) = 0;
  /// The bus thread, the link up: one cycle of I/O, `frame` (new if `fresh`) with the outputs as
  /// `want_enabled` says. True: look for work again at once; false: first wait for the loop's next
  /// write() or set_enabled() (a failed frame with nothing newer, not retried in a tight loop).
  virtual bool cycle(const ServoFrame& frame, bool fresh, bool want_enabled) = 0;
  /// The bus thread, last, once close() asked it to end: leaves the outputs off where the link is
  /// up. `cut_off`: close() cut a reconnect's back-off short while the thread held a frame it had
  /// taken and not sent, which by default counts as dropped.
  virtual void finish(ServoFrame& frame, bool cut_off);
  /// health(), any thread, wait-free: timeouts, io_errors and protocol_errors from the derived
  /// bus's own atomic counters (relaxed loads).
  virtual void health_counters(BusHealth& h) const = 0;
  /// stats_line()'s counters, after `bus "NAME" (DESCRIPTION): `.
  virtual std::string stats_text() const = 0;
  /// The bus thread, connect() went through: logs it (e.g. reconnected_text(), rate-limited). By
  /// default no line.
  virtual void reconnected() {}
  /// The bus thread, connect() failed and the next try is `wait_ns` away: logs it. By default no
  /// line (a bus whose connect() says why itself).
  virtual void reconnect_failed(const std::string& error, std::int64_t wait_ns);
  /// The fix the delivery warning ends with: what may make this device slower than expected.
  virtual std::string slow_delivery_fix() const;

  // ---- What the base offers a derived bus ----

  /// The buses' logger: stderr, each line after "papilio: ".
  static spdlog::logger& log();
  /// Logs `message` as a warning `bus "NAME": message`, at most one line of `kind` every 2 s
  /// (LimitedWarnings): `Kind` is the derived bus's enum class, whose last enumerator is `count`.
  template <class Kind>
  void log_limited(Kind kind, const std::string& message) {
    static_assert(static_cast<std::size_t>(Kind::count) < kWarningKinds, "more kinds of warning than the base keeps");
    log_limited_slot(static_cast<std::size_t>(kind), message);
  }
  /// The bus thread, and open_device(): hands the loop a new reading (read() returns the newest).
  void publish_feedback(const StampedFeedback& reading) { feedback_.publish(reading); }
  /// open_device() failed: `why` is open_error() (the caller says it: SafetyIo::open's error).
  void open_failed(const std::string& why);
  /// open_device() refused without a log line: `why` is open_error().
  void set_open_error(const std::string& why) { open_error_ = why; }
  /// "reconnected to DESCRIPTION", and " after N failed attempts" when some failed.
  std::string reconnected_text() const;

  /// The bus thread's failure bookkeeping (requests on the wire, successes), read by health().
  FailureTracker& failures() { return failures_; }
  /// A frame or request failed now.
  void note_failure();
  /// A cycle went through: the run of failures ends; `frame_sent` counts a frame ok.
  void note_success(bool frame_sent);
  /// The bus thread saw the link go down: the first reconnect comes at once, then backing off.
  void link_lost();
  /// The base's counters, for the derived bus's stats().
  const Counters& counters() const { return counters_; }
  /// Copies the base's counters into a derived bus's stats struct (its frames_ok, reconnects and
  /// dropped_frames fields), one load each.
  template <class Stats>
  void copy_counters_to(Stats& s) const {
    s.frames_ok = counters_.frames_ok.load();
    s.reconnects = counters_.reconnects.load();
    s.dropped_frames = counters_.dropped_frames.load();
  }

  /// A frame is waiting in the mailbox that the bus thread has not taken yet: a retry of the frame
  /// being sent gives way to it (public on a bus that benchmarks watch it).
  bool frame_pending() const { return worker_.frame_pending(); }
  /// Between open() and close(): the bus thread runs.
  bool running() const { return worker_.running(); }
  /// True once close() asked the thread to end: for waits and retries to cut short.
  bool stopping() const { return worker_.stopping(); }
  /// Copies out the newest frame when one came since the last take (finish()); else false.
  bool take_frame(ServoFrame& frame) { return worker_.take(frame); }
  const std::string& bus_name() const { return settings_.bus_name; }

 private:
  static constexpr std::size_t kWarningKinds = 16;
  static constexpr std::size_t kDeliverySlot = kWarningKinds - 1;  // the base's own kind of warning
  enum class WarningSlot : std::uint8_t { count = kWarningKinds };

  void run();        // the bus thread's body
  bool reconnect();  // connect() after the back-off, and the back-off's bookkeeping
  void log_limited_slot(std::size_t kind, const std::string& message);
  void watch_delivery();  // the bus thread, after each turn: the delivery window (see the top)

  // The delivery window (bus thread), and its settings (any thread).
  struct DeliveryWindow {
    std::int64_t start_ns = 0;  // 0: begins at the next turn
    std::uint64_t written = 0, delivered = 0, dropped = 0, failures = 0;
  };
  DeliveryWindow window_;
  std::atomic<double> rate_warn_fraction_{0.8};
  std::atomic<double> rate_window_s_{1.0};

  const Settings settings_;
  const std::int64_t reconnect_min_ns_;
  const std::int64_t reconnect_max_ns_;
  std::string open_error_;
  Counters counters_;                        // bus thread and loop: atomics
  FailureTracker failures_;                  // bus thread and loop: atomics
  LimitedWarnings<WarningSlot> warnings_;    // bus thread, and open()
  LatestMailbox<StampedFeedback> feedback_;  // the bus thread publishes, read() takes
  StampedFeedback last_feedback_{};          // read()'s copy (the loop's)
  WireLog wire_;                             // the bus thread notes, wire_time() looks up

  // Reconnect back-off (bus thread).
  std::int64_t next_connect_ns_ = 0;
  std::int64_t backoff_ns_ = 0;
  int failed_connects_ = 0;

  // Last, so it is destroyed first among the base's members. The derived members die before any
  // of these, so the derived destructor's close() is what joins the thread (see the top).
  BusWorker worker_{counters_.dropped_frames};  // the loop hands frames and the enable to the thread
};

}  // namespace papilio::hal
