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

namespace {
constexpr std::size_t kFlushBytes = 1 << 18;
}

std::vector<std::string> TraceWriter::columns(const std::vector<std::string>& joints) {
  std::vector<std::string> cols{"t_s",       "target_x_m", "target_y_m", "target_z_m", "pos_x_m",   "pos_y_m",
                                "pos_z_m",   "vel_x_mps",  "vel_y_mps",  "vel_z_mps",  "speed_mps", "beta_deg",
                                "gamma_deg", "zeta_deg",   "psi_deg",    "phi_deg"};
  for (const auto& j : joints) {
    cols.push_back(j + "_cmd_deg");
    cols.push_back(j + "_fb_deg");
  }
  for (const char* c :
       {"limit_amp_scale", "limit_tempo_scale", "keypoint", "heading_deg", "flap_hz", "flap_pp_deg", "state"})
    cols.emplace_back(c);
  return cols;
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

TraceWriter::TraceWriter(const std::string& path, const std::vector<std::string>& joint_names) : path_(path) {
  struct stat st {};
  const bool fifo = ::stat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
  file_ = fifo ? open_fifo(path) : std::fopen(path.c_str(), "w");
  if (!file_)
    throw std::runtime_error(fmt::format("cannot write the trace {}: {}. Fix: check that its folder exists "
                                         "and is writable",
                                         path, std::strerror(errno)));
  buffer_.reserve(kFlushBytes + 8192);
  const auto cols = columns(joint_names);
  for (std::size_t i = 0; i < cols.size(); ++i) {
    buffer_ += cols[i];
    buffer_ += i + 1 < cols.size() ? ',' : '\n';
  }
}

TraceWriter::~TraceWriter() {
  if (file_) std::fclose(file_);
}

void TraceWriter::write(const control::TickSample& s) {
  auto out = std::back_inserter(buffer_);
  fmt::format_to(out, "{:.3f},{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{:.5f},{:.5f},{:.5f},{:.5f}", s.t_s,
                 s.target.x(), s.target.y(), s.target.z(), s.position.x(), s.position.y(), s.position.z(),
                 s.velocity.x(), s.velocity.y(), s.velocity.z(), s.velocity.norm());
  for (double a : s.angles_deg) fmt::format_to(out, ",{:.4f}", a);
  for (int j = 0; j < s.joints; ++j) {
    const double fb = s.fb_deg[static_cast<std::size_t>(j)];
    fmt::format_to(out, ",{:.4f}", s.cmd_deg[static_cast<std::size_t>(j)]);
    if (std::isfinite(fb)) fmt::format_to(out, ",{:.4f}", fb);
    else buffer_ += ',';  // no feedback from this bus
  }
  fmt::format_to(out, ",{:.5f},{:.5f},{},{:.3f},{:.4f},{:.3f},{}\n", s.amp_scale, s.tempo_scale, s.keypoint,
                 s.heading_deg, s.flap_hz, s.flap_pp_deg, control::to_string(s.state));
  ++rows_;
  if (buffer_.size() >= kFlushBytes) flush();
}

void TraceWriter::flush() {
  if (!file_ || buffer_.empty()) return;
  if (std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size()) failed_ = true;
  buffer_.clear();
}

void TraceWriter::close() {
  if (!file_) return;
  flush();
  const bool bad = std::fflush(file_) != 0 || failed_;
  const int err = errno;
  std::fclose(file_);
  file_ = nullptr;
  if (bad) throw std::runtime_error(fmt::format("writing the trace {} failed: {}", path_, std::strerror(err)));
}

}  // namespace papilio::app
