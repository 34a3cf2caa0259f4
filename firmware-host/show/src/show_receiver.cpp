#include "papilio/show/show_receiver.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "papilio/hal/clock.hpp"
#include "papilio/show/osc_liblo.hpp"

namespace papilio::show {
namespace {

[[noreturn]] void refuse(const char* section, const std::string& what, int err, const char* fix) {
  throw std::runtime_error(std::string("[") + section + "] " + what + ": " + std::strerror(err) + ". Fix: " + fix);
}

// A UDP socket bound to `addr`:`port` (host order), non-blocking, sharing the port with the other
// show software on the machine (a visualiser, OLA) as receivers of broadcast and multicast do.
int bound_socket(std::uint32_t addr, std::uint16_t port, const char* section) {
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) refuse(section, "cannot open a UDP socket", errno, "check the system's limits on open files");
  const int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(port);
  sa.sin_addr.s_addr = htonl(addr);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    const int err = errno;
    close(fd);
    refuse(section, "cannot listen on " + format_ipv4(addr) + ":" + std::to_string(port), err,
           "check that interface is this board's address and that nothing else holds the port without sharing it");
  }
  return fd;
}

// The directed broadcast address of the interface whose address is `iface` (0: none, or no such
// interface): Art-Net consoles broadcast ArtDmx to it.
std::uint32_t broadcast_of(std::uint32_t iface) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return 0;
  std::uint32_t out = 0;
  for (const ifaddrs* i = list; i; i = i->ifa_next) {
    if (!i->ifa_addr || i->ifa_addr->sa_family != AF_INET || !(i->ifa_flags & IFF_BROADCAST) || !i->ifa_broadaddr)
      continue;
    if (ntohl(reinterpret_cast<const sockaddr_in*>(i->ifa_addr)->sin_addr.s_addr) != iface) continue;
    out = ntohl(reinterpret_cast<const sockaddr_in*>(i->ifa_broadaddr)->sin_addr.s_addr);
    break;
  }
  freeifaddrs(list);
  return out;
}

}  // namespace

ShowReceiver::ShowReceiver(const ShowSettings& s)
    : inputs_(s.sacn.patch, s.artnet.patch), osc_allow_(s.osc.patch.allow) {
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0)
    throw std::runtime_error(std::string("show inputs: cannot make an eventfd: ") + std::strerror(errno));
  try {
    if (s.sacn.patch.enabled) open_input(s.sacn, Proto::sacn, "sacn");
    if (s.artnet.patch.enabled) open_input(s.artnet, Proto::artnet, "artnet");
    if (s.osc.patch.enabled) open_input(s.osc, Proto::osc, "osc");
  } catch (...) {
    for (const Socket& k : sockets_) close(k.fd);
    close(wake_fd_);
    throw;
  }
}

