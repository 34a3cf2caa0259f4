#include "papilio/show/show_settings.hpp"

#include <arpa/inet.h>

#include <cstdio>
#include <string_view>

namespace papilio::show {

bool parse_ipv4(const std::string& text, std::uint32_t& out) {
  in_addr a{};
  if (inet_pton(AF_INET, text.c_str(), &a) != 1) return false;
  out = ntohl(a.s_addr);
  return true;
}

std::string format_ipv4(std::uint32_t host_order) {
  in_addr a{};
  a.s_addr = htonl(host_order);
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a, buf, sizeof buf);
  return buf;
}

namespace {

// interface, allow: every input's.
void read_socket(configfile::ConfigSection& c, InputSettings& in) {
  in.patch.enabled = true;
  in.line = c.line();
  in.interface = c.get_string("interface", "");
  std::uint32_t ip = 0;
  if (in.interface.empty())
    c.fail("interface", "is missing: papilio listens only where told. Fix: the IPv4 address of the show network's "
                        "interface on this board, e.g. interface = \"10.0.0.20\" (\"127.0.0.1\" for a test on this "
                        "machine)");
  if (!parse_ipv4(in.interface, ip))
    c.fail("interface", "is no IPv4 address. Fix: the address of the interface, e.g. interface = \"10.0.0.20\"");
  if (auto allow = c.get_string_list("allow")) {
    for (const std::string& a : *allow) {
      std::uint32_t v = 0;
      if (!parse_ipv4(a, v))
        c.fail("allow", "\"" + a + "\" is no IPv4 address. Fix: the consoles' addresses, e.g. allow = [\"10.0.0.5\"]");
      in.patch.allow.push_back(v);
    }
  }
}

void read_common(configfile::ConfigSection& c, InputSettings& in, std::uint16_t default_port, long long universe_min,
                 long long universe_max, std::string_view universe_fix) {
  read_socket(c, in);
  in.port = static_cast<std::uint16_t>(c.get_int("port", default_port, 1, 65535));
  if (!c.has("universe"))
    c.fail("universe", std::string("is missing. Fix: the universe the console sends the butterfly on, ") +
                           std::string(universe_fix));
  in.patch.universe = static_cast<std::uint16_t>(c.get_int("universe", universe_min, universe_min, universe_max));
  const std::string personality = c.get_choice("personality", "control", {"control", "direct"});
  in.patch.personality = personality == "direct" ? Personality::direct : Personality::control;
  // The control personality's five slots must fit in the universe's 512; the direct one's two a
  // joint are checked once the joints are known (fit_direct).
  in.patch.address =
      static_cast<int>(c.get_int("address", 1, 1, in.patch.personality == Personality::control ? 512 - 4 : 512 - 1));
  in.patch.loss_timeout_s = c.get_double("loss_timeout_s", e131::kNetworkDataLossTimeoutS, 0.1, 60.0, "s");
  in.patch.on_loss = c.get_choice("on_loss", "hold", {"hold", "rest"}) == "rest" ? OnLoss::rest : OnLoss::hold;
}

}  // namespace

