#include "papilio/app/run/trace.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <iterator>
#include <stdexcept>

namespace papilio::app {

TraceLayout TraceLayout::of(const std::vector<control::JointSpec>& joints,
                            const std::vector<std::string>& butterflies) {
  TraceLayout l;
  l.butterflies = butterflies;
  for (const control::JointSpec& j : joints)
    if (std::find(l.joint_columns.begin(), l.joint_columns.end(), j.short_name()) == l.joint_columns.end())
      l.joint_columns.push_back(j.short_name());
  l.joint_of.assign(std::max<std::size_t>(1, butterflies.size()), std::vector<int>(l.joint_columns.size(), -1));
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const auto c = std::find(l.joint_columns.begin(), l.joint_columns.end(), joints[j].short_name());
    const auto b = butterflies.empty() ? 0 : static_cast<std::size_t>(joints[j].butterfly);
    l.joint_of.at(b)[static_cast<std::size_t>(c - l.joint_columns.begin())] = static_cast<int>(j);
  }
  return l;
}

TraceLayout TraceLayout::of_names(const std::vector<std::string>& joint_names) {
  TraceLayout l;
  l.joint_columns = joint_names;
  l.joint_of.emplace_back();
  for (std::size_t j = 0; j < joint_names.size(); ++j) l.joint_of[0].push_back(static_cast<int>(j));
  return l;
}

std::vector<std::string> TraceWriter::columns(const std::vector<std::string>& joints, bool flock) {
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
  if (flock) cols.emplace_back("butterfly");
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

TraceWriter::TraceWriter(const std::string& path, TraceLayout layout, WhenBehind when_behind, bool network)
    : path_(path), when_behind_(when_behind), network_(network), layout_(std::move(layout)) {
  struct stat st {};
  const bool fifo = ::stat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
  file_ = fifo ? open_fifo(path) : std::fopen(path.c_str(), "w");
  if (!file_)
    throw std::runtime_error(fmt::format("cannot write the trace {}: {}. Fix: check that its folder exists "
                                         "and is writable",
                                         path, std::strerror(errno)));
  // A tick's rows past the backlog: one, or a flock's.
  capacity_ = kBacklogBytes + kRowSlack * std::max<std::size_t>(1, layout_.butterflies.size());
  fill_.reserve(capacity_);
  pending_.reserve(capacity_);
  auto cols = columns(layout_.joint_columns, !layout_.butterflies.empty());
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
  writing.reserve(capacity_);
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

void TraceWriter::format_row(const control::TickSample& s, std::size_t b) {
  // The butterfly's own flight: the sample's fields are butterfly 0's.
  const bool flock = !layout_.butterflies.empty();
  const control::ButterflyView* v =
      flock && s.flock && b < static_cast<std::size_t>(s.butterflies) ? &s.flock[b] : nullptr;
  const flight::Vec3& target = v ? v->target : s.target;
  const flight::Vec3& position = v ? v->position : s.position;
  const flight::Vec3& velocity = v ? v->velocity : s.velocity;
  auto out = std::back_inserter(fill_);
  fmt::format_to(out, "{:.3f},{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.5f},{:.5f}", s.t_s, target.x(),
                 target.y(), target.z(), position.x(), position.y(), position.z(), velocity.x(), velocity.y(),
                 velocity.z(), velocity.norm());
  for (double a : v ? v->angles_deg : s.angles_deg) fmt::format_to(out, ",{:.4f}", a);
  for (const int j : layout_.joint_of.at(flock ? b : 0)) {
    if (j < 0 || j >= s.joints) {
      fill_ += ",,";  // a joint this butterfly does not have
      continue;
    }
    const double fb = s.fb_deg[static_cast<std::size_t>(j)];
    fmt::format_to(out, ",{:.4f}", s.cmd_deg[static_cast<std::size_t>(j)]);
    if (std::isfinite(fb)) fmt::format_to(out, ",{:.4f}", fb);
    else fill_ += ',';  // no feedback from this bus
  }
  // The keypoint counted from 1, as the status line and the summary count it.
  fmt::format_to(out, ",{:.5f},{:.5f},{},{:.3f},{:.4f},{:.3f},{},{:.3f},{},{}", v ? v->amp_scale : s.amp_scale,
                 v ? v->tempo_scale : s.tempo_scale, (v ? v->keypoint : s.keypoint) + 1,
                 v ? v->heading_deg : s.heading_deg, v ? v->flap_hz : s.flap_hz, v ? v->flap_pp_deg : s.flap_pp_deg,
                 control::to_string(s.state), v ? v->flap_phase_deg : s.flap_phase_deg, s.guard_clips,
                 (v ? v->gliding : s.gliding) ? 1 : 0);
  if (flock) {
    fill_ += ',';
    fill_ += layout_.butterflies[b];
  }
  if (network_) {
    fmt::format_to(out, ",{},{}", s.tick, s.write_ns);
    if (s.sourced.sequence >= 0) fmt::format_to(out, ",{},{}", s.sourced.sequence, s.sourced.arrival_ns);
    else fill_ += ",,";
  }
  fill_ += '\n';
}

void TraceWriter::write(const control::TickSample& s) {
  const std::size_t before = fill_.size();
  const std::size_t rows = std::max<std::size_t>(1, layout_.butterflies.size());
  for (std::size_t b = 0; b < rows; ++b) format_row(s, b);
  if (fill_.size() < kFlushBytes || hand_over(false) || fill_.size() < kBacklogBytes) {
    rows_ += static_cast<long>(rows);
    return;
  }
  // The writer thread still has the last buffer and this one is full: the disk is a backlog behind.
  if (when_behind_ == WhenBehind::wait) {
    hand_over(true);
    rows_ += static_cast<long>(rows);
    return;
  }
  fill_.resize(before);  // within capacity: no allocation, no wait
  dropped_ += static_cast<long>(rows);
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
