#include "papilio/app/run/trace.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <iterator>
#include <stdexcept>

namespace papilio::app {

std::vector<std::string> TraceWriter::columns(const std::vector<std::string>& joints) {
  std::vector<std::string> cols{"t_s",       "target_x_m", "target_y_m", "target_z_m", "pos_x_m",   "pos_y_m",
                                "pos_z_m",   "vel_x_mps",  "vel_y_mps",  "vel_z_mps",  "speed_mps", "beta_deg",
                                "gamma_deg", "zeta_deg",   "psi_deg",    "phi_deg"};
  for (const auto& j : joints) {
    cols.push_back(j + "_cmd_deg");
    cols.push_back(j + "_fb_deg");
  }
  for (const char* c : {"limit_amp_scale", "limit_tempo_scale", "keypoint", "heading_deg", "flap_hz", "flap_pp_deg",
                        "state", "flap_phase_deg", "guard_clips", "gliding"})
    cols.emplace_back(c);
  return cols;
}

std::vector<std::string> TraceWriter::network_columns() {
  return {"tick", "write_ns", "direct_seq", "direct_arrival_ns"};
}

namespace {
// A FIFO with no reader would block the open for ever (and SIGTERM with it): open it without
// waiting, and refuse it when nobody reads; a reader that is there gets the trace as a stream.
std::FILE* open_fifo(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENXIO)
      throw std::runtime_error(fmt::format("cannot write the trace {}: it is a FIFO with no reader. Fix: start its "
                                           "reader first, or name a file",
                                           path));
    return nullptr;
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);  // then as any file: every row arrives
  std::FILE* f = ::fdopen(fd, "w");
  if (!f) ::close(fd);
  return f;
}
}  // namespace

TraceWriter::TraceWriter(const std::string& path, const std::vector<std::string>& joint_names, WhenBehind when_behind,
                         bool network)
    : path_(path), when_behind_(when_behind), network_(network) {
  struct stat st {};
  const bool fifo = ::stat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
  file_ = fifo ? open_fifo(path) : std::fopen(path.c_str(), "w");
  if (!file_)
    throw std::runtime_error(fmt::format("cannot write the trace {}: {}. Fix: check that its folder exists "
                                         "and is writable",
                                         path, std::strerror(errno)));
  fill_.reserve(kBacklogBytes + kRowSlack);
  pending_.reserve(kBacklogBytes + kRowSlack);
  auto cols = columns(joint_names);
  if (network_)
    for (const std::string& c : network_columns()) cols.push_back(c);
  for (std::size_t i = 0; i < cols.size(); ++i) {
    fill_ += cols[i];
    fill_ += i + 1 < cols.size() ? ',' : '\n';
  }
  thread_ = std::thread([this] { thread_main(); });
}

TraceWriter::~TraceWriter() {
  if (thread_.joinable()) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      closing_ = true;
    }
    handed_.notify_one();
    thread_.join();
  }
  if (file_) std::fclose(file_);
}

void TraceWriter::thread_main() {
  std::string writing;
  writing.reserve(kBacklogBytes + kRowSlack);
  for (;;) {
    std::unique_lock<std::mutex> lock(mutex_);
    handed_.wait(lock, [this] { return !pending_.empty() || closing_; });
    if (pending_.empty()) return;  // closing, and everything handed over is written
    std::swap(writing, pending_);  // pending_ takes the empty buffer, its capacity kept
    const bool failed = failed_;
    lock.unlock();
    taken_.notify_one();
    // The only place the trace touches the file. Once a write failed the rest is discarded; close() reports it.
    if (!failed && std::fwrite(writing.data(), 1, writing.size(), file_) != writing.size()) {
      const int err = errno;
      const std::lock_guard<std::mutex> relock(mutex_);
      failed_ = true;
      error_ = err;
    }
    writing.clear();
  }
}

bool TraceWriter::hand_over(bool wait) {
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!pending_.empty()) {
      if (!wait) return false;
      taken_.wait(lock, [this] { return pending_.empty(); });
    }
    std::swap(fill_, pending_);
  }
  handed_.notify_one();
  return true;
}

void TraceWriter::write(const control::TickSample& s) {
  const std::size_t before = fill_.size();
  auto out = std::back_inserter(fill_);
  fmt::format_to(out, "{:.3f},{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.5f},{:.5f}", s.t_s,
                 s.target.x(), s.target.y(), s.target.z(), s.position.x(), s.position.y(), s.position.z(),
                 s.velocity.x(), s.velocity.y(), s.velocity.z(), s.velocity.norm());
  for (double a : s.angles_deg) fmt::format_to(out, ",{:.4f}", a);
  for (int j = 0; j < s.joints; ++j) {
    const double fb = s.fb_deg[static_cast<std::size_t>(j)];
    fmt::format_to(out, ",{:.4f}", s.cmd_deg[static_cast<std::size_t>(j)]);
    if (std::isfinite(fb)) fmt::format_to(out, ",{:.4f}", fb);
    else fill_ += ',';  // no feedback from this bus
  }
  // The keypoint counted from 1, as the status line and the summary count it.
  fmt::format_to(out, ",{:.5f},{:.5f},{},{:.3f},{:.4f},{:.3f},{},{:.3f},{},{}", s.amp_scale, s.tempo_scale,
                 s.keypoint + 1, s.heading_deg, s.flap_hz, s.flap_pp_deg, control::to_string(s.state), s.flap_phase_deg,
                 s.guard_clips, s.gliding ? 1 : 0);
  if (network_) {
    fmt::format_to(out, ",{},{}", s.tick, s.write_ns);
    if (s.sourced.sequence >= 0) fmt::format_to(out, ",{},{}", s.sourced.sequence, s.sourced.arrival_ns);
    else fill_ += ",,";
  }
  fill_ += '\n';
  if (fill_.size() < kFlushBytes || hand_over(false) || fill_.size() < kBacklogBytes) {
    ++rows_;
    return;
  }
  // The writer thread still has the last buffer and this one is full: the disk is a backlog behind.
  if (when_behind_ == WhenBehind::wait) {
    hand_over(true);
    ++rows_;
    return;
  }
  fill_.resize(before);  // within capacity: no allocation, no wait
  ++dropped_;
}

void TraceWriter::close() {
  if (!file_) return;
  if (!fill_.empty()) hand_over(true);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    closing_ = true;
  }
  handed_.notify_one();
  thread_.join();
  const bool flush_failed = std::fflush(file_) != 0;
  const int err = flush_failed ? errno : error_;
  std::fclose(file_);
  file_ = nullptr;
  if (flush_failed || failed_)
    throw std::runtime_error(fmt::format("writing the trace {} failed: {}", path_, std::strerror(err)));
}

}  // namespace papilio::app
