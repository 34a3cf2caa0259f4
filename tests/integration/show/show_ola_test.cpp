// The show-control inputs against a third-party peer (docs/show-control.md): OLA's olad, with its
// E1.31 or its Art-Net plugin alone, driven by ola_streaming_client as a console would drive it,
// cues a simulated `papilio run`. Each test runs in a network namespace of its own (unshare), on a
// veth pair made there, so neither olad's RPC port nor the show ports meet anything else on the
// machine, and the namespace goes with the test's process. olad refuses to run as root: it runs as
// nobody, its config folder (every plugin but the one under test disabled) in the test's temp dir.
// And liblo's oscsend on loopback, as a show controller's OSC cues (no namespace needed: a port of
// its own).
#include <arpa/inet.h>
#include <fmt/format.h>
#include <grp.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <cstdio>

#include "../../support/trace.hpp"
#include "../../support/udp.hpp"
#include "../modbus/modbus_support.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/show/direct_personality.hpp"

namespace papilio::testing::show_ola {
namespace {

using namespace std::chrono_literals;
using modbus::Child;
using modbus::kBin;
using modbus::kSource;

constexpr const char* kIface = "10.77.0.1";
constexpr uid_t kNobody = 65534;

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

// The namespace and its link. False (with the reason) where this machine cannot give them.
bool own_network(std::string& why) {
  if (geteuid() != 0) {
    why = "needs root: a network namespace of its own (unshare(CLONE_NEWNET)) and olad as another user";
    return false;
  }
  if (unshare(CLONE_NEWNET) != 0) {
    why = std::string("unshare(CLONE_NEWNET): ") + std::strerror(errno);
    return false;
  }
  // A veth pair: an interface with broadcast and multicast, which loopback has not.
  if (sh(fmt::format("ip link set lo up && ip link add show0 type veth peer name show1 && ip addr add {}/24 brd + "
                     "dev show0 && ip link set show0 up && ip link set show1 up",
                     kIface)) != 0) {
    why = "ip link add ... type veth failed";
    return false;
  }
  return true;
}

// olad's config folder: every plugin off but `plugin`, which gets `conf`.
void write_ola_config(const std::filesystem::path& dir, const std::string& plugin, const std::string& conf) {
  for (const char* p : {"artnet",  "dummy",   "e131",    "espnet",           "ftdidmx", "gpio",     "karate",
                        "kinet",   "milinst", "opendmx", "openpixelcontrol", "osc",     "pathport", "renard",
                        "sandnet", "shownet", "spi",     "stageprofi",       "uartdmx", "usbdmx",   "usbserial"}) {
    std::ofstream(dir / fmt::format("ola-{}.conf", p)) << (p == plugin ? conf : std::string("enabled = false\n"));
  }
  // olad writes its preferences back: the folder and its files are nobody's, and the way to them
  // (the test's temp dir, the owner's only) is open to pass through.
  std::filesystem::permissions(dir.parent_path(), std::filesystem::perms::others_exec,
                               std::filesystem::perm_options::add);
  sh(fmt::format("chown -R {}:{} '{}'", kNobody, kNobody, dir.string()));
}

// olad as nobody, up once its device for `plugin_name` is listed; its port 0 patched to
// `universe`, its output port (a console's) or with `input` its input port (a monitor's).
std::unique_ptr<Child> start_olad(const std::filesystem::path& dir, const std::string& plugin_name, int universe,
                                  bool input = false) {
  auto olad =
      std::make_unique<Child>(std::vector<std::string>{"/usr/bin/setpriv", fmt::format("--reuid={}", kNobody),
                                                       fmt::format("--regid={}", kNobody), "--clear-groups",
                                                       "/usr/bin/olad", "-c", dir.string(), "--no-http", "-l", "3"},
                              dir, "olad");
  const auto end = std::chrono::steady_clock::now() + 20s;
  std::string info;
  while (std::chrono::steady_clock::now() < end) {
    std::FILE* p = popen("ola_dev_info 2>&1", "r");
    info.clear();
    char buf[512];
    while (p && std::fgets(buf, sizeof buf, p)) info += buf;
    if (p) pclose(p);
    if (info.find(plugin_name) != std::string::npos) break;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_NE(info.find(plugin_name), std::string::npos) << "olad did not list its device: " << info << olad->err();
  // Device 1 is the only plugin's; its port 0 goes to the universe.
  EXPECT_EQ(sh(fmt::format("ola_patch -d 1 -p 0{} -u {} >/dev/null", input ? " -i" : "", universe)), 0);
  return olad;
}

// config/sim.toml with `section`, made light and patient for a loaded machine or qemu-user (the
// arm64 tests, several at a time): the point is the show's path, not the wings' mesh, and a loop
// stalled by the machine's other load would end the run before the cues.
std::string show_sculpture(const std::string& section) {
  std::string text = read_file(kSource + "/config/sim.toml");
  const auto put_under = [&](const std::string& header, const std::string& lines) {
    const auto at = text.find(header + "\n");
    if (at == std::string::npos) ADD_FAILURE() << "config/sim.toml has no " << header;
    else text.insert(at + header.size() + 1, lines);
  };
  text.replace(text.find("wing_triangles = 2096"), std::string("wing_triangles = 2096").size(), "wing_triangles = 64");
  put_under("[safety]", "stall_s = 2\nmax_consecutive_overruns = 100000\n");
  return text + "\n" + section;
}

std::filesystem::path show_config(const std::filesystem::path& dir, const std::string& section) {
  const std::string text = show_sculpture(section);
  std::filesystem::path path = dir / "show.toml";
  std::ofstream(path) << text;
  std::filesystem::copy_file(kSource + "/config/sim.calibration.toml", dir / "show.calibration.toml");
  return path;
}

// One ola_streaming_client, fed a line of levels (slot 1 first) at a time, as a console's fader
// moves: each line is one update of the universe, which olad sends as one packet.
class Console {
 public:
  explicit Console(int universe) : p_(popen(fmt::format("ola_streaming_client -u {}", universe).c_str(), "w")) {}
  ~Console() {  // closing stdin ends the client, which olad then drops as a source
    if (p_) pclose(p_);
  }
  /// Holds the control personality at slot 10 at these levels for `hold`, 25 updates a second.
  void send(int cue, int speed, int tempo, int intensity, int estop, std::chrono::milliseconds hold) {
    const auto end = std::chrono::steady_clock::now() + hold;
    while (std::chrono::steady_clock::now() < end) {
      std::fprintf(p_, "0,0,0,0,0,0,0,0,0,%d,%d,%d,%d,%d\n", cue, speed, tempo, intensity, estop);
      std::fflush(p_);
      std::this_thread::sleep_for(40ms);
    }
  }
  explicit operator bool() const { return p_ != nullptr; }
  /// The client's stdin: each line one update of the universe, its levels from slot 1.
  std::FILE* file() const { return p_; }

 private:
  std::FILE* p_;
};

// The summary's show line: "<n> <what>" counters.
long counter(const std::string& out, const std::string& what) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex("([0-9]+) " + what))) return -1;
  return std::stol(m[1]);
}

