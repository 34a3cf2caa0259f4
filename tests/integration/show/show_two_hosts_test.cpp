// Two hosts (docs/show-control.md, "Conductor and nodes"): two network namespaces joined by a veth
// pair, made and removed by the test. In one a conductor `papilio run` (the sim sculpture) sends
// its joints as sACN ([sacn_out], multicast, with universe sync); in the other a node `papilio run`
// follows them in the direct personality. Both traces carry each tick's bus write on
// CLOCK_MONOTONIC (the namespaces share the machine's clock) and the node's the sequence number and
// arrival of each frame it took, so the test matches every frame the node applied to the
// conductor's tick that sent it: their order, their values, the ticks between them, and the skew
// from the conductor's servo write to the node's (printed as p50, p99 and max, over all the frames
// and over those after the node's phase lock took hold, show::PhaseLock). Real time, a few
// seconds: native Release only (label native-timing), since under the sanitizers or qemu the two
// loops' timing means nothing.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

#include "../../support/trace.hpp"
#include "../modbus/modbus_support.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/control/joint.hpp"

namespace papilio::testing::show_two_hosts {
namespace {

using namespace std::chrono_literals;
using modbus::Child;
using modbus::kBin;
using modbus::kSource;

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

constexpr const char* kConductorIp = "10.78.0.1";
constexpr const char* kNodeIp = "10.78.0.2";

// The two namespaces and their link, removed with the object (deleting a namespace deletes its
// end of the veth pair, and the pair with it).
class TwoHosts {
 public:
  TwoHosts()
      : conductor_(fmt::format("papilio-c{}", getpid())),
        node_(fmt::format("papilio-n{}", getpid())),
        link_(fmt::format("pc{}", getpid() % 100000)) {}
  ~TwoHosts() { sh(fmt::format("ip netns del {} 2>/dev/null; ip netns del {} 2>/dev/null", conductor_, node_)); }
  // False (with the reason) where this machine cannot give them.
  bool make(std::string& why) {
    if (geteuid() != 0) {
      why = "needs root: two network namespaces (ip netns add) and a veth pair between them";
      return false;
    }
    const std::string a = link_ + "a", b = link_ + "b";
    const int rc = sh(fmt::format(
        "ip netns add {c} && ip netns add {n} && ip link add {a} netns {c} type veth peer name {b} netns {n} && "
        "ip -n {c} link set lo up && ip -n {n} link set lo up && "
        "ip -n {c} addr add {ci}/24 dev {a} && ip -n {n} addr add {ni}/24 dev {b} && "
        "ip -n {c} link set {a} up && ip -n {n} link set {b} up && "
        "ip -n {c} route add 224.0.0.0/4 dev {a} && ip -n {n} route add 224.0.0.0/4 dev {b}",
        fmt::arg("c", conductor_), fmt::arg("n", node_), fmt::arg("a", a), fmt::arg("b", b),
        fmt::arg("ci", kConductorIp), fmt::arg("ni", kNodeIp)));
    if (rc != 0) why = "ip netns add / ip link add ... type veth failed";
    return rc == 0;
  }
  std::vector<std::string> in_conductor(std::vector<std::string> args) const { return in(conductor_, args); }
  std::vector<std::string> in_node(std::vector<std::string> args) const { return in(node_, args); }

 private:
  static std::vector<std::string> in(const std::string& ns, std::vector<std::string> args) {
    args.insert(args.begin(), {"/usr/sbin/ip", "netns", "exec", ns});
    return args;
  }
  std::string conductor_, node_, link_;
};

// config/sim.toml, light (64 wing triangles) and patient with a loaded machine, plus `section`.
std::filesystem::path write_config(const std::filesystem::path& dir, const std::string& name,
                                   const std::string& section) {
  std::string text = read_file(kSource + "/config/sim.toml");
  text.replace(text.find("wing_triangles = 2096"), std::string("wing_triangles = 2096").size(), "wing_triangles = 64");
  const auto at = text.find("[safety]\n");
  text.insert(at + 9, "stall_s = 2\nmax_consecutive_overruns = 100000\n");
  const auto path = dir / (name + ".toml");
  std::ofstream(path) << text << "\n" << section;
  std::filesystem::copy_file(kSource + "/config/sim.calibration.toml", dir / (name + ".calibration.toml"));
  return path;
}

long counter(const std::string& out, const std::string& what) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex("([0-9]+) " + what))) return -1;
  return std::stol(m[1]);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

