#pragma once
// The trace CSV of docs/contracts.md, "Trace CSV": one row per traced tick, columns named in the header.
#include <cstdio>
#include <string>
#include <vector>

#include "papilio/control/loop.hpp"

namespace papilio::app {

/// Writes the trace. Formatting reuses one buffer, so a row allocates nothing once it has grown.
class TraceWriter {
 public:
  /// Opens `path` and writes the header for these joints. Throws std::runtime_error naming the
  /// file on failure.
  TraceWriter(const std::string& path, const std::vector<std::string>& joint_names);
  ~TraceWriter();
  TraceWriter(const TraceWriter&) = delete;
  TraceWriter& operator=(const TraceWriter&) = delete;

  /// The header columns, in order: the contract's sixteen, then <joint>_cmd_deg and
  /// <joint>_fb_deg per joint, then limit_amp_scale and limit_tempo_scale, then extras.
  static std::vector<std::string> columns(const std::vector<std::string>& joint_names);

  /// Appends one row.
  void write(const control::TickSample& sample);
  /// Flushes and closes; throws std::runtime_error if anything failed to reach the file.
  void close();

  long rows() const { return rows_; }
  const std::string& path() const { return path_; }

 private:
  void flush();

  std::string path_;
  std::FILE* file_ = nullptr;
  std::string buffer_;
  long rows_ = 0;
  bool failed_ = false;
};

}  // namespace papilio::app
