// show::SacnSender, papilio as the conductor, over loopback (docs/show-control.md, "sACN out"):
// each frame the tick publishes goes out as one data packet a butterfly's universe, then one sync
// packet on the sync address (ANSI E1.31-2018 section 11), with a universe discovery packet the
// first time (section 12), every packet as table 4-1, 4-2 or 4-3 lays it out (papilio's decoder and ShowInputs take
// them back), and stop() sends Stream_Terminated three times (section 6.2.6). Under ThreadSanitizer (the tsan preset)
// these are the sender thread's race checks.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <thread>
#include <vector>

#include "../../support/slow_builds.hpp"
#include "../../support/udp.hpp"
#include "papilio/app/run/show_network.hpp"
#include "papilio/show/sacn_sender.hpp"
#include "papilio/show/show_inputs.hpp"

namespace {

using namespace std::chrono_literals;
namespace show = papilio::show;
namespace e131 = papilio::show::e131;
using Bytes = std::vector<std::uint8_t>;

// A socket on 127.0.0.1:`port` that the sender's unicast reaches.
struct Listener {
  int fd = socket(AF_INET, SOCK_DGRAM, 0);
  explicit Listener(std::uint16_t port) {
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(port);
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa), 0);
  }
  ~Listener() { close(fd); }
  // The next datagram, or none within `limit`.
  Bytes next(std::chrono::milliseconds limit = 5000ms) const {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(limit.count() * papilio::testing::slow_factor())) != 1) return {};
    Bytes b(1500);
    const ssize_t n = recv(fd, b.data(), b.size(), 0);
    b.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
    return b;
  }
};

show::SacnOutSettings unicast_to(std::uint16_t port) {
  show::SacnOutSettings s;
  s.enabled = true;
  s.interface = "127.0.0.1";
  s.interface_ip = INADDR_LOOPBACK;
  s.destination = INADDR_LOOPBACK;
  s.port = port;
  s.universe = 40;
  s.address = 11;
  s.priority = 120;
  s.sync_universe = 40;
  s.source_name = "conductor under test";
  return s;
}

TEST(SacnSender, EachFrameIsADataPacketAButterflyThenASyncPacket) {
  const std::uint16_t port = papilio::testing::free_udp_port();
  Listener rx(port);
  e131::Cid cid{};
  cid.fill(0x3c);
  show::SacnSender tx(unicast_to(port), cid);
  tx.start();
  show::ConductorFrame f;
  f.butterflies = 2;
  f.joints = 3;
  f.value[0] = {1, 32768, 65535};
  f.value[1] = {0x1234, 0x5678, 0x9abc};
  f.sequence = 200;
  tx.publish(f);
  // A node's inputs, patched to the second butterfly's universe (40 + 1) at slot 11.
  show::Patch p;
  p.enabled = true;
  p.universe = 41;
  p.address = 11;
  p.personality = show::Personality::direct;
  p.joints = 3;
  show::ShowInputs node(p, show::Patch{});
  for (int universe : {40, 41}) {
    const Bytes d = rx.next();
    const e131::Packet k = e131::decode(d);
    ASSERT_TRUE(k.ok()) << e131::to_string(k.error);
    ASSERT_EQ(k.kind, e131::Kind::data);
    EXPECT_EQ(k.cid, cid);
    EXPECT_EQ(k.data.universe, universe);
    EXPECT_EQ(k.data.sequence, 200);
    EXPECT_EQ(k.data.priority, 120);
    EXPECT_EQ(k.data.sync_address, 40);
    EXPECT_EQ(k.data.source_name, "conductor under test");
    EXPECT_EQ(k.data.slots.size(), 10u + 6u);  // the slots through the personality's last
    node.on_e131(d, INADDR_LOOPBACK, 0.0);
  }
  const Bytes s = rx.next();
  const e131::Packet k = e131::decode(s);
  ASSERT_TRUE(k.ok());
  ASSERT_EQ(k.kind, e131::Kind::sync);
  EXPECT_EQ(k.sync.sync_address, 40);
  EXPECT_EQ(k.sync.sequence, 200);
  node.on_e131(s, INADDR_LOOPBACK, 0.001);
  // With the first frame, the universe discovery packet (section 12): the universes it sends on,
  // sorted, each once (40 carries data and sync).
  // The packet holds views into its bytes: they must outlive it.
  const Bytes discovery_bytes = rx.next();
  const e131::Packet disc = e131::decode(discovery_bytes);
  ASSERT_TRUE(disc.ok()) << e131::to_string(disc.error);
  ASSERT_EQ(disc.kind, e131::Kind::discovery);
  EXPECT_EQ(disc.discovery.universe_count, 2u);
  EXPECT_EQ(disc.discovery.source_name, "conductor under test");
  EXPECT_EQ(node.direct().levels.value[0], 0x1234);
  EXPECT_EQ(node.direct().levels.value[2], 0x9abc);
  // A second frame: the node, synchronised now, holds it until its sync packet.
  f.sequence = 201;
  f.value[1][0] = 0x4321;
  tx.publish(f);
  for (int i = 0; i < 2; ++i) node.on_e131(rx.next(), INADDR_LOOPBACK, 0.01);
  EXPECT_EQ(node.direct().levels.value[0], 0x1234);
  EXPECT_EQ(node.counters().held_for_sync, 1u);
  node.on_e131(rx.next(), INADDR_LOOPBACK, 0.011);
  EXPECT_EQ(node.direct().levels.value[0], 0x4321);
  EXPECT_EQ(node.counters().synced, 1u);
  tx.stop();
  // Three Stream_Terminated packets a universe (section 6.2.6), with no sync packet after them.
  int terminated = 0;
  for (Bytes b = rx.next(500ms); !b.empty(); b = rx.next(500ms)) {
    const e131::Packet t = e131::decode(b);
    ASSERT_TRUE(t.ok());
    ASSERT_EQ(t.kind, e131::Kind::data);
    EXPECT_TRUE(t.data.terminated);
    EXPECT_EQ(t.data.sync_address, 0);
    ++terminated;
  }
  EXPECT_EQ(terminated, 6);
  const show::SenderCounters c = tx.counters();
  EXPECT_EQ(c.frames, 2u);
  EXPECT_EQ(c.packets, 7u + 6u);  // the discovery packet once: the next is 10 s later
  EXPECT_EQ(c.sync, 2u);          // one a frame; none after the terminations
  EXPECT_EQ(c.discovery, 1u);
  EXPECT_EQ(c.errors, 0u);
}