TEST(ShowTwoHosts, ANodeFollowsTheConductorWithinATickPlusTheNetwork) {
  TwoHosts hosts;
  std::string why;
  if (!hosts.make(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto conductor_cfg =
      write_config(dir.path(), "conductor",
                   fmt::format("[sacn_out]\ninterface = \"{}\"\nsync_universe = 9\n", kConductorIp));
  const auto node_cfg = write_config(dir.path(), "node",
                                     fmt::format("[sacn]\ninterface = \"{}\"\nuniverse = 1\npersonality = \"direct\"\n"
                                                 "allow = [\"{}\"]\non_loss = \"rest\"\n",
                                                 kNodeIp, kConductorIp));
  const auto node_trace = dir / "node.csv", conductor_trace = dir / "conductor.csv";
  Child node(hosts.in_node({kBin, "run", "--config", node_cfg.string(), "--duration", "7.5", "--trace",
                            node_trace.string(), "-q"}),
             dir.path(), "node");
  ASSERT_FALSE(node.wait_for_output("the joints follow the direct personality", 20s).empty())
      << node.out() << node.err();
  Child conductor(hosts.in_conductor({kBin, "run", "--config", conductor_cfg.string(), "--duration", "5", "--trace",
                                      conductor_trace.string(), "-q"}),
                  dir.path(), "conductor");
  ASSERT_TRUE(conductor.wait_exit(60s));
  ASSERT_TRUE(node.wait_exit(60s));
  const std::string nout = node.out(), cout = conductor.out();
  SCOPED_TRACE(cout + conductor.err() + nout + node.err());
  ASSERT_EQ(conductor.exit_code(), 0);
  ASSERT_EQ(node.exit_code(), 0);
  EXPECT_NE(cout.find("sACN out from 10.78.0.1 to 239.255.0.1:5568"), std::string::npos);
  EXPECT_EQ(counter(cout, "send errors"), 0);
  EXPECT_EQ(counter(nout, "malformed"), 0);
  // The conductor synchronises its universe on universe 9 (section 11): after its first sync
  // packet, each frame waits at the node for its sync packet.
  EXPECT_GT(counter(nout, "sync"), 100);
  EXPECT_GT(counter(nout, "synced"), 100);
  // Its sync packets go to universe 9's group (section 6.3.3.1), which the node joins when the
  // data names it.
  EXPECT_NE(node.err().find("joined 239.255.0.9 for the sync address 9"), std::string::npos);
  EXPECT_EQ(counter(nout, "losses"), 1);  // its Stream_Terminated at the end (section 6.2.6)

  const Trace c = load_trace(conductor_trace), n = load_trace(node_trace);
  ASSERT_GT(c.rows.size(), 400u);
  const double period_ns = 1e7;
  // The conductor's ticks by number: its bus write, and its commands.
  std::map<long, std::size_t> by_tick;
  for (std::size_t r = 0; r < c.rows.size(); ++r) by_tick[std::stol(c.str(r, "tick"))] = r;
  std::vector<double> skew_ns, wait_ns, net_ns;
  long matched = 0, out_of_order = 0, same_values = 0, first = -1, last = -1, prev = -1, prev_write = 0;
  long late = 0, steady = 0, steady_same = 0, run = 0, same_in_a_row = 0;
  for (std::size_t r = 0; r < n.rows.size(); ++r) {
    const std::string seq = n.str(r, "direct_seq");
    const long node_write = std::stol(n.str(r, "write_ns"));
    if (seq.empty()) {
      prev_write = node_write;
      continue;
    }
    const long arrival = std::stol(n.str(r, "direct_arrival_ns"));
    // The conductor's tick that sent it: the newest whose number mod 256 is the sequence and whose
    // write came before the node's.
    long tick = -1;
    for (auto it = by_tick.rbegin(); it != by_tick.rend(); ++it)
      if (it->first % 256 == std::stol(seq) && std::stol(c.str(it->second, "write_ns")) <= node_write) {
        tick = it->first;
        break;
      }
    ASSERT_GE(tick, 0) << "a frame no conductor tick sent before it was applied, row " << r;
    const std::size_t cr = by_tick[tick];
    ++matched;
    if (tick <= prev) ++out_of_order;
    run = tick == prev + 1 ? run + 1 : 0;  // frames applied in a row, none skipped between
    prev = tick;
    if (first < 0) first = tick;
    last = tick;
    skew_ns.push_back(static_cast<double>(node_write - std::stol(c.str(cr, "write_ns"))));
    wait_ns.push_back(static_cast<double>(node_write - arrival));
    net_ns.push_back(static_cast<double>(arrival - std::stol(c.str(cr, "write_ns"))));
    // Applied at the tick after its arrival: it came after the previous tick's write (and so after
    // its poll, less that tick's last few µs), and the write that applies it is after it.
    if (arrival > node_write || arrival < prev_write - 1'000'000) ++late;
    prev_write = node_write;
    bool same = true;
    for (const std::string& j : kJoints)
      same = same && std::abs(n.num(r, j + "_cmd_deg") - c.num(cr, j + "_cmd_deg")) < 0.01;
    if (same) ++same_values;
    // After two frames in a row at the conductor's commands, the node's guard holds the conductor's
    // position and velocity: the next frame in a row must pass it untouched.
    if (run >= 1 && same_in_a_row >= 2) {
      ++steady;
      if (same) ++steady_same;
      else {
        std::string d;
        for (const std::string& j : kJoints)
          d += fmt::format(" {:.4f}", n.num(r, j + "_cmd_deg") - c.num(cr, j + "_cmd_deg"));
        ADD_FAILURE() << "tick " << tick << " node row " << r << ":" << d;
      }
    }
    same_in_a_row = same && run >= 1 ? same_in_a_row + 1 : (same ? 1 : 0);
  }
  const double ticks = static_cast<double>(last - first + 1);
  // The node's phase lock (show::PhaseLock) takes hold within about half a second of frames (at
  // most 2% of a period a tick, from up to half a period off); from the first second on, each
  // frame waits its margin, a tenth of a period, from its arrival to the node's write.
  ASSERT_GT(skew_ns.size(), 200u);
  const std::vector<double> locked_skew(skew_ns.begin() + 100, skew_ns.end()),
      locked_wait(wait_ns.begin() + 100, wait_ns.end());
  std::printf("two hosts: %ld frames applied of %.0f conductor ticks (%ld superseded, %ld replaced before sending, "
              "%ld late)\n"
              "  conductor write to node write: p50 %.0f us (%.2f ticks), p99 %.0f us (%.2f ticks), max %.0f us\n"
              "  frame arrival to node write:   p50 %.0f us (%.2f ticks), p99 %.0f us (%.2f ticks)\n"
              "  conductor write to arrival (sender thread and network): p50 %.0f us, p99 %.0f us\n"
              "  after the phase lock's first second: skew p50 %.0f us, p99 %.0f us, max %.0f us; wait p50 %.0f us\n",
              matched, ticks, counter(nout, "superseded"), counter(cout, "replaced before sending"), late,
              percentile(skew_ns, 0.5) / 1e3, percentile(skew_ns, 0.5) / period_ns, percentile(skew_ns, 0.99) / 1e3,
              percentile(skew_ns, 0.99) / period_ns, percentile(skew_ns, 1.0) / 1e3, percentile(wait_ns, 0.5) / 1e3,
              percentile(wait_ns, 0.5) / period_ns, percentile(wait_ns, 0.99) / 1e3,
              percentile(wait_ns, 0.99) / period_ns, percentile(net_ns, 0.5) / 1e3, percentile(net_ns, 0.99) / 1e3,
              percentile(locked_skew, 0.5) / 1e3, percentile(locked_skew, 0.99) / 1e3,
              percentile(locked_skew, 1.0) / 1e3, percentile(locked_wait, 0.5) / 1e3);
  // About 2.5 s of the conductor's flight, the node running all through it.
  EXPECT_GT(matched, 150);
  EXPECT_EQ(out_of_order, 0) << "the frames are applied in the order the conductor sent them";
  // Every frame is accounted for: each tick's frame was sent or replaced in the sender's mailbox
  // by the next (a sender thread the machine did not schedule for a tick), and each frame sent
  // reached the node, which followed it or took a newer one in the same tick (or was not flying
  // yet: homing, and the stop).
  const long sent = counter(cout, "frames,"), replaced = counter(cout, "replaced before sending");
  const long followed = counter(nout, "frames followed"), superseded = counter(nout, "superseded");
  EXPECT_EQ(sent + replaced, static_cast<long>(c.rows.size())) << "one frame a conductor tick";
  EXPECT_EQ(followed + superseded, sent) << "frames lost between the hosts without a count";
  EXPECT_EQ(followed, matched);
  EXPECT_LE(static_cast<long>(ticks) - matched, replaced + superseded);
  EXPECT_GT(static_cast<double>(matched), 0.7 * ticks);
  // Each in the tick after its arrival, and the joints there as the conductor's.
  EXPECT_LE(late, matched / 100) << "frames not applied in the tick after their arrival";
  EXPECT_GT(steady, matched / 2);
  EXPECT_EQ(steady_same, steady) << "a steady stream the node's guard passes untouched";
  // The conductor gone (its Stream_Terminated), on_loss = "rest" takes the node's joints home,
  // within the homing limits, before its own stop.
  const app::Settings settings = app::load_settings(node_cfg.string());
  std::size_t last_running = 0;
  for (std::size_t r = 0; r < n.rows.size(); ++r)
    if (n.str(r, "state") == "running") last_running = r;
  for (const auto& j : settings.joints)
    EXPECT_NEAR(n.num(last_running, j.name + "_cmd_deg"), control::home_degrees(j, settings.flight.maneuver), 1e-3)
        << j.name << ": at rest once the conductor was lost";
  // Within one tick plus the network, for all but the frames the machine's other load delayed.
  EXPECT_LE(percentile(wait_ns, 0.95), 1.5 * period_ns);
  // Phase-locked: the node's write a tenth of a period after the frame's arrival (unlocked, the
  // wait is whatever phase the two starts gave, anywhere in the period).
  EXPECT_NEAR(percentile(locked_wait, 0.5), 0.1 * period_ns, 0.02 * period_ns);
}

}  // namespace
}  // namespace papilio::testing::show_two_hosts