void ShowReceiver::open_input(const InputSettings& in, Proto proto, const char* section) {
  std::uint32_t iface = 0;
  parse_ipv4(in.interface, iface);  // read_sacn/read_artnet checked it
  // Unicast (and, for Art-Net, the packets a console sends this node directly) on the interface.
  sockets_.push_back({bound_socket(iface, in.port, section), proto});
  std::string what = proto == Proto::osc
                         ? "OSC on " + in.interface + ":" + std::to_string(in.port)
                         : std::string(proto == Proto::sacn ? "sACN" : "Art-Net") + " universe " +
                               std::to_string(in.patch.universe) + " at " + std::to_string(in.patch.address) + " on " +
                               in.interface + ":" + std::to_string(in.port);
  if (proto == Proto::sacn) {
    sacn_iface_ = iface;
    sacn_port_ = in.port;
    sacn_universe_ = in.patch.universe;
    sacn_multicast_ = in.multicast;
  }
  if (proto == Proto::sacn && in.multicast) {
    // E1.31 section 9.3.1: the universe's group, joined on the configured interface only. Bound to
    // the group's address, the socket takes that group's datagrams and nothing else.
    const std::uint32_t group = e131::multicast_group(in.patch.universe);
    const int fd = bound_socket(group, in.port, section);
    // ip_mreq (the group and the interface's address), not ip_mreqn: the interface is named by
    // its address, and qemu-user (the arm64 tests) mistranslates ip_mreqn's index into ENODEV.
    ip_mreq m{};
    m.imr_multiaddr.s_addr = htonl(group);
    m.imr_interface.s_addr = htonl(iface);
    if (setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &m, sizeof m) != 0) {
      const int err = errno;
      close(fd);
      refuse(section, "cannot join " + format_ipv4(group) + " on " + in.interface, err,
             "check that interface is the show network's, or set multicast = false for unicast sACN only");
    }
    sockets_.push_back({fd, proto});
    what += " and " + format_ipv4(group);
  }
  if (proto == Proto::artnet) {
    // Art-Net 4: a console broadcasts ArtDmx to its network unless a node asked for unicast. A
    // socket bound to the interface's own broadcast address takes those, and no other network's.
    if (const std::uint32_t bcast = broadcast_of(iface); bcast != 0 && bcast != iface) {
      sockets_.push_back({bound_socket(bcast, in.port, section), proto});
      what += " and " + format_ipv4(bcast);
    }
  }
  if (!in.patch.allow.empty()) what += ", from " + std::to_string(in.patch.allow.size()) + " allowed source(s)";
  banner_ += (banner_.empty() ? "" : "; ") + what;
}

ShowReceiver::~ShowReceiver() {
  stop();  // the sync group's socket, if any, is among sockets_
  for (const Socket& k : sockets_) close(k.fd);
  close(wake_fd_);
}

void ShowReceiver::start() {
  if (thread_.joinable()) return;
  mailbox_.publish(ShowSnapshot{inputs_.state(), inputs_.counters(), 0});
  direct_mailbox_.publish(inputs_.direct());
  // Made here, so the thread allocates nothing once it runs.
  fds_.clear();
  for (const Socket& k : sockets_) fds_.push_back({k.fd, POLLIN, 0});
  fds_.push_back({wake_fd_, POLLIN, 0});
  thread_ = std::thread([this] { run(); });
}

void ShowReceiver::stop() {
  if (!thread_.joinable()) return;
  stopping_.store(true);
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = write(wake_fd_, &one, sizeof one);
  thread_.join();
}

void ShowReceiver::join_sync_group(std::uint16_t address, std::int64_t now_ns) {
  sync_group_ = address;
  sync_joined_ns_ = now_ns;
  // One sync group at a time: the one joined before is left (its socket closed), so a source that
  // names address after address costs one socket, not one each.
  if (sync_fd_ >= 0) {
    for (std::size_t i = 0; i < sockets_.size(); ++i)
      if (sockets_[i].fd == sync_fd_) {
        sockets_.erase(sockets_.begin() + static_cast<long>(i));
        fds_.erase(fds_.begin() + static_cast<long>(i));
        break;
      }
    close(sync_fd_);
    sync_fd_ = -1;
  }
  const std::uint32_t group = e131::multicast_group(address);
  try {
    const int fd = bound_socket(group, sacn_port_, "sacn");
    ip_mreq m{};
    m.imr_multiaddr.s_addr = htonl(group);
    m.imr_interface.s_addr = htonl(sacn_iface_);
    if (setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &m, sizeof m) != 0) {
      const int err = errno;
      close(fd);
      spdlog::warn("papilio run: show input: cannot join {}, the sync address {}'s group: {}; data that waits for its "
                   "sync packets is taken once they stop (E1.31 section 11.1.2)",
                   format_ipv4(group), address, std::strerror(err));
      return;
    }
    sync_fd_ = fd;
    sockets_.push_back({fd, Proto::sacn});
    fds_.insert(fds_.end() - 1, pollfd{fd, POLLIN, 0});  // before wake_fd_, which stays last
    spdlog::info("papilio run: show input: joined {} for the sync address {}", format_ipv4(group), address);
  } catch (const std::exception& e) {
    spdlog::warn("papilio run: show input: {}", e.what());
  }
}

