#include "papilio/sim/maestro_serial_emulator.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <vector>

namespace papilio::sim {

namespace {

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

void make_raw(int fd) {
  termios t{};
  if (::tcgetattr(fd, &t) != 0) return;
  ::cfmakeraw(&t);
  ::tcsetattr(fd, TCSANOW, &t);
}

}  // namespace

struct MaestroSerialEmulator::Impl {
  MaestroSerialEmulatorOptions o;
  mutable std::mutex mutex;
  MaestroDevice device;
  int fd = -1;     // what the emulator reads and writes (the pty master, or the tty)
  int slave = -1;  // the pty slave, held open so the master never sees a hang-up between runs
  std::string path;

  explicit Impl(MaestroSerialEmulatorOptions opt) : o(std::move(opt)), device(o.model, o.device) {}
  void say(const std::string& m) const {
    if (o.log) o.log(m);
    else std::fprintf(stderr, "%s\n", m.c_str());
  }
};

MaestroSerialEmulator::MaestroSerialEmulator(MaestroSerialEmulatorOptions options)
    : impl_(std::make_unique<Impl>(std::move(options))) {}

MaestroSerialEmulator::~MaestroSerialEmulator() {
  if (impl_->fd >= 0) ::close(impl_->fd);
  if (impl_->slave >= 0) ::close(impl_->slave);
  if (!impl_->o.link.empty()) ::unlink(impl_->o.link.c_str());
}

bool MaestroSerialEmulator::start(std::string& error) {
  Impl& m = *impl_;
  if (!m.o.tty.empty()) {
    m.fd = ::open(m.o.tty.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (m.fd < 0) {
      error = fmt::format("cannot open {}: {}", m.o.tty, std::strerror(errno));
      return false;
    }
    make_raw(m.fd);
    m.path = m.o.tty;
    return true;
  }
  char name[256] = {};
  if (::openpty(&m.fd, &m.slave, name, nullptr, nullptr) != 0) {
    error = fmt::format("cannot create a pty: {}", std::strerror(errno));
    return false;
  }
  make_raw(m.slave);  // no echo, no line editing: bytes as they are, as on the Maestro's port
  ::fcntl(m.fd, F_SETFL, ::fcntl(m.fd, F_GETFL) | O_NONBLOCK);
  m.path = name;
  if (!m.o.link.empty()) {
    ::unlink(m.o.link.c_str());
    if (::symlink(name, m.o.link.c_str()) != 0) {
      error = fmt::format("cannot link {} to {}: {}", m.o.link, name, std::strerror(errno));
      return false;
    }
  }
  return true;
}

std::string MaestroSerialEmulator::where() const {
  return impl_->o.link.empty() ? impl_->path : impl_->o.link + " -> " + impl_->path;
}

void MaestroSerialEmulator::run(const std::atomic<bool>& stop, double duration_s) {
  Impl& m = *impl_;
  const double start = now_s();
  double last = start, first_command = -1.0;
  bool injected = false;
  std::vector<std::uint8_t> reply;
  std::uint8_t buf[512];
  while (!stop.load()) {
    const double t = now_s();
    if (duration_s > 0.0 && t - start >= duration_s) break;
    pollfd p{m.fd, POLLIN, 0};
    const int r = ::poll(&p, 1, 1);
    const double now = now_s();
    std::lock_guard<std::mutex> lock(m.mutex);
    m.device.step(now - last);
    last = now;
    if (first_command >= 0.0 && !injected && m.o.error_at_s >= 0.0 && now - first_command >= m.o.error_at_s) {
      injected = true;
      m.device.raise_errors(m.o.error_bits);
      m.say(fmt::format("papilio emulate maestro: injected error bits 0x{:04x} ({})", m.o.error_bits,
                        hal::maestro::describe_errors(m.o.error_bits)));
    }
    if (r <= 0) continue;
    if ((p.revents & POLLIN) == 0) {
      ::usleep(1000);  // a hang-up on a tty nobody holds: wait for the next opener
      continue;
    }
    const ssize_t n = ::read(m.fd, buf, sizeof buf);
    if (n <= 0) continue;
    if (first_command < 0.0) first_command = now;
    reply.clear();
    m.device.serial(std::span(buf, static_cast<std::size_t>(n)), reply);
    std::size_t done = 0;
    while (done < reply.size()) {
      const ssize_t w = ::write(m.fd, reply.data() + done, reply.size() - done);
      if (w > 0) done += static_cast<std::size_t>(w);
      else if (w < 0 && errno != EAGAIN && errno != EINTR) break;
    }
  }
}

MaestroDeviceStats MaestroSerialEmulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->device.stats();
}

std::string MaestroSerialEmulator::stats_line() const {
  const MaestroDeviceStats s = stats();
  return fmt::format("commands={} set_target={} set_multiple_targets={} set_speed={} set_acceleration={} "
                     "get_position={} get_errors={} protocol_errors={} serial_timeouts={} errors=0x{:04x}",
                     s.serial_commands, s.set_target, s.set_multiple_targets, s.set_speed, s.set_acceleration,
                     s.get_position, s.get_errors, s.protocol_errors, s.serial_timeouts, errors());
}

std::uint16_t MaestroSerialEmulator::errors() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->device.errors();
}

std::uint16_t MaestroSerialEmulator::target(int channel) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->device.target(channel);
}

bool MaestroSerialEmulator::pulsing(int channel) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->device.pulsing(channel);
}

}  // namespace papilio::sim
