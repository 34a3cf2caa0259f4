#include "papilio/hal/gpiod/gpiod_lines.hpp"

#include <fmt/format.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace papilio::hal::gpiod {

namespace {

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() < 10 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string chip_list(const std::vector<ChipInfo>& chips) {
  std::string out;
  for (const ChipInfo& c : chips) {
    if (!out.empty()) out += ", ";
    out += c.error ? fmt::format("{} (cannot open: {})", c.path, std::strerror(c.error))
                   : fmt::format("{} [{}] ({} lines)", c.name, c.label, c.lines);
  }
  return out;
}

std::string chip_text(const ChipInfo& c) { return fmt::format("{} [{}]", c.name, c.label); }

// The fixes for a chip or line papilio may not open: the same words wherever it happens.
constexpr const char* kPermissionFix =
    "Fix: add the user to the gpio group (sudo usermod -aG gpio $USER, then log in again), or install a "
    "udev rule that gives /dev/gpiochip* to that group (packaging/udev/60-papilio-gpio.rules; docs/gpio.md, "
    "\"Permissions\")";

// EACCES is the file's mode and group; EPERM, on a node the user could open, is a device cgroup:
// a systemd unit's DevicePolicy= (or a container) that does not list the GPIO chips.
[[noreturn]] void permission_denied(const LineSpec& spec, const std::string& path, int error) {
  if (error == EPERM)
    throw GpioError(fmt::format(
        "[{}] cannot open {}: operation not permitted, so a device policy forbids it (a systemd unit's "
        "DevicePolicy= without DeviceAllow=char-gpiochip rw, or a container's device list). Fix: add "
        "DeviceAllow=char-gpiochip rw to the unit; papilio.service has it, and `systemctl cat papilio` shows a "
        "drop-in that takes it away",
        spec.key, path));
  throw GpioError(fmt::format("[{}] cannot open {}: permission denied. {}", spec.key, path, kPermissionFix));
}

bool is_denial(int error) { return error == EACCES || error == EPERM; }

}  // namespace

const char* to_string(Bias b) {
  switch (b) {
    case Bias::as_is: return "as-is";
    case Bias::disabled: return "disabled";
    case Bias::pull_up: return "pull-up";
    case Bias::pull_down: return "pull-down";
  }
  return "?";
}

std::string ResolvedLine::describe() const {
  const std::string chip = fmt::format("{} [{}]", chip_path, chip_label);
  return name.empty() ? fmt::format("offset {} of {}", offset, chip)
                      : fmt::format("line \"{}\" (offset {}) of {}", name, offset, chip);
}

// ---- inputs ----

GpiodInput::GpiodInput(LineSpec spec, ResolvedLine where, std::unique_ptr<Line> line, bool physical_high)
    : spec_(std::move(spec)),
      where_(std::move(where)),
      line_(std::move(line)),
      debouncer_(spec_.debounce_ns, physical_high != spec_.active_low),
      initial_logical_(physical_high != spec_.active_low),
      level_(initial_logical_) {}

Status GpiodInput::read(bool& asserted) {
  if (broken_.load(std::memory_order_acquire)) return Status::io_error;
  asserted = level_.load(std::memory_order_acquire);
  return Status::ok;
}

void GpiodInput::publish(bool logical, std::int64_t t_ns) {
  const std::uint64_t n = published_.load(std::memory_order_relaxed);
  stamps_[n % kRing].store(t_ns, std::memory_order_relaxed);
  level_.store(logical, std::memory_order_release);
  published_.store(n + 1, std::memory_order_release);
}

void GpiodInput::ingest(const RawEdge& edge) {
  // Active-low is papilio's, not the kernel's: the line was requested active-high.
  if (const auto passed = debouncer_.on_edge(edge.high != spec_.active_low, edge.timestamp_ns))
    publish(*passed, debouncer_.changed_at_ns());
}

void GpiodInput::expire(std::int64_t now_ns) {
  if (const auto passed = debouncer_.on_time(now_ns)) publish(*passed, debouncer_.changed_at_ns());
}

bool GpiodInput::poll_edge(EdgeEvent& event) {
  const std::uint64_t p = published_.load(std::memory_order_acquire);
  if (taken_ == p) return false;
  if (p - taken_ > kRing) {  // the tick fell behind: like a kernel buffer, keep the newest edges
    dropped_.fetch_add(p - taken_ - kRing, std::memory_order_relaxed);
    taken_ = p - kRing;
  }
  event.timestamp_ns = stamps_[taken_ % kRing].load(std::memory_order_relaxed);
  // Edge k (from 0) leaves the level at initial XOR (k is even).
  const bool after = initial_logical_ != (taken_ % 2 == 0);
  event.edge = after ? Edge::rising : Edge::falling;
  ++taken_;
  return true;
}

// ---- outputs ----