// The cue sequence both tests play, and what it must have done.
void play_and_check(Child& run, Console& console) {
  ASSERT_FALSE(run.wait_for_output("show       listening", 20s).empty()) << run.out() << run.err();
  // Homing takes the sim about two seconds: cues before it are dropped (a test of its own below).
  std::this_thread::sleep_for(3s);
  console.send(15, 200, 128, 0, 0, 600ms);  // wake, a fast speed, tempo 1
  console.send(0, 200, 128, 0, 0, 300ms);
  console.send(25, 0, 0, 0, 0, 600ms);     // rest
  console.send(35, 0, 0, 0, 0, 600ms);     // flee
  console.send(102, 0, 0, 0, 0, 600ms);    // keypoint 2
  console.send(102, 0, 0, 0, 255, 600ms);  // the software e-stop
  ASSERT_TRUE(run.wait_exit(30s));
  const std::string out = run.out();
  SCOPED_TRACE(out + run.err());
  EXPECT_EQ(run.exit_code(), 0);  // an e-stop is no failure of the run (and a sanitizer report would be)
  EXPECT_EQ(counter(out, "malformed"), 0);
  EXPECT_GT(counter(out, "accepted"), 50);  // about 90 updates
  EXPECT_EQ(counter(out, "cues"), 4);
  EXPECT_EQ(counter(out, "acted on"), 4);
  EXPECT_EQ(counter(out, "software e-stops"), 1);
  // The e-stop latched as the hardware one does: the run ends in it, waiting for a local reset.
  EXPECT_NE(out.find("ended e-stop"), std::string::npos);
  EXPECT_NE(out.find("packet to the loop: p50"), std::string::npos);
}

