#pragma once
// The show-control inputs' sockets and their thread (docs/show-control.md): UDP bound to the
// configured interface and port, the sACN universe's multicast group joined on that interface, and
// every datagram through ShowInputs. A flood never reaches the control loop: the thread absorbs it
// and publishes the newest ShowSnapshot through a latest-value mailbox, which the loop takes once a
// tick, wait-free.
#include <poll.h>

#include <atomic>
#include <string>
#include <thread>
#include <vector>

#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/hal/limited_warnings.hpp"
#include "papilio/show/show_inputs.hpp"
#include "papilio/show/show_settings.hpp"

namespace papilio::show {

/// What crosses from the receiver thread to the loop.
struct ShowSnapshot {
  ShowState state;
  ShowCounters counters;
  /// When (hal::monotonic_ns) the newest accepted packet arrived: the loop's packet-to-effect time.
  std::int64_t accepted_ns = 0;
};

class ShowReceiver {
 public:
  /// Opens and binds the sockets of the inputs `s` turns on. Throws std::runtime_error whose text
  /// names the section, what failed and a fix.
  explicit ShowReceiver(const ShowSettings& s);
  ~ShowReceiver();
  ShowReceiver(const ShowReceiver&) = delete;
  ShowReceiver& operator=(const ShowReceiver&) = delete;

  /// Starts the thread.
  void start();
  /// Stops and joins it (the destructor does too).
  void stop();
  /// The loop's side: copies out the newest snapshot when one came since the last take().
  bool take(ShowSnapshot& out) { return mailbox_.take(out); }
  /// The loop's joints' side (the direct personality): copies out the newest frame, or the news
  /// of its loss, when one came since the last take_direct(). Wait-free.
  bool take_direct(DirectState& out) { return direct_mailbox_.take(out); }
  /// One line for the run's banner: what listens where.
  const std::string& banner() const { return banner_; }

 private:
  enum class Proto { sacn, artnet, osc };
  struct Socket {
    int fd = -1;
    Proto proto;
  };
  void open_input(const InputSettings& in, Proto proto, const char* section);
  /// Joins the multicast group of the sync address the sACN source names (section 6.3.3.1: its
  /// sync packets go there), leaving the one joined before; on the receiver's thread.
  void join_sync_group(std::uint16_t address, std::int64_t now_ns);
  void run();
  /// Logs (rate-limited) the rule the datagram from `ip` just broke.
  void log_refusal(std::uint32_t ip, std::int64_t now_ns);

  ShowInputs inputs_;
  std::vector<std::uint32_t> osc_allow_;
  std::vector<Socket> sockets_;
  int wake_fd_ = -1;         // an eventfd: stop() wakes the thread's poll with it
  std::vector<pollfd> fds_;  // the thread's poll set: the sockets, then wake_fd_
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  hal::LatestMailbox<ShowSnapshot> mailbox_;
  hal::LatestMailbox<DirectState> direct_mailbox_;
  // The sACN universe's group is joined at start; a sync address's group when a source names it.
  std::uint32_t sacn_iface_ = 0;
  std::uint16_t sacn_port_ = 0, sacn_universe_ = 0;
  bool sacn_multicast_ = false;
  std::uint16_t sync_group_ = 0;  // the sync address whose group is joined (0: none beyond the universe's)
  int sync_fd_ = -1;              // its socket, one of sockets_
  std::int64_t sync_joined_ns_ = 0;
  std::int64_t accepted_ns_ = 0;  // the thread's own
  // The log of refused datagrams: one line every two seconds at most, so a console sending garbage
  // 40 times a second does not fill the journal (the counters have every one).
  enum class Refusal : std::uint8_t { any, count };
  hal::LimitedWarnings<Refusal> warnings_;
  std::string banner_;
};

}  // namespace papilio::show