std::vector<std::string> describe(const ShowSettings& s) {
  std::vector<std::string> out;
  const auto sources = [](const Patch& p) {
    return p.allow.empty() ? std::string("from any source") : "from " + std::to_string(p.allow.size()) + " allowed";
  };
  const auto dmx = [&](const char* what, const InputSettings& in, const std::string& extra) {
    const Patch& p = in.patch;
    char loss[96];
    std::snprintf(loss, sizeof loss, "lost after %g s: %s", p.loss_timeout_s,
                  p.on_loss == OnLoss::rest ? "rest" : "hold");
    const bool direct = p.personality == Personality::direct;
    const int footprint = direct ? DirectSlots::footprint(p.joints) : ControlSlots::footprint;
    out.push_back(std::string(what) + " universe " + std::to_string(p.universe) + ", slots " +
                  std::to_string(p.address) + ".." + std::to_string(p.address + footprint - 1) +
                  (direct ? " (direct: " + std::to_string(p.joints) + " joints)" : std::string(" (control)")) +
                  ", on " + in.interface + ":" + std::to_string(in.port) + extra + ", " + sources(p) + "; " + loss);
  };
  if (s.sacn.patch.enabled) {
    const std::uint32_t g = e131::multicast_group(s.sacn.patch.universe);
    dmx("sACN", s.sacn,
        s.sacn.multicast ? " and group 239.255." + std::to_string((g >> 8) & 0xff) + "." + std::to_string(g & 0xff)
                         : std::string(" (unicast only)"));
  }
  if (s.artnet.patch.enabled) dmx("Art-Net", s.artnet, " and its broadcast address");
  if (s.osc.patch.enabled)
    out.push_back("OSC on " + s.osc.interface + ":" + std::to_string(s.osc.port) + ", " + sources(s.osc.patch));
  if (s.sacn_out.enabled) {
    const SacnOutSettings& o = s.sacn_out;
    out.push_back("sACN out from " + o.interface + " to " +
                  (o.destination == 0 ? std::string("each universe's multicast group") : "unicast") + ", port " +
                  std::to_string(o.port) + ": the butterfly's joints (direct) on universe " +
                  std::to_string(o.universe) + " from slot " + std::to_string(o.address) + ", priority " +
                  std::to_string(o.priority) + ", " +
                  (o.sync_universe ? "synchronised on universe " + std::to_string(o.sync_universe)
                                   : std::string("unsynchronised")));
  }
  if (out.empty()) out.emplace_back("no network input ([sacn], [artnet], [osc]): nothing listens");
  return out;
}

bool parse_uuid(const std::string& text, e131::Cid& out) {
  if (text.size() != 36) return false;
  std::size_t k = 0;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i == 8 || i == 13 || i == 18 || i == 23) {
      if (text[i] != '-') return false;
      continue;
    }
    const char ch = text[i];
    const int v = ch >= '0' && ch <= '9'   ? ch - '0'
                  : ch >= 'a' && ch <= 'f' ? ch - 'a' + 10
                  : ch >= 'A' && ch <= 'F' ? ch - 'A' + 10
                                           : -1;
    if (v < 0) return false;
    out[k / 2] = static_cast<std::uint8_t>(k % 2 == 0 ? v << 4 : out[k / 2] | v);
    ++k;
  }
  return k == 32;
}

std::string format_uuid(const e131::Cid& cid) {
  std::string out;
  for (std::size_t i = 0; i < cid.size(); ++i) {
    if (i == 4 || i == 6 || i == 8 || i == 10) out += '-';
    char b[3];
    std::snprintf(b, sizeof b, "%02x", cid[i]);
    out += b;
  }
  return out;
}

void fit_direct(ShowSettings& s, int joints, const std::string& file) {
  for (auto [in, section] : {std::pair{&s.sacn, "sacn"}, std::pair{&s.artnet, "artnet"}}) {
    if (!in->patch.enabled || in->patch.personality != Personality::direct) continue;
    in->patch.joints = joints;
    const int last = in->patch.address + DirectSlots::footprint(joints) - 1;
    if (joints > kMaxDirectJoints || last > 512)
      throw configfile::ConfigError(file, in->line, "address",
                                    "[" + std::string(section) + "] the direct personality's " +
                                        std::to_string(DirectSlots::footprint(joints)) + " slots (two for each of " +
                                        std::to_string(joints) + " joints) from address " +
                                        std::to_string(in->patch.address) + " end at " + std::to_string(last) +
                                        ", past the universe's 512. Fix: address = " +
                                        std::to_string(std::max(1, 512 - DirectSlots::footprint(joints) + 1)) +
                                        " or lower");
  }
  if (s.sacn_out.enabled &&
      (joints > kMaxDirectJoints || s.sacn_out.address + DirectSlots::footprint(joints) - 1 > 512))
    throw configfile::ConfigError(file, s.sacn_out.line, "address",
                                  "[sacn_out] the direct personality's " +
                                      std::to_string(DirectSlots::footprint(joints)) + " slots from address " +
                                      std::to_string(s.sacn_out.address) +
                                      " run past the universe's 512. Fix: address = " +
                                      std::to_string(std::max(1, 512 - DirectSlots::footprint(joints) + 1)) +
                                      " or lower");
}