GpiodOutput::GpiodOutput(LineSpec spec, ResolvedLine where, std::unique_ptr<Line> line)
    : spec_(std::move(spec)), where_(std::move(where)), line_(std::move(line)), asserted_(spec_.initial) {}

Status GpiodOutput::write(bool asserted) {
  if (line_->set(asserted != spec_.active_low) != 0) {
    ++failures_;
    return Status::io_error;
  }
  asserted_ = asserted;
  return Status::ok;
}

// ---- the bank ----

GpiodBank::GpiodBank(std::unique_ptr<Seam> seam, std::string consumer)
    : seam_(std::move(seam)), consumer_(std::move(consumer)) {
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
}

GpiodBank::~GpiodBank() {
  stop();
  // Back to the safe levels they were requested at (relay open, LED off) before they are released:
  // a released line keeps driving its last level.
  for (auto& o : outputs_) o->write(o->spec().initial);
  if (wake_fd_ >= 0) close(wake_fd_);
}

ResolvedLine GpiodBank::resolve(const LineSpec& spec) {
  if (!chips_read_) {
    chips_ = seam_->chips();
    chips_read_ = true;
  }
  if (spec.line.empty())
    throw GpioError(fmt::format("[{}] line is missing. Fix: line = \"GPIO17\" (a name gpioinfo lists) or an offset, "
                                "e.g. line = 17",
                                spec.key));
  if (chips_.empty())
    throw GpioError(fmt::format("[{}] this machine has no GPIO chips (no /dev/gpiochip*). Fix: run on the board, or "
                                "use [gpio] backend = \"sim\"",
                                spec.key));
  std::vector<const ChipInfo*> candidates;
  if (spec.chip.empty()) {
    for (const ChipInfo& c : chips_) candidates.push_back(&c);
  } else {
    const std::string want = all_digits(spec.chip) ? "gpiochip" + spec.chip : spec.chip;
    for (const ChipInfo& c : chips_)
      if (c.path == want || c.name == want || (!c.error && c.label == want)) candidates.push_back(&c);
    if (candidates.empty()) {
      const bool unreadable = std::any_of(chips_.begin(), chips_.end(), [](const ChipInfo& c) { return c.error; });
      if (unreadable && std::all_of(chips_.begin(), chips_.end(), [](const ChipInfo& c) { return is_denial(c.error); }))
        permission_denied(spec, chips_.front().path, chips_.front().error);
      throw GpioError(fmt::format("[{}] chip \"{}\" not found. This board has {}. Fix: set chip to one of those "
                                  "labels (a Raspberry Pi 4's header is \"pinctrl-bcm2711\", a Pi 5's "
                                  "\"pinctrl-rp1\"; docs/gpio.md)",
                                  spec.key, spec.chip, chip_list(chips_)));
    }
  }
  ResolvedLine r;
  if (all_digits(spec.line)) {
    if (spec.chip.empty())
      throw GpioError(fmt::format("[{}] line = {} is an offset, which needs a chip. Fix: set chip (e.g. chip = "
                                  "\"pinctrl-bcm2711\"), or give the line's name",
                                  spec.key, spec.line));
    const ChipInfo& c = *candidates.front();
    if (is_denial(c.error)) permission_denied(spec, c.path, c.error);
    const unsigned offset = static_cast<unsigned>(std::stoul(spec.line));
    if (offset >= c.lines)
      throw GpioError(fmt::format("[{}] line {} is beyond the {} lines of {}. Fix: use an offset below {} (gpioinfo "
                                  "{} lists them)",
                                  spec.key, offset, c.lines, chip_text(c), c.lines, c.name));
    r.chip_path = c.path;
    r.chip_label = c.label;
    r.offset = offset;
    return r;
  }
  int denied = 0;  // the errno of the first chip we may not open
  for (const ChipInfo* c : candidates) {
    if (c->error) {
      if (!denied && is_denial(c->error)) denied = c->error;
      continue;
    }
    const int offset = seam_->find_line(c->path, spec.line);
    if (!denied && is_denial(-offset)) denied = -offset;
    if (offset < 0) continue;
    r.chip_path = c->path;
    r.chip_label = c->label;
    r.offset = static_cast<unsigned>(offset);
    r.name = spec.line;
    return r;
  }
  if (denied) permission_denied(spec, candidates.front()->path, denied);
  std::vector<ChipInfo> searched;
  for (const ChipInfo* c : candidates) searched.push_back(*c);
  throw GpioError(fmt::format("[{}] no line named \"{}\" on {}. Fix: use a name that gpioinfo lists{}, or an offset "
                              "with chip",
                              spec.key, spec.line, chip_list(searched),
                              spec.chip.empty() ? "" : ", or check chip is the right one for this board"));
}

