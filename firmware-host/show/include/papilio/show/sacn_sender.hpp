#pragma once
// papilio as the conductor (docs/show-control.md, "sACN out"): each tick's joint angles of its
// butterflies go out as E1.31 data packets in the direct personality, butterfly b on universe
// `universe + b`, followed by one universe synchronisation packet, so every node applies the same
// tick's frame together (E1.31-2018 section 11). The tick hands the frame over through a
// latest-value mailbox and a wake; a thread of the sender's own does the sockets, so the tick never
// waits on the network. Every 10 s it lists its universes in a universe discovery packet (section
// 12), as consoles and sACNView expect of a source. Nothing is sent without [sacn_out].
#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "papilio/hal/bus_thread_signal.hpp"
#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/hal/limited_warnings.hpp"
#include "papilio/show/direct_personality.hpp"
#include "papilio/show/e131.hpp"
#include "papilio/show/show_settings.hpp"

namespace papilio::show {

/// One tick's joints for every butterfly the conductor publishes, as direct-personality values.
struct ConductorFrame {
  /// Universes one conductor sends a tick (one butterfly each); the flock's count is bounded by it.
  static constexpr int kMaxButterflies = 64;
  int butterflies = 0;
  int joints = 0;  ///< per butterfly
  std::array<std::array<std::uint16_t, kMaxDirectJoints>, kMaxButterflies> value{};
  /// The tick's sequence number, which every universe's data packet and the sync packet carry: the
  /// tick's number mod 256, so a node's trace names the conductor's tick (a frame replaced before
  /// it was sent leaves a gap, counted as `replaced`).
  std::uint8_t sequence = 0;
};

/// What the sender did, for the run's summary.
struct SenderCounters {
  std::uint64_t frames = 0;     ///< frames sent (each: a data packet a universe, and a sync packet)
  std::uint64_t packets = 0;    ///< datagrams sent, of every kind
  std::uint64_t replaced = 0;   ///< frames the tick handed over that a newer one replaced before sending
  std::uint64_t errors = 0;     ///< datagrams the network refused
  std::uint64_t sync = 0;       ///< of the packets sent, universe synchronisation packets (section 11)
  std::uint64_t discovery = 0;  ///< of the packets sent, universe discovery packets (section 12)
};

/// The universe of butterfly `b`: the flock's butterflies on consecutive universes from the first.
constexpr std::uint16_t conductor_universe(const SacnOutSettings& s, int b) {
  return static_cast<std::uint16_t>(s.universe + b);
}

class SacnSender {
 public:
  /// Opens the socket, bound to [sacn_out]'s interface. `cid`: the source's (configured, or this
  /// machine's). Throws std::runtime_error naming the section, what failed and a fix.
  SacnSender(const SacnOutSettings& s, const e131::Cid& cid);
  ~SacnSender();
  SacnSender(const SacnSender&) = delete;
  SacnSender& operator=(const SacnSender&) = delete;

  /// Starts the thread.
  void start();
  /// Sends each universe's Stream_Terminated three times (section 6.2.6), stops and joins the thread.
  void stop();
  /// The tick's side, wait-free: the newest frame, sent as soon as the thread wakes.
  void publish(const ConductorFrame& f) {
    if (mailbox_.publish(f)) replaced_.fetch_add(1, std::memory_order_relaxed);
    signal_.wake();
  }
  /// What was sent (read after stop(), or while running from any thread: each counter is an
  /// atomic of its own, so a reading may be a packet apart from another). Wait-free.
  SenderCounters counters() const;
  /// One line for the run's banner: where it sends.
  const std::string& banner() const { return banner_; }

 private:
  void run();
  void send_frame(const ConductorFrame& f, bool terminated);
  /// Every 10 s (and with the first frame): the universes it sends on, in one discovery packet on
  /// universe 64214 (section 12).
  void send_discovery(const ConductorFrame& f);
  bool send(std::span<const std::uint8_t> packet, std::uint16_t universe);

  SacnOutSettings s_;
  e131::Cid cid_;
  int fd_ = -1;
  std::thread thread_;
  hal::BusThreadSignal signal_;
  hal::LatestMailbox<ConductorFrame> mailbox_;
  ConductorFrame last_{};  // the thread's: the newest frame sent (its terminations repeat it)
  bool sent_any_ = false;
  std::int64_t discovered_ns_ = 0;  // the thread's: when the last discovery packet went (0: none yet)
  std::array<std::uint8_t, e131::kDataPacketMax> packet_{};
  std::array<std::uint8_t, 512> slots_{};
  std::atomic<std::uint64_t> frames_{0}, packets_{0}, replaced_{0}, errors_{0}, sync_{0}, discovery_{0};
  enum class Trouble : std::uint8_t { send, count };
  hal::LimitedWarnings<Trouble> warnings_;
  std::string banner_;
};

}  // namespace papilio::show
