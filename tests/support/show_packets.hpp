#pragma once
// Builders of well-formed E1.31 and Art-Net datagrams (tests only), laid out as ANSI E1.31-2018
// section 4 (tables 4-1, 4-2) and Art-Net 4's ArtDmx, ArtSync and ArtPoll; a test then breaks the
// one field it is about.
#include <cstdint>
#include <string_view>
#include <vector>

namespace papilio::testing {

using Bytes = std::vector<std::uint8_t>;

inline void put16(Bytes& b, std::size_t at, unsigned v) {
  b[at] = static_cast<std::uint8_t>(v >> 8);
  b[at + 1] = static_cast<std::uint8_t>(v);
}
inline void put32(Bytes& b, std::size_t at, std::uint32_t v) {
  put16(b, at, v >> 16);
  put16(b, at + 2, v & 0xffff);
}
/// A PDU's flags (0x7) and length, from `at` to the datagram's end.
inline void flags_length(Bytes& b, std::size_t at) { put16(b, at, 0x7000u | (b.size() - at)); }

inline void e131_root(Bytes& b, std::uint32_t root_vector, std::uint8_t cid_byte) {
  put16(b, 0, 0x0010);
  put16(b, 2, 0x0000);
  const char id[12] = {'A', 'S', 'C', '-', 'E', '1', '.', '1', '7', 0, 0, 0};
  for (int i = 0; i < 12; ++i) b[4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(id[i]);
  flags_length(b, 16);
  put32(b, 18, root_vector);
  for (std::size_t i = 22; i < 38; ++i) b[i] = cid_byte;
}

struct E131Data {
  std::uint16_t universe = 1;
  std::uint8_t priority = 100;
  std::uint8_t sequence = 0;
  std::uint8_t options = 0;
  std::uint16_t sync_address = 0;
  std::uint8_t start_code = 0;
  std::uint8_t cid_byte = 0xc1;  ///< every byte of the CID: tells test sources apart
  std::string_view source_name = "test console";
  Bytes slots = Bytes(512, 0);
};

/// An E1.31 data packet (table 4-1).
inline Bytes e131_data(const E131Data& p) {
  Bytes b(126 + p.slots.size(), 0);
  e131_root(b, 0x00000004, p.cid_byte);
  flags_length(b, 38);
  put32(b, 40, 0x00000002);
  for (std::size_t i = 0; i < p.source_name.size() && i < 63; ++i)
    b[44 + i] = static_cast<std::uint8_t>(p.source_name[i]);
  b[108] = p.priority;
  put16(b, 109, p.sync_address);
  b[111] = p.sequence;
  b[112] = p.options;
  put16(b, 113, p.universe);
  flags_length(b, 115);
  b[117] = 0x02;
  b[118] = 0xa1;
  put16(b, 119, 0);
  put16(b, 121, 1);
  put16(b, 123, static_cast<unsigned>(p.slots.size() + 1));
  b[125] = p.start_code;
  for (std::size_t i = 0; i < p.slots.size(); ++i) b[126 + i] = p.slots[i];
  return b;
}

/// An E1.31 universe synchronisation packet (table 4-2).
inline Bytes e131_sync(std::uint16_t sync_address, std::uint8_t sequence) {
  Bytes b(49, 0);
  e131_root(b, 0x00000008, 0xc1);
  flags_length(b, 38);
  put32(b, 40, 0x00000001);
  b[44] = sequence;
  put16(b, 45, sync_address);
  return b;
}

/// An E1.31 universe discovery packet (table 4-3) listing `universes`.
inline Bytes e131_discovery(const std::vector<std::uint16_t>& universes) {
  Bytes b(120 + 2 * universes.size(), 0);
  e131_root(b, 0x00000008, 0xc1);
  flags_length(b, 38);
  put32(b, 40, 0x00000002);
  flags_length(b, 112);
  put32(b, 114, 0x00000001);
  for (std::size_t i = 0; i < universes.size(); ++i) put16(b, 120 + 2 * i, universes[i]);
  return b;
}

/// An Art-Net packet's ID, OpCode and ProtVer (14), in `size` bytes (at least 12).
inline Bytes artnet_header(std::uint16_t opcode, std::size_t size) {
  Bytes b(size < 12 ? 12 : size, 0);
  const char id[8] = {'A', 'r', 't', '-', 'N', 'e', 't', 0};
  for (int i = 0; i < 8; ++i) b[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(id[i]);
  b[8] = static_cast<std::uint8_t>(opcode);  // OpCode: low byte first
  b[9] = static_cast<std::uint8_t>(opcode >> 8);
  put16(b, 10, 14);  // ProtVer: high byte first
  return b;
}

/// An ArtDmx packet to `port_address` (15 bits) carrying `slots` (an even count, 2..512).
inline Bytes artnet_dmx(std::uint16_t port_address, const Bytes& slots, std::uint8_t sequence = 0) {
  Bytes b = artnet_header(0x5000, 18 + slots.size());
  b[12] = sequence;
  b[14] = static_cast<std::uint8_t>(port_address);
  b[15] = static_cast<std::uint8_t>(port_address >> 8);
  put16(b, 16, static_cast<unsigned>(slots.size()));
  for (std::size_t i = 0; i < slots.size(); ++i) b[18 + i] = slots[i];
  return b;
}

/// An ArtSync packet, as Art-Net 4's "ArtSync - Packet Definition" lays it out: ID "Art-Net\0" (8),
/// OpCode OpSync 0x5200 low byte first (2), ProtVerHi 0, ProtVerLo 14 (2), Aux1 and Aux2, "transmitted
/// as zero" (2): 14 bytes.
inline Bytes artnet_sync() {
  const Bytes b{'A', 'r', 't', '-', 'N', 'e', 't', 0, 0x00, 0x52, 0, 14, 0, 0};
  return b;
}

/// The control personality's five slots at `address` (1-based) in a 512-slot universe.
inline Bytes control_slots(int address, std::uint8_t cue, std::uint8_t speed = 0, std::uint8_t tempo = 0,
                           std::uint8_t intensity = 0, std::uint8_t estop = 0) {
  Bytes s(512, 0);
  const auto a = static_cast<std::size_t>(address - 1);
  s[a] = cue;
  s[a + 1] = speed;
  s[a + 2] = tempo;
  s[a + 3] = intensity;
  s[a + 4] = estop;
  return s;
}

}  // namespace papilio::testing