// A conductor that flies a flock publishes each butterfly's joints on its own universe, from the
// first, in the butterfly's own joint order: three butterflies of 2, 3 and 1 joints on 40, 41, 42.
TEST(Conductor, PublishesEachButterflyOfAFlockOnItsOwnUniverse) {
  const std::uint16_t port = papilio::testing::free_udp_port();
  Listener rx(port);
  e131::Cid cid{};
  cid.fill(0x5a);
  show::SacnSender tx(unicast_to(port), cid);
  std::vector<papilio::control::JointSpec> joints;
  for (const int b : {0, 1, 0, 1, 2, 1}) {  // interleaved in the config, as a user may write them
    papilio::control::JointSpec j;
    j.butterfly = b;
    j.min_deg = -90.0;
    j.max_deg = 90.0;
    joints.push_back(j);
  }
  papilio::app::Conductor conductor(tx, joints, 3);
  tx.start();
  papilio::control::TickSample x;
  x.joints = 6;
  x.tick = 7;
  const std::array<double, 6> cmd{-90.0, 45.0, 90.0, -45.0, 0.0, 30.0};
  for (std::size_t j = 0; j < cmd.size(); ++j) x.cmd_deg[j] = cmd[j];
  conductor.on_tick(x);
  // Per universe, the joints of its butterfly, in config order.
  const std::vector<std::vector<std::size_t>> expect{{0, 2}, {1, 3, 5}, {4}};
  for (std::size_t b = 0; b < 3; ++b) {
    show::Patch p;
    p.enabled = true;
    p.universe = static_cast<std::uint16_t>(40 + b);
    p.address = 11;
    p.personality = show::Personality::direct;
    p.joints = static_cast<int>(expect[b].size());
    show::ShowInputs node(p, show::Patch{});
    const Bytes d = rx.next();
    const e131::Packet k = e131::decode(d);
    ASSERT_TRUE(k.ok()) << e131::to_string(k.error);
    ASSERT_EQ(k.kind, e131::Kind::data);
    EXPECT_EQ(k.data.universe, 40 + b);
    EXPECT_EQ(k.data.sequence, 7);
    EXPECT_EQ(k.data.slots.size(), 10u + 6u) << "slots for the butterfly with the most joints";
    node.on_e131(d, INADDR_LOOPBACK, 0.0);
    for (std::size_t k2 = 0; k2 < expect[b].size(); ++k2)
      EXPECT_EQ(node.direct().levels.value[k2], show::direct_value(cmd[expect[b][k2]], -90.0, 90.0))
          << "butterfly " << b << ", joint " << k2;
  }
  tx.stop();
}

TEST(SacnSender, DatagramsTheNetworkRefusesAreCountedAsSendErrorsNotAsSent) {
  // The limited broadcast address without SO_BROADCAST: the kernel refuses every sendto (EACCES),
  // as it would a route that is gone.
  show::SacnOutSettings s = unicast_to(5568);
  s.destination = INADDR_BROADCAST;
  show::SacnSender tx(s, e131::Cid{});
  tx.start();
  show::ConductorFrame f;
  f.butterflies = 1;
  f.joints = 2;
  tx.publish(f);
  for (int i = 0; i < 500 && tx.counters().frames == 0; ++i) std::this_thread::sleep_for(10ms);
  tx.stop();
  const show::SenderCounters c = tx.counters();
  EXPECT_EQ(c.frames, 1u);
  EXPECT_EQ(c.packets, 0u);
  EXPECT_EQ(c.sync, 0u);
  EXPECT_EQ(c.discovery, 0u);
  // The frame's data and sync packets, the discovery packet, and three Stream_Terminated.
  EXPECT_EQ(c.errors, 6u);
}

TEST(SacnSender, AnInterfaceThatIsNotThisMachinesIsRefusedWithAFix) {
  show::SacnOutSettings s = unicast_to(5568);
  s.interface = "192.0.2.77";  // TEST-NET-1: never this machine's
  s.interface_ip = 0xc000024d;
  try {
    show::SacnSender tx(s, e131::Cid{});
    FAIL() << "bound to an address this machine has not";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("[sacn_out] cannot send from 192.0.2.77"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("Fix:"), std::string::npos);
  }
}

}  // namespace
