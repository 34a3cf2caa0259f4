#pragma once
// The [sacn] and [artnet] sections of a sculpture config (docs/show-control.md, "Config"). Neither
// is there by default, and nothing listens then: a section turns its input on, bound to the
// address and port it names.
#include <cstdint>
#include <string>
#include <vector>

#include "papilio/configfile/section.hpp"
#include "papilio/show/show_inputs.hpp"

namespace papilio::show {

/// One network input's socket and patch.
struct InputSettings {
  Patch patch;            ///< patch.enabled: the section is there
  std::string interface;  ///< the IPv4 address of the interface to bind (and join groups) on
  std::uint16_t port = 0;
  bool multicast = true;  ///< sACN: join the universe's group 239.255.{hi}.{lo} on `interface`
  int line = 0;           ///< where the section starts, for messages
};

/// [sacn_out]: papilio as the conductor (docs/show-control.md, "sACN out"). It publishes each
/// butterfly's joints in the direct personality, butterfly b on universe `universe + b` at
/// `address`, at the loop rate, with universe synchronisation.
struct SacnOutSettings {
  bool enabled = false;   ///< the section is there: nothing is sent without it
  std::string interface;  ///< the IPv4 address it sends from (and the multicast interface)
  std::uint32_t interface_ip = 0;
  std::uint32_t destination = 0;  ///< 0: multicast, each universe to its group; else a unicast IPv4
  std::uint16_t port = e131::kPort;
  std::uint16_t universe = 1;       ///< butterfly 0's; butterfly b's is universe + b
  int address = 1;                  ///< the personality's first slot in each universe
  std::uint8_t priority = 100;      ///< 0 .. 200 (section 6.2.3)
  std::uint16_t sync_universe = 0;  ///< the synchronisation address (0: unsynchronised); default universe
  std::string source_name = "papilio";
  bool has_cid = false;  ///< false: derived from this machine's id (the app does it)
  e131::Cid cid{};
  int line = 0;
};

struct ShowSettings {
  InputSettings sacn, artnet;
  InputSettings osc;  ///< [osc]: patch.enabled and patch.allow only (OSC has no universe)
  SacnOutSettings sacn_out;
  /// A network input listens (the receiver's thread runs).
  bool any() const { return sacn.patch.enabled || artnet.patch.enabled || osc.patch.enabled; }
  /// The joints follow a direct personality.
  bool direct() const {
    return (sacn.patch.enabled && sacn.patch.personality == Personality::direct) ||
           (artnet.patch.enabled && artnet.patch.personality == Personality::direct);
  }
};

/// Reads [sacn] (universe 1..63999) into `s.sacn`. Throws ConfigError.
void read_sacn(configfile::ConfigSection& section, ShowSettings& s);
/// Reads [artnet] (universe: the 15-bit Port-Address, 0..32767) into `s.artnet`. Throws ConfigError.
void read_artnet(configfile::ConfigSection& section, ShowSettings& s);

/// Reads [osc] (interface, port, allow) into `s.osc`. Throws ConfigError.
void read_osc(configfile::ConfigSection& section, ShowSettings& s);

/// Reads [sacn_out] into `s.sacn_out`. Throws ConfigError.
void read_sacn_out(configfile::ConfigSection& section, ShowSettings& s);

/// A UUID in its text form (8-4-4-4-12 hex digits); false if `text` is none.
bool parse_uuid(const std::string& text, e131::Cid& out);
/// The text form of a CID.
std::string format_uuid(const e131::Cid& cid);

/// Sets the joint count of the direct patches, and checks that their footprint (two slots a
/// joint) fits in the universe from their address. Throws ConfigError naming `file`.
void fit_direct(ShowSettings& s, int joints, const std::string& file);

/// What `papilio check` says of the show inputs: a line each, or that nothing listens.
std::vector<std::string> describe(const ShowSettings& s);

/// An IPv4 address in dotted quad, in host order; false if `text` is none.
bool parse_ipv4(const std::string& text, std::uint32_t& out);
/// The dotted quad of an IPv4 address in host order.
std::string format_ipv4(std::uint32_t host_order);

}  // namespace papilio::show
