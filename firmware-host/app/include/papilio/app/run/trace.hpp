#pragma once
// The trace CSV of docs/contracts.md, "Trace CSV": one row per traced tick, columns named in the header.
#include <condition_variable>
#include <cstddef>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "papilio/control/loop.hpp"

namespace papilio::app {

/// Which joint fills which column of a row. One butterfly: a column per joint, one row a tick. A
/// flock (docs/flock.md, "The trace"): one row per butterfly a tick, with a `butterfly` column, and
/// a column pair per joint name within a butterfly (JointSpec::short_name), so 24 butterflies of
/// the same four joints have four pairs; a butterfly's row leaves empty the columns of joints it
/// does not have.
struct TraceLayout {
  std::vector<std::string> joint_columns;  ///< the joint names the columns carry, in order
  std::vector<std::string> butterflies;    ///< empty: one butterfly (no butterfly column)
  /// Per butterfly (one entry without a flock), per joint column: the joint's index, or -1.
  std::vector<std::vector<int>> joint_of;

  /// The layout of a sculpture's joints; `butterflies`, the flock's names (empty: none).
  static TraceLayout of(const std::vector<control::JointSpec>& joints, const std::vector<std::string>& butterflies);
  /// One butterfly whose joints are these names, one column pair each.
  static TraceLayout of_names(const std::vector<std::string>& joint_names);
};

/// Writes the trace. Rows are formatted by the caller (telemetry's thread) into a buffer; a thread of
/// the writer's own hands full buffers to the file. So a disk or a FIFO reader that stalls holds up
/// only that thread: never telemetry, the status file or the watchdog. Three buffers of fixed capacity
/// turn round, so a row allocates nothing once they have grown.
class TraceWriter {
 public:
  /// Rows go to the writer thread this many bytes at a time.
  static constexpr std::size_t kFlushBytes = 1 << 18;
  /// While it is busy, telemetry's buffer may grow to this backlog: 1 MiB, about 35 s of rows at
  /// 100 Hz, which a disk or reader must stall longer than before a row is dropped.
  static constexpr std::size_t kBacklogBytes = 4 * kFlushBytes;
  /// One row's worth past the backlog, so a row never reallocates.
  static constexpr std::size_t kRowSlack = 1 << 14;
  /// The most memory the three buffers come to hold (their pages are touched as a stalled reader
  /// lets the backlog fill, so a process's RSS may grow by up to this much, late, with no leak).
  static constexpr std::size_t kMostBufferedBytes = 3 * (kBacklogBytes + kRowSlack);

  /// What to do with a row when the disk has fallen behind by a whole backlog.
  enum class WhenBehind {
    drop,  ///< real time: drop the row and count it (the rows carry t_s, so the gap shows)
    wait,  ///< lockstep (--fast): wait for the disk; the trace stays complete
  };

  /// Opens `path` and writes the header for these joints. Throws std::runtime_error naming the
  /// file on failure.
  /// `network`: the run sends or takes joint frames over the show network (a direct personality or
  /// [sacn_out]), and the rows end with the network columns (network_columns()).
  TraceWriter(const std::string& path, const std::vector<std::string>& joint_names,
              WhenBehind when_behind = WhenBehind::wait, bool network = false)
      : TraceWriter(path, TraceLayout::of_names(joint_names), when_behind, network) {}
  /// The same, for a layout (a flock's).
  TraceWriter(const std::string& path, TraceLayout layout, WhenBehind when_behind = WhenBehind::wait,
              bool network = false);
  ~TraceWriter();
  TraceWriter(const TraceWriter&) = delete;
  TraceWriter& operator=(const TraceWriter&) = delete;

  /// The header columns, in order: the contract's sixteen, then <joint>_cmd_deg and
  /// <joint>_fb_deg per joint, then limit_amp_scale and limit_tempo_scale, then extras; a flock's
  /// end with `butterfly`.
  static std::vector<std::string> columns(const std::vector<std::string>& joint_names, bool flock = false);
  /// The columns after those of a run on the show network (docs/show-control.md, "The trace"):
  /// tick (counted from 1; a conductor's frame carries it mod 256 as its sequence), write_ns (the
  /// buses' write, CLOCK_MONOTONIC), direct_seq and direct_arrival_ns (the direct frame this tick
  /// took, empty on a tick that took none).
  static std::vector<std::string> network_columns();

  /// Appends the tick's row, or a flock's rows (from one thread only: telemetry's).
  void write(const control::TickSample& sample);
  /// Hands the last rows over, waits for them to reach the file, and closes; throws
  /// std::runtime_error if anything failed to reach it.
  void close();

  /// Rows written (handed to the file): a flock's tick is a row per butterfly.
  long rows() const { return rows_; }
  /// Rows dropped because the disk had fallen a whole backlog behind (WhenBehind::drop only).
  long dropped_rows() const { return dropped_; }
  const std::string& path() const { return path_; }

 private:
  /// Formats butterfly b's row of `s` into fill_.
  void format_row(const control::TickSample& s, std::size_t b);
  /// Hands `fill_` to the writer thread when it is free; `wait`: until it is.
  bool hand_over(bool wait);
  void thread_main();

  std::string path_;
  std::FILE* file_ = nullptr;
  WhenBehind when_behind_;
  bool network_ = false;
  TraceLayout layout_;
  std::size_t capacity_ = 0;  ///< each buffer's: the backlog and a tick's rows
  std::string fill_;          ///< telemetry's: rows being formatted
  long rows_ = 0, dropped_ = 0;

  std::mutex mutex_;  ///< guards pending_, closing_, failed_, error_; never held across I/O
  std::condition_variable handed_, taken_;
  std::string pending_;  ///< handed over, not yet taken by the writer thread
  bool closing_ = false;
  bool failed_ = false;
  int error_ = 0;
  std::thread thread_;
};

}  // namespace papilio::app
