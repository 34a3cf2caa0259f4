#pragma once
// The Art-Net packets papilio takes (Art-Net 4, Artistic Licence: "ArtDmx", "ArtSync", "ArtPoll"),
// decoded as the specification lays them out. Pure: bytes in, a view of the packet or the first
// rule it breaks out; no I/O, no allocation. The slots' view points into the datagram.
#include <cstdint>
#include <span>

namespace papilio::show::artnet {

/// The UDP port of every Art-Net packet (0x1936).
inline constexpr std::uint16_t kPort = 6454;
/// The protocol revision this decoder speaks; older packets are refused (ProtVer, 14).
inline constexpr std::uint16_t kProtocolVersion = 14;
/// Art-Net 4, ArtSync, "Managing Synchronous and non-Synchronous modes": a node in synchronous mode
/// falls back to non-synchronous (each ArtDmx output at once) when no ArtSync came for 4 s or more.
inline constexpr double kSyncTimeoutS = 4.0;

enum class OpCode : std::uint16_t { poll = 0x2000, dmx = 0x5000, sync = 0x5200 };

/// The first rule a datagram breaks.
enum class Error : std::uint8_t {
  none,
  truncated,         ///< shorter than its packet's fixed part, or than its Length says
  id,                ///< not "Art-Net\0"
  protocol_version,  ///< ProtVer below 14
  port_address,      ///< Net's top bit set: a Port-Address is 15 bits
  length,            ///< Length odd, or outside 2..512
};
inline constexpr std::size_t kErrorCount = static_cast<std::size_t>(Error::length) + 1;

enum class Kind : std::uint8_t { dmx, sync, poll, other };

/// An ArtDmx packet.
struct Dmx {
  std::uint8_t sequence = 0;       ///< 1..255 in order, 0: the sender does not number them
  std::uint8_t physical = 0;       ///< the sender's own input port, for information
  std::uint16_t port_address = 0;  ///< Net (7 bits), Sub-Net (4), Universe (4): 15 bits
  std::span<const std::uint8_t> slots;
};

struct Packet {
  Error error = Error::none;
  Kind kind = Kind::other;
  std::uint16_t opcode = 0;  ///< as received, for a kind of `other`
  Dmx dmx;
  bool ok() const { return error == Error::none; }
};

/// Decodes one UDP datagram. An ArtDmx is checked whole; ArtSync and ArtPoll as far as their
/// fixed part; any other OpCode decodes as Kind::other (papilio ignores it, and counts it).
Packet decode(std::span<const std::uint8_t> datagram);

const char* to_string(Error e);

}  // namespace papilio::show::artnet