// olad's E1.31 plugin as a console on kIface: one output port, rev 2 off (E1.31-2018, not the draft).
void write_e131_console(const std::filesystem::path& ola) {
  write_ola_config(ola, "e131",
                   fmt::format("enabled = true\nip = {}\ninput_ports = 0\noutput_ports = 1\nuse_rev2 = false\n"
                               "prepend_hostname = false\nignore_preview = true\ndraft_discovery = false\n",
                               kIface));
}

TEST(ShowOla, AConsoleOnE131CuesTheRunThroughOlad) {
  std::string why;
  if (!own_network(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto ola = dir / "ola";
  std::filesystem::create_directory(ola);
  write_e131_console(ola);
  auto olad = start_olad(ola, "E1.31", 3);
  const auto cfg = show_config(dir.path(), fmt::format("[sacn]\ninterface = \"{}\"\nuniverse = 3\naddress = 10\n"
                                                       "allow = [\"{}\"]\n",
                                                       kIface, kIface));
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "8.5", "-q"}, dir.path(), "run");
  Console console(3);
  ASSERT_TRUE(console);
  play_and_check(run, console);
  // Multicast: the banner names the universe's group (E1.31 section 9.3.1).
  EXPECT_NE(run.out().find("239.255.0.3"), std::string::npos);
}

TEST(ShowOla, AConsoleOnArtNetCuesTheRunThroughOlad) {
  std::string why;
  if (!own_network(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto ola = dir / "ola";
  std::filesystem::create_directory(ola);
  // Art-Net 4: with no node answering its ArtPoll, olad broadcasts ArtDmx on the interface.
  write_ola_config(ola, "artnet",
                   fmt::format("enabled = true\nip = {}\nnet = 0\nsubnet = 0\noutput_ports = 1\ninput_ports = 0\n"
                               "always_broadcast = true\nuse_limited_broadcast = false\nshort_name = test console\n",
                               kIface));
  // OLA's universe 1 goes out on its port's Art-Net universe, Port-Address 1 with net and subnet 0.
  auto olad = start_olad(ola, "ArtNet", 1);
  const auto cfg =
      show_config(dir.path(), fmt::format("[artnet]\ninterface = \"{}\"\nuniverse = 1\naddress = 10\n", kIface));
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "8.5", "-q"}, dir.path(), "run");
  Console console(1);
  ASSERT_TRUE(console);
  play_and_check(run, console);
  EXPECT_NE(run.out().find("10.77.0.255"), std::string::npos);  // the broadcast socket
}

