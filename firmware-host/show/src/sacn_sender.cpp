#include "papilio/show/sacn_sender.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "papilio/hal/clock.hpp"

namespace papilio::show {
namespace {

[[noreturn]] void refuse(const std::string& what, int err, const char* fix) {
  throw std::runtime_error("[sacn_out] " + what + ": " + std::strerror(err) + ". Fix: " + fix);
}

}  // namespace

SacnSender::SacnSender(const SacnOutSettings& s, const e131::Cid& cid) : s_(s), cid_(cid) {
  fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) refuse("cannot open a UDP socket", errno, "check the system's limits on open files");
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(s.interface_ip);
  // From the interface's address, so the packets leave on the show network and name this board.
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    const int err = errno;
    close(fd_);
    refuse("cannot send from " + s.interface, err, "set interface to this board's address on the show network");
  }
  in_addr iface{};
  iface.s_addr = htonl(s.interface_ip);
  // Only multicast needs its interface named; a unicast destination is routed as any datagram
  // (and qemu-user, which runs the arm64 suite, has no IP_MULTICAST_IF).
  if (s.destination == 0 && setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_IF, &iface, sizeof iface) != 0) {
    const int err = errno;
    close(fd_);
    refuse("cannot send multicast on " + s.interface, err,
           "check that interface is the show network's, or set destination to the node's address");
  }
  banner_ = "sACN out from " + s.interface + " to " +
            (s.destination == 0 ? "239.255." + std::to_string(s.universe >> 8) + "." + std::to_string(s.universe & 0xff)
                                : format_ipv4(s.destination)) +
            ":" + std::to_string(s.port) + ", universe " + std::to_string(s.universe) + " at " +
            std::to_string(s.address) + ", priority " + std::to_string(s.priority) +
            (s.sync_universe ? ", synchronised on universe " + std::to_string(s.sync_universe)
                             : std::string(", unsynchronised")) +
            ", CID " + format_uuid(cid);
}

SacnSender::~SacnSender() {
  stop();
  if (fd_ >= 0) close(fd_);
}

void SacnSender::start() {
  if (thread_.joinable()) return;
  signal_.reset();
  thread_ = std::thread([this] { run(); });
}

void SacnSender::stop() {
  if (!thread_.joinable()) return;
  signal_.stop();
  thread_.join();
  // Section 6.2.6: a source that stops sourcing a universe sends three packets with
  // Stream_Terminated, so the nodes lose it at once instead of after 2.5 s.
  if (sent_any_)
    for (int i = 0; i < 3; ++i) {
      last_.sequence = static_cast<std::uint8_t>(last_.sequence + 1);
      send_frame(last_, true);
    }
}

SenderCounters SacnSender::counters() const {
  return {frames_.load(), packets_.load(), replaced_.load(), errors_.load(), sync_.load(), discovery_.load()};
}

bool SacnSender::send(std::span<const std::uint8_t> packet, std::uint16_t universe) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(s_.port);
  // Section 9.3.1: a universe's multicast group is 239.255.{high byte}.{low byte}.
  to.sin_addr.s_addr = htonl(s_.destination != 0 ? s_.destination : e131::multicast_group(universe));
  if (sendto(fd_, packet.data(), packet.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) ==
      static_cast<ssize_t>(packet.size())) {
    packets_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  const int err = errno;
  errors_.fetch_add(1, std::memory_order_relaxed);
  if (auto line = warnings_.admit(Trouble::send, hal::monotonic_ns(),
                                  "papilio run: sACN out: cannot send universe " + std::to_string(universe) + " to " +
                                      format_ipv4(ntohl(to.sin_addr.s_addr)) + ": " + std::strerror(err)))
    spdlog::warn("{}", *line);
  return false;
}

void SacnSender::send_frame(const ConductorFrame& f, bool terminated) {
  e131::DataHeader h;
  h.cid = cid_;
  h.source_name = s_.source_name;
  h.priority = s_.priority;
  h.sync_address = terminated ? 0 : s_.sync_universe;
  h.sequence = f.sequence;
  h.terminated = terminated;
  const int joints = std::clamp(f.joints, 0, kMaxDirectJoints);
  // The slots up to the personality's last: a shorter packet than 512 is valid (section 7.6), and
  // a node reads the slots past its end as 0.
  const std::size_t used = static_cast<std::size_t>(s_.address - 1 + DirectSlots::footprint(joints));
  for (int b = 0; b < std::clamp(f.butterflies, 0, ConductorFrame::kMaxButterflies); ++b) {
    slots_.fill(0);
    encode_direct(slots_, s_.address,
                  std::span(f.value[static_cast<std::size_t>(b)].data(), static_cast<std::size_t>(joints)));
    h.universe = conductor_universe(s_, b);
    send(std::span(packet_.data(),
                   e131::encode_data(packet_, h, std::span(slots_.data(), std::min<std::size_t>(used, 512)))),
         h.universe);
  }
  if (terminated || s_.sync_universe == 0) return;
  // Section 11: after every universe of the tick, the sync packet that releases them together, on
  // the sync address's own group (section 6.3.3.1).
  if (send(std::span(packet_.data(), e131::encode_sync(packet_, cid_, f.sequence, s_.sync_universe)), s_.sync_universe))
    sync_.fetch_add(1, std::memory_order_relaxed);
}

void SacnSender::send_discovery(const ConductorFrame& f) {
  // The universes it sends data or sync packets on, sorted and each once (section 8).
  std::array<std::uint16_t, ConductorFrame::kMaxButterflies + 1> list{};
  std::size_t n = 0;
  for (int b = 0; b < std::clamp(f.butterflies, 0, ConductorFrame::kMaxButterflies); ++b)
    list[n++] = conductor_universe(s_, b);
  if (s_.sync_universe != 0) list[n++] = s_.sync_universe;
  std::sort(list.begin(), list.begin() + static_cast<long>(n));
  n = static_cast<std::size_t>(std::unique(list.begin(), list.begin() + static_cast<long>(n)) - list.begin());
  if (send(std::span(packet_.data(),
                     e131::encode_discovery(packet_, cid_, s_.source_name, 0, 0, std::span(list.data(), n))),
           e131::kDiscoveryUniverse))
    discovery_.fetch_add(1, std::memory_order_relaxed);
}

void SacnSender::run() {
  ConductorFrame f;
  while (auto ticket = signal_.ticket()) {
    if (!mailbox_.take(f)) {
      signal_.wait(*ticket);
      continue;
    }
    send_frame(f, false);
    last_ = f;
    sent_any_ = true;
    frames_.fetch_add(1, std::memory_order_relaxed);
    const std::int64_t now = hal::monotonic_ns();
    if (discovered_ns_ == 0 || static_cast<double>(now - discovered_ns_) * 1e-9 >= e131::kUniverseDiscoveryIntervalS) {
      discovered_ns_ = now;
      send_discovery(f);
    }
  }
  // The last tick's frame, if it came after the last wake the thread saw: the run's last word.
  if (mailbox_.take(f)) {
    send_frame(f, false);
    last_ = f;
    sent_any_ = true;
    frames_.fetch_add(1, std::memory_order_relaxed);
  }
}

}  // namespace papilio::show