std::unique_ptr<Line> GpiodBank::request(const LineSpec& spec, const ResolvedLine& where, LineRequest r) {
  r.chip_path = where.chip_path;
  r.offset = where.offset;
  r.consumer = consumer_;
  int error = 0;
  auto line = seam_->request(r, error);
  if (line) return line;
  if (error == EBUSY) {
    const std::string holder = seam_->consumer(where.chip_path, where.offset);
    throw GpioError(fmt::format("[{}] {} is already in use{}. Fix: stop the program that holds it (gpioinfo shows "
                                "each line's user), or wire this to another line and change [{}] line",
                                spec.key, where.describe(), holder.empty() ? "" : fmt::format(" by \"{}\"", holder),
                                spec.key));
  }
  if (is_denial(error)) permission_denied(spec, where.chip_path, error);
  throw GpioError(fmt::format("[{}] cannot request {}: {}. Fix: check that no kernel driver or device-tree overlay "
                              "claims the pin",
                              spec.key, where.describe(), std::strerror(error)));
}

GpiodInput& GpiodBank::add_input(const LineSpec& spec) {
  const ResolvedLine where = resolve(spec);
  LineRequest r;
  r.bias = spec.bias;
  r.edges = true;
  auto line = request(spec, where, r);
  bool high = false;
  if (const int e = line->get(high); e != 0)
    throw GpioError(fmt::format("[{}] cannot read {}: {}", spec.key, where.describe(), std::strerror(-e)));
  inputs_.push_back(std::make_unique<GpiodInput>(spec, where, std::move(line), high));
  return *inputs_.back();
}

GpiodOutput& GpiodBank::add_output(const LineSpec& spec) {
  const ResolvedLine where = resolve(spec);
  LineRequest r;
  r.output = true;
  r.initial_high = spec.initial != spec.active_low;  // safe from the first instant, not after a write
  auto line = request(spec, where, r);
  outputs_.push_back(std::make_unique<GpiodOutput>(spec, where, std::move(line)));
  return *outputs_.back();
}

void GpiodBank::service(int timeout_ms) {
  std::vector<pollfd> fds;
  std::vector<GpiodInput*> who;
  fds.push_back({wake_fd_, POLLIN, 0});
  who.push_back(nullptr);
  std::int64_t deadline = Debouncer::kNever;
  for (auto& in : inputs_) {
    deadline = std::min(deadline, in->deadline());
    if (in->line().event_fd() < 0) continue;
    bool ok = false;
    if (in->read(ok) == Status::io_error) continue;  // a failed line is not polled again
    fds.push_back({in->line().event_fd(), POLLIN, 0});
    who.push_back(in.get());
  }
  if (deadline != Debouncer::kNever) {
    const std::int64_t left_ms = std::max<std::int64_t>(0, (deadline - monotonic_ns() + 999999) / 1000000);
    timeout_ms = timeout_ms < 0 ? static_cast<int>(std::min<std::int64_t>(left_ms, 60000))
                                : std::min(timeout_ms, static_cast<int>(std::min<std::int64_t>(left_ms, 60000)));
  }
  const int n = poll(fds.data(), fds.size(), timeout_ms);
  const std::int64_t now = monotonic_ns();
  if (n > 0) {
    if (fds[0].revents & POLLIN) {
      std::uint64_t v = 0;
      [[maybe_unused]] const auto got = ::read(wake_fd_, &v, sizeof v);
    }
    for (std::size_t i = 1; i < fds.size(); ++i) {
      if (fds[i].revents == 0) continue;
      GpiodInput& in = *who[i];
      if (fds[i].revents & (POLLERR | POLLHUP | POLLNVAL)) {
        in.fail();
        continue;
      }
      std::array<RawEdge, 16> edges{};
      const int got = in.line().read_edges(edges.data(), static_cast<int>(edges.size()));
      if (got < 0) {
        if (got != -EAGAIN && got != -EINTR) in.fail();
        continue;
      }
      for (int k = 0; k < got; ++k) {
        RawEdge e = edges[static_cast<std::size_t>(k)];
        // Edge stamps are CLOCK_MONOTONIC (kernel uAPI v2's default, and v1's since Linux 5.7); a
        // stamp from another timeline would stall the debounce, so such a stamp becomes "now".
        if (e.timestamp_ns <= 0 || std::abs(e.timestamp_ns - now) > 10'000'000'000LL) e.timestamp_ns = now;
        in.ingest(e);
      }
    }
  }
  for (auto& in : inputs_) in->expire(now);
}

void GpiodBank::run() {
  while (!stopping_.load()) service(-1);
}

void GpiodBank::start() {
  if (thread_.joinable() || inputs_.empty()) return;
  stopping_.store(false);
  thread_ = std::thread([this] { run(); });
}

void GpiodBank::stop() {
  if (!thread_.joinable()) return;
  stopping_.store(true);
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto put = ::write(wake_fd_, &one, sizeof one);
  thread_.join();
}

}  // namespace papilio::hal::gpiod