TEST(ShowOla, ASourceOffTheAllowListIsCountedAndNeverHeard) {
  std::string why;
  if (!own_network(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto ola = dir / "ola";
  std::filesystem::create_directory(ola);
  write_e131_console(ola);
  auto olad = start_olad(ola, "E1.31", 3);
  const auto cfg = show_config(dir.path(), fmt::format("[sacn]\ninterface = \"{}\"\nuniverse = 3\naddress = 10\n"
                                                       "allow = [\"10.77.0.9\"]\n",
                                                       kIface));
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "5", "-q"}, dir.path(), "run");
  Console console(3);
  ASSERT_FALSE(run.wait_for_output("show       listening", 20s).empty()) << run.out() << run.err();
  std::this_thread::sleep_for(3s);
  console.send(102, 0, 0, 0, 255, 600ms);
  ASSERT_TRUE(run.wait_exit(30s));
  const std::string out = run.out();
  SCOPED_TRACE(out);
  EXPECT_GT(counter(out, "not allowed"), 5);
  EXPECT_EQ(counter(out, "accepted"), 0);
  EXPECT_EQ(counter(out, "software e-stops"), 0);
  EXPECT_EQ(out.find("ended e-stop"), std::string::npos);
}

// papilio as the conductor, read back through a third party: olad's E1.31 plugin takes the
// conductor's multicast universe on an input port, and ola_recorder records what olad made of it.
// Every frame OLA recorded is one the conductor's trace shows it sent (its joints' commands in the
// direct personality, two slots a joint, coarse then fine), in the conductor's order.
TEST(ShowOla, OlaReadsTheConductorsSacnOut) {
  std::string why;
  if (!own_network(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto ola = dir / "ola";
  std::filesystem::create_directory(ola);
  write_ola_config(ola, "e131",
                   fmt::format("enabled = true\nip = {}\ninput_ports = 1\noutput_ports = 0\nuse_rev2 = false\n"
                               "prepend_hostname = false\nignore_preview = true\ndraft_discovery = false\n",
                               kIface));
  auto olad = start_olad(ola, "E1.31", 5, true);
  const auto cfg = show_config(dir.path(), fmt::format("[sacn_out]\ninterface = \"{}\"\nuniverse = 5\n"
                                                       "source_name = \"papilio under test\"\n",
                                                       kIface));
  const auto rec = dir / "show.rec", trace = dir / "conductor.csv";
  Child recorder({"/usr/bin/ola_recorder", "-r", rec.string(), "-u", "5"}, dir.path(), "recorder");
  ASSERT_FALSE(recorder.wait_for_output("Recording", 10s).empty()) << recorder.out() << recorder.err();
  Child run({kBin, "run", "--config", cfg.string(), "--duration", "3", "--trace", trace.string(), "-q"}, dir.path(),
            "run");
  ASSERT_TRUE(run.wait_exit(30s));
  std::this_thread::sleep_for(200ms);  // the last packets through olad
  recorder.signal(SIGINT);             // as its "hit Control-C to end" asks: it saves the show then
  ASSERT_TRUE(recorder.wait_exit(10s));
  const std::string out = run.out();
  SCOPED_TRACE(out + run.err() + recorder.out() + recorder.err());
  ASSERT_EQ(run.exit_code(), 0);
  EXPECT_NE(out.find("sACN out from 10.77.0.1 to 239.255.0.5:5568"), std::string::npos);
  // The conductor's frames, as the slots it sent: each tick's commands through the personality.
  const app::Settings settings = app::load_settings(cfg.string());
  const Trace t = load_trace(trace);
  std::vector<std::vector<int>> sent;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    std::vector<int> v;
    for (const auto& j : settings.joints)
      v.push_back(show::direct_value(t.num(r, j.name + "_cmd_deg"), j.min_deg, j.max_deg));
    sent.push_back(v);
  }
  // The trace's four decimals of a degree can round a value by one step of the 16 bits.
  const auto same = [](const std::vector<int>& a, const std::vector<int>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
      if (std::abs(a[i] - b[i]) > 1) return false;
    return true;
  };
  // ola_recorder's show file: "OLA Show", then a line "<universe> <slot levels>" a frame, each
  // followed by the milliseconds to the next.
  std::istringstream in(read_file(rec));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "OLA Show");
  std::size_t at = 0, frames = 0, unmatched = 0;
  while (std::getline(in, line)) {
    if (line.rfind("5 ", 0) != 0) continue;  // a delay
    ++frames;
    std::vector<int> slots, got;
    std::stringstream ss(line.substr(2));
    for (std::string cell; std::getline(ss, cell, ',');) slots.push_back(std::stoi(cell));
    for (std::size_t i = 0; i + 1 < slots.size(); i += 2) got.push_back(slots[i] * 256 + slots[i + 1]);
    const auto it = std::find_if(sent.begin() + static_cast<long>(at), sent.end(),
                                 [&](const std::vector<int>& v) { return same(v, got); });
    if (it == sent.end()) {
      ++unmatched;
      continue;
    }
    at = static_cast<std::size_t>(it - sent.begin());
  }
  EXPECT_EQ(unmatched, 0u) << "frames OLA recorded that the conductor did not send, or out of order";
  // OLA records each update it takes: hundreds in 3 s at 100 Hz (fewer where the machine, or
  // qemu-user, keeps the sender from a tick's frame).
  EXPECT_GT(frames, 50u);
}