void read_sacn_out(configfile::ConfigSection& c, ShowSettings& s) {
  SacnOutSettings& o = s.sacn_out;
  o.enabled = true;
  o.line = c.line();
  o.interface = c.get_string("interface", "");
  if (o.interface.empty())
    c.fail("interface", "is missing: papilio sends only where told. Fix: the IPv4 address of the show network's "
                        "interface on this board, e.g. interface = \"10.0.0.10\"");
  if (!parse_ipv4(o.interface, o.interface_ip))
    c.fail("interface", "is no IPv4 address. Fix: the address of the interface, e.g. interface = \"10.0.0.10\"");
  const std::string dest = c.get_string("destination", "multicast");
  if (dest != "multicast" && (!parse_ipv4(dest, o.destination) || o.destination == 0))
    c.fail("destination",
           "\"" + dest +
               "\" is neither \"multicast\" nor an IPv4 address. Fix: destination = "
               "\"multicast\" (each universe to its group 239.255.{hi}.{lo}), or the node's address, e.g. "
               "destination = \"10.0.0.21\"");
  o.port = static_cast<std::uint16_t>(c.get_int("port", e131::kPort, 1, 65535));
  o.universe = static_cast<std::uint16_t>(c.get_int("universe", 1, e131::kUniverseMin, e131::kUniverseMax));
  o.address = static_cast<int>(c.get_int("address", 1, 1, 511));
  o.priority = static_cast<std::uint8_t>(c.get_int("priority", 100, 0, e131::kPriorityMax));
  o.sync_universe = static_cast<std::uint16_t>(c.get_int("sync_universe", o.universe, 0, e131::kUniverseMax));
  o.source_name = c.get_string("source_name", "papilio");
  if (o.source_name.size() > 63)
    c.fail("source_name", "is longer than E1.31's 63 bytes (section 6.2.2). Fix: a shorter name, e.g. "
                          "source_name = \"papilio conductor\"");
  if (c.has("cid")) {
    const std::string text = c.get_string("cid", "");
    if (!parse_uuid(text, o.cid))
      c.fail("cid", "\"" + text +
                        "\" is no UUID. Fix: 32 hex digits as 8-4-4-4-12, e.g. the output of uuidgen, "
                        "or leave cid out to derive one from this machine's id");
    o.has_cid = true;
  }
  c.finish();
}

void read_sacn(configfile::ConfigSection& c, ShowSettings& s) {
  read_common(c, s.sacn, e131::kPort, e131::kUniverseMin, e131::kUniverseMax, "1 .. 63999, e.g. universe = 1");
  s.sacn.multicast = c.get_bool("multicast", true);
  c.finish();
}

void read_artnet(configfile::ConfigSection& c, ShowSettings& s) {
  read_common(c, s.artnet, artnet::kPort, 0, 0x7fff,
              "its 15-bit Port-Address 0 .. 32767 (Net * 256 + Sub-Net * 16 + Universe), e.g. universe = 0");
  s.artnet.multicast = false;
  c.finish();
}

void read_osc(configfile::ConfigSection& c, ShowSettings& s) {
  read_socket(c, s.osc);
  // OSC has no standard port: QLab, TouchDesigner and the rest send where they are told.
  if (!c.has("port"))
    c.fail("port",
           "is missing: OSC has no standard port. Fix: the port the show controller sends to, e.g. port = 9000");
  s.osc.port = static_cast<std::uint16_t>(c.get_int("port", 9000, 1, 65535));
  s.osc.multicast = false;
  c.finish();
}

}  // namespace papilio::show