void ShowReceiver::log_refusal(std::uint32_t ip, std::int64_t now_ns) {
  if (auto line = warnings_.admit(Refusal::any, now_ns,
                                  std::string("papilio run: show input: dropped a packet from ") + format_ipv4(ip) +
                                      ": " + inputs_.last_refusal_protocol() + ", " + inputs_.last_refusal_rule() +
                                      " (docs/show-control.md, \"What papilio drops, and counts\")"))
    spdlog::warn("{}", *line);
}

void ShowReceiver::run() {
  std::uint32_t direct_serial = 0, direct_losses = 0;
  std::array<std::uint8_t, 1500> buf{};  // an Ethernet frame's payload: the largest E1.31 is 638
  // Each socket is drained at most this many datagrams a round, so expiry and publishing go on
  // under a flood, and the two protocols take turns.
  constexpr int kBurst = 256;
  while (!stopping_.load()) {
    // The loss timeout is checked at least every 50 ms.
    if (poll(fds_.data(), fds_.size(), 50) < 0 && errno != EINTR) break;
    bool changed = false;
    for (std::size_t i = 0; i < sockets_.size(); ++i) {
      if ((fds_[i].revents & POLLIN) == 0) continue;
      for (int n = 0; n < kBurst; ++n) {
        sockaddr_in from{};
        socklen_t len = sizeof from;
        const ssize_t got =
            recvfrom(sockets_[i].fd, buf.data(), buf.size(), MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &len);
        if (got < 0) break;  // EAGAIN: drained
        // MSG_TRUNC: a datagram longer than the buffer gives its whole length, and decodes as
        // the truncation it is (no E1.31 or Art-Net packet is that long).
        const std::size_t size = std::min(static_cast<std::size_t>(got), buf.size());
        const std::span<const std::uint8_t> d(buf.data(), static_cast<std::size_t>(got) > buf.size() ? 0 : size);
        const std::uint32_t ip = ntohl(from.sin_addr.s_addr);
        const std::int64_t now_ns = hal::monotonic_ns();
        const double now_s = static_cast<double>(now_ns) * 1e-9;
        const std::uint64_t accepted = inputs_.counters().accepted, refusals = inputs_.refusals();
        switch (sockets_[i].proto) {
          case Proto::sacn: inputs_.on_e131(d, ip, now_s); break;
          case Proto::artnet: inputs_.on_artnet(d, ip, ntohs(from.sin_port), now_s); break;
          case Proto::osc: osc::dispatch(inputs_, std::span<std::uint8_t>(buf.data(), d.size()), ip, osc_allow_); break;
        }
        if (inputs_.counters().accepted != accepted) accepted_ns_ = now_ns;
        if (inputs_.refusals() != refusals) log_refusal(ip, now_ns);
        changed = true;
      }
    }
    const std::uint32_t losses = inputs_.state().loss_serial;
    inputs_.expire(static_cast<double>(hal::monotonic_ns()) * 1e-9);
    if (changed || losses != inputs_.state().loss_serial)
      mailbox_.publish(ShowSnapshot{inputs_.state(), inputs_.counters(), accepted_ns_});
    const DirectState& direct = inputs_.direct();
    if (direct.serial != direct_serial || direct.loss_serial != direct_losses) {
      direct_serial = direct.serial;
      direct_losses = direct.loss_serial;
      direct_mailbox_.publish(direct);
    }
    const std::uint16_t sync = inputs_.sync_address();
    // A new sync address is joined at once the first time, then at most once a second.
    if (sacn_multicast_ && sync != 0 && sync != sacn_universe_ && sync != sync_group_) {
      const std::int64_t now_ns = hal::monotonic_ns();
      if (sync_group_ == 0 || now_ns - sync_joined_ns_ >= 1'000'000'000) join_sync_group(sync, now_ns);
    }
  }
}

}  // namespace papilio::show