// Two sources on one universe (E1.31 section 6.2.3, "Two sources: the merge rule"): a conductor
// papilio at priority 100 drives a node in the direct personality; olad's E1.31 output, its port
// at priority 150, comes in with the joints' centres (every value 32768) and takes the node at
// once; the conductor's packets are then refused for their priority. When the console lets go,
// the universe is the conductor's again.
TEST(ShowOla, AConsoleAtAHigherPriorityTakesTheNodeFromTheConductor) {
  std::string why;
  if (!own_network(why)) GTEST_SKIP() << why;
  TempDir dir;
  const auto ola = dir / "ola";
  std::filesystem::create_directory(ola);
  write_e131_console(ola);
  auto olad = start_olad(ola, "E1.31", 1);
  ASSERT_EQ(sh("ola_set_priority -d 1 -p 0 -o 150 >/dev/null"), 0);
  const auto conductor_cfg = show_config(dir.path(), fmt::format("[sacn_out]\ninterface = \"{}\"\n", kIface));
  std::filesystem::rename(conductor_cfg, dir / "conductor.toml");
  std::filesystem::rename(dir / "show.calibration.toml", dir / "conductor.calibration.toml");
  const auto node_cfg =
      show_config(dir.path(), fmt::format("[sacn]\ninterface = \"{}\"\nuniverse = 1\npersonality = \"direct\"\n"
                                          "loss_timeout_s = 0.5\n",
                                          kIface));
  const auto trace = dir / "node.csv";
  Child node({kBin, "run", "--config", node_cfg.string(), "--duration", "6", "--trace", trace.string(), "-q"},
             dir.path(), "node");
  ASSERT_FALSE(node.wait_for_output("the joints follow the direct personality", 20s).empty()) << node.err();
  Child conductor({kBin, "run", "--config", (dir / "conductor.toml").string(), "--duration", "5.5", "-q"}, dir.path(),
                  "conductor");
  std::this_thread::sleep_for(3500ms);  // both past homing, the node following the conductor
  {
    Console console(1);
    ASSERT_TRUE(console);
    const auto end = std::chrono::steady_clock::now() + 1500ms;
    while (std::chrono::steady_clock::now() < end) {
      std::string centres;
      for (int j = 0; j < 10; ++j) centres += std::string(j ? "," : "") + "128,0";
      std::fprintf(console.file(), "%s\n", centres.c_str());
      std::fflush(console.file());
      std::this_thread::sleep_for(40ms);
    }
  }
  ASSERT_TRUE(conductor.wait_exit(30s));
  ASSERT_TRUE(node.wait_exit(30s));
  const std::string out = node.out();
  SCOPED_TRACE(out + node.err() + conductor.out() + conductor.err());
  EXPECT_EQ(node.exit_code(), 0);
  EXPECT_GT(counter(out, "refused \\(priority"), 30) << "the conductor's packets while the console held the universe";
  // The node's joints: at their centres while the console held it, and moving with the conductor
  // before and after.
  const app::Settings settings = app::load_settings(node_cfg.string());
  const Trace t = load_trace(trace);
  long at_centre = 0, flying = 0, flying_after = 0;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    if (t.str(r, "state") != "running") continue;
    bool centred = true;
    for (const auto& j : settings.joints)
      centred = centred && std::abs(t.num(r, j.name + "_cmd_deg") - 0.5 * (j.min_deg + j.max_deg)) < 0.01;
    if (centred) {
      ++at_centre;
      flying_after = 0;
    } else {
      ++flying;
      ++flying_after;
    }
  }
  std::printf("two sources: %ld running ticks at the console's pose, %ld flying; %ld conductor packets refused\n",
              at_centre, flying, counter(out, "refused \\(priority"));
  EXPECT_GT(at_centre, 50) << "the console's pose held (1.5 s at 100 Hz, less the guard's way there)";
  EXPECT_GT(flying, 100) << "the conductor's flight before the console";
  EXPECT_GT(flying_after, 20) << "the conductor's again once the console was lost";
}

}  // namespace
}  // namespace papilio::testing::show_ola

