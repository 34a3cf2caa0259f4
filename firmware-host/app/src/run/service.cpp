#include "papilio/app/run/service.hpp"

#include <fmt/format.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <syslog.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>

#include "papilio/app/files/atomic_file.hpp"
#include "papilio/hal/clock.hpp"

#ifndef PAPILIO_VERSION
#define PAPILIO_VERSION "0.0.0"
#endif

namespace papilio::app {

namespace {

constexpr std::int64_t kStatusEveryNs = 1000000000LL;  // the status file is rewritten once a second

// The "<N>" prefix of sd-daemon(3) for a spdlog level, which the journal turns into the line's priority.
class JournalLevelFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    std::string_view p;
    switch (msg.level) {
      case spdlog::level::trace:
      case spdlog::level::debug: p = SD_DEBUG; break;
      case spdlog::level::info: p = SD_INFO; break;
      case spdlog::level::warn: p = SD_WARNING; break;
      case spdlog::level::err: p = SD_ERR; break;
      case spdlog::level::critical: p = SD_CRIT; break;
      default: break;
    }
    dest.append(p.data(), p.data() + p.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JournalLevelFlag>(); }
};

}  // namespace

bool watchdog_should_pet(std::int64_t last_petted_tick, const LoopPulse& now, std::int64_t stall_ns) {
  return now.tick >= 0 && now.tick > last_petted_tick && now.lateness_ns <= stall_ns;
}

void SystemdNotifier::ready(std::string_view status) {
  sd_notify(0, fmt::format("READY=1\nSTATUS={}", status).c_str());
}
void SystemdNotifier::pet() { sd_notify(0, "WATCHDOG=1"); }
void SystemdNotifier::status(std::string_view text) { sd_notify(0, fmt::format("STATUS={}", text).c_str()); }
void SystemdNotifier::stopping() { sd_notify(0, "STOPPING=1"); }
std::int64_t SystemdNotifier::watchdog_period_ns() const {
  std::uint64_t usec = 0;
  // 0 = keep WATCHDOG_USEC in the environment: the telemetry thread is ours, no child inherits it.
  return sd_watchdog_enabled(0, &usec) > 0 ? static_cast<std::int64_t>(usec) * 1000 : 0;
}

Watchdog::Watchdog(ServiceNotifier& notifier, std::int64_t period_ns, std::int64_t stall_ns)
    : notifier_(notifier), interval_ns_(period_ns / 2), stall_ns_(stall_ns) {}

bool Watchdog::poll(const LoopPulse& pulse, std::int64_t now_ns) {
  if (interval_ns_ <= 0) return false;
  if (petted_ && now_ns - last_pet_ns_ < interval_ns_) return false;
  if (!watchdog_should_pet(last_tick_, pulse, stall_ns_)) return false;
  notifier_.pet();
  last_tick_ = pulse.tick;
  last_pet_ns_ = now_ns;
  petted_ = true;
  ++pets_;
  return true;
}

ServiceMonitor::ServiceMonitor(const control::ControlLoop& loop, const Settings& settings, ServiceNotifier& notifier,
                               std::optional<std::filesystem::path> status_path)
    : loop_(loop),
      notifier_(notifier),
      watchdog_(notifier, notifier.watchdog_period_ns(),
                static_cast<std::int64_t>(std::llround(loop.params().stall_s * 1e9))),
      // Eight looks per period: a pet is due at half of it, so a late look costs at most an eighth.
      watchdog_poll_ns_(std::clamp<std::int64_t>(notifier.watchdog_period_ns() / 8, 1'000'000, 100'000'000)),
      path_(std::move(status_path)),
      snapshot_every_ticks_(std::max<std::int64_t>(1, std::llround(1.0 / settings.period_s()))) {
  info_.pid = static_cast<long>(getpid());
  info_.version = PAPILIO_VERSION;
  info_.config = settings.file;
  info_.period_s = settings.period_s();
  info_.started_unix = static_cast<std::int64_t>(std::time(nullptr));
  for (const auto& b : settings.buses) {
    info_.bus_names.push_back(b.name);
    info_.bus_types.push_back(b.type);
  }
  next_write_ns_ = hal::monotonic_ns();
}

ServiceMonitor::~ServiceMonitor() { finish(); }