namespace papilio::testing::show_osc {
namespace {

using namespace std::chrono_literals;
using modbus::Child;
using modbus::kBin;
using modbus::kSource;

// liblo's oscsend, as QLab's Network cue or TouchDesigner's OSC Out would send.
void oscsend(int port, const std::vector<std::string>& message) {
  std::string cmd = fmt::format("oscsend 127.0.0.1 {}", port);
  for (const auto& a : message) cmd += " '" + a + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

using show_ola::counter;  // the summary's counters, read as the OLA tests read them

TEST(ShowOsc, OscsendCuesTheRunAndWrongMessagesAreCounted) {
  TempDir dir;
  const int port = papilio::testing::free_udp_port();
  const std::string text = show_ola::show_sculpture(fmt::format("[osc]\ninterface = \"127.0.0.1\"\nport = {}\n", port));
  std::ofstream(dir / "osc.toml") << text;
  std::filesystem::copy_file(kSource + "/config/sim.calibration.toml", dir / "osc.calibration.toml");
  Child run({kBin, "run", "--config", (dir / "osc.toml").string(), "--duration", "6", "-q"}, dir.path(), "run");
  ASSERT_FALSE(run.wait_for_output("show       listening: OSC on 127.0.0.1", 20s).empty()) << run.out() << run.err();
  std::this_thread::sleep_for(3s);  // past homing
  oscsend(port, {"/papilio/rest"});
  std::this_thread::sleep_for(300ms);
  oscsend(port, {"/papilio/wake"});
  oscsend(port, {"/papilio/speed", "f", "0.7"});
  oscsend(port, {"/papilio/keypoint", "i", "2"});
  oscsend(port, {"/papilio/speed", "s", "fast"});  // wrong type
  oscsend(port, {"/papilio/tempo", "f", "9"});     // out of range
  oscsend(port, {"/papilio/reset"});               // never remote
  oscsend(port, {"/papilio/fly"});                 // no such address
  std::this_thread::sleep_for(300ms);
  oscsend(port, {"/papilio/estop"});
  ASSERT_TRUE(run.wait_exit(30s));
  const std::string out = run.out();
  SCOPED_TRACE(out + run.err());
  EXPECT_EQ(run.exit_code(), 0);
  EXPECT_EQ(counter(out, "messages acted on"), 5);
  EXPECT_EQ(counter(out, "wrong_types"), 1);
  EXPECT_EQ(counter(out, "out_of_range"), 1);
  EXPECT_EQ(counter(out, "remote_reset"), 1);
  EXPECT_EQ(counter(out, "unknown_address"), 1);
  EXPECT_EQ(counter(out, "cues"), 3);
  EXPECT_EQ(counter(out, "acted on,"), 3);  // the cue count's
  EXPECT_EQ(counter(out, "software e-stops"), 1);
  EXPECT_NE(out.find("ended e-stop"), std::string::npos);
}

}  // namespace
}  // namespace papilio::testing::show_osc