StatusSnapshot ServiceMonitor::snapshot(const control::TickSample& s) const {
  StatusSnapshot out;
  out.tick = s.tick;
  out.loop_s = s.t_s;
  out.state = s.state;
  out.reason = loop_.supervisor().reason();
  out.estops = loop_.supervisor().estops();
  out.overruns = loop_.overruns();
  out.guard_clips = loop_.guard_clips();
  out.max_lateness_ns = loop_.lateness().max();
  const auto& buses = loop_.sculpture().buses;
  out.buses = static_cast<int>(buses.size());
  for (std::size_t b = 0; b < buses.size() && b < out.bus.size(); ++b) out.bus[b] = buses[b]->health();
  if (show_) {
    const show::ShowCounters& k = show_->counters;
    const auto v = [&](show::Verdict x) { return k.verdicts[static_cast<std::size_t>(x)]; };
    out.show = true;
    out.show_held = show_->state.held;
    out.show_received = k.received;
    out.show_accepted = k.accepted;
    out.show_malformed = k.malformed;
    out.show_not_allowed = k.not_allowed;
    out.show_out_of_order = v(show::Verdict::out_of_order);
    out.show_refused = v(show::Verdict::lower_priority) + v(show::Verdict::refused_source);
    out.show_losses = k.losses;
    out.show_cues = k.cues;
    out.show_sync = k.sync;
    out.show_sync_ignored = k.sync_ignored;
    out.show_synced = k.synced;
    out.show_sync_timeouts = k.sync_timeouts;
  }
  if (sender_) {
    const show::SenderCounters c = sender_->counters();
    out.sacn_out = true;
    out.sacn_out_frames = c.frames;
    out.sacn_out_packets = c.packets;
    out.sacn_out_sync = c.sync;
    out.sacn_out_discovery = c.discovery;
    out.sacn_out_errors = c.errors;
    out.sacn_out_replaced = c.replaced;
  }
  return out;
}

void ServiceMonitor::on_tick(const control::TickSample& s) {
  lateness_ns_.store(s.lateness_ns, std::memory_order_relaxed);
  tick_.store(s.tick, std::memory_order_release);
  // A snapshot on the first tick, then once a second of loop time.
  if (s.tick % snapshot_every_ticks_ == 0) snapshots_.publish(snapshot(s));
}

bool ServiceMonitor::poll_watchdog() {
  return watchdog_.poll({tick_.load(std::memory_order_acquire), lateness_ns_.load(std::memory_order_relaxed)},
                        hal::monotonic_ns());
}

void ServiceMonitor::watchdog_main() {
  std::unique_lock<std::mutex> lock(watchdog_mutex_);
  while (!watchdog_stop_.wait_for(lock, std::chrono::nanoseconds(watchdog_poll_ns_),
                                  [this] { return watchdog_stopping_; }))
    poll_watchdog();
}

void ServiceMonitor::on_poll() {
  const std::int64_t now = hal::monotonic_ns();
  if (snapshots_.take(latest_)) have_latest_ = true;
  if (!have_latest_ || now < next_write_ns_) return;
  next_write_ns_ = now + kStatusEveryNs;
  std::string line = fmt::format("{}, {} ticks, {} overruns, e-stops {}", control::to_string(latest_.state),
                                 latest_.tick, latest_.overruns, latest_.estops);
  if (line != last_status_line_) {
    notifier_.status(line);
    last_status_line_ = std::move(line);
  }
  if (!path_) return;
  const double uptime_s = std::difftime(std::time(nullptr), static_cast<std::time_t>(info_.started_unix));
  try {
    AtomicWriteOptions once;
    once.keep_backup = false;  // a status is worthless once a newer one is written
    write_file_atomically(path_->string(), format_status(latest_, info_, std::time(nullptr), uptime_s), once);
  } catch (const AtomicWriteError& e) {
    if (!warned_)
      spdlog::warn("papilio run: warning: {}; `papilio status` will not see this run. Fix: run as the packaged "
                   "service (RuntimeDirectory=papilio), or unset RUNTIME_DIRECTORY",
                   e.what());
    warned_ = true;
  }
}

void ServiceMonitor::ready() {
  notifier_.ready(fmt::format("{} joints on {} bus{}, {:g} Hz loop", loop_.sculpture().joints.size(),
                              info_.bus_names.size(), info_.bus_names.size() == 1 ? "" : "es", 1.0 / info_.period_s));
  if (notifier_.watchdog_period_ns() > 0 && !watchdog_thread_.joinable())
    watchdog_thread_ = std::thread([this] { watchdog_main(); });
}

void ServiceMonitor::finish() {
  if (watchdog_thread_.joinable()) {
    {
      const std::lock_guard<std::mutex> lock(watchdog_mutex_);
      watchdog_stopping_ = true;
    }
    watchdog_stop_.notify_one();
    watchdog_thread_.join();
  }
  if (finished_) return;
  finished_ = true;
  notifier_.stopping();
  std::error_code ec;
  if (path_) std::filesystem::remove(*path_, ec);
}

bool stderr_is_journal() {
  const char* js = std::getenv("JOURNAL_STREAM");
  if (!js) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(js, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (fstat(STDERR_FILENO, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

bool adopt_journal_stderr() {
  if (!stderr_is_journal()) return false;
  const int fd = sd_journal_stream_fd("papilio", LOG_WARNING, 1);
  if (fd >= 0) {
    std::fflush(stderr);
    dup2(fd, STDERR_FILENO);
    ::close(fd);
  }
  return true;
}

void init_logging(bool journal_levels) {
  auto logger = std::make_shared<spdlog::logger>("papilio", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  auto formatter = std::make_unique<spdlog::pattern_formatter>();
  if (journal_levels) formatter->add_flag<JournalLevelFlag>('*').set_pattern("%*%v");
  else formatter->set_pattern("%v");
  logger->set_formatter(std::move(formatter));
  logger->set_level(spdlog::level::info);
  spdlog::set_default_logger(std::move(logger));
}

}  // namespace papilio::app
