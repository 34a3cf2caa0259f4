// Fuzz target "artnet": a datagram on the Art-Net port, through show::artnet::decode and then what
// the receiver thread does with it (show::ShowInputs). An ArtDmx that decodes carries an even
// 2..512 slots inside the datagram, to a 15-bit Port-Address. The datagram comes twice between a
// console's own ArtDmx and ArtSync packets, so ArtSync's synchronous mode (Art-Net 4, "Managing
// Synchronous and non-Synchronous modes") meets it: buffered, released, replaced, timed out.
#include <array>

#include "papilio/show/artnet.hpp"
#include "show_fuzz.hpp"

using papilio::fuzz::require;
namespace show = papilio::show;

namespace {

// ArtSync: ID, OpCode 0x5200 (low byte first), ProtVer 14 (high byte first), Aux1, Aux2.
constexpr std::array<std::uint8_t, 14> kArtSync = {'A', 'r', 't', '-', 'N', 'e', 't', 0, 0x00, 0x52, 0, 14, 0, 0};

// ArtDmx of two slots to `port_address`, unsequenced (Sequence 0).
std::array<std::uint8_t, 20> art_dmx(std::uint16_t port_address) {
  return {'A',
          'r',
          't',
          '-',
          'N',
          'e',
          't',
          0,
          0x00,
          0x50,
          0,
          14,
          0,
          0,
          static_cast<std::uint8_t>(port_address),
          static_cast<std::uint8_t>(port_address >> 8),
          0,
          2,
          15,
          200};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> datagram(data, size);
  const show::artnet::Packet p = show::artnet::decode(datagram);
  papilio::fuzz::note(show::artnet::to_string(p.error));
  const bool dmx = p.ok() && p.kind == show::artnet::Kind::dmx;
  if (dmx) {
    const auto n = p.dmx.slots.size();
    require(n >= 2 && n <= 512 && n % 2 == 0, "an even 2..512 slots");
    require(p.dmx.slots.data() >= data && p.dmx.slots.data() + n <= data + size, "the slots lie in the datagram");
    require(p.dmx.port_address <= 0x7fff, "a 15-bit Port-Address");
  }
  const std::uint16_t universe = dmx ? p.dmx.port_address : 0;
  show::ShowInputs in(show::Patch{}, papilio::fuzz::fuzz_patch(universe));
  constexpr std::uint32_t kIp = 0x7f000001;
  in.on_artnet(art_dmx(universe), kIp, 6454, 0.0);
  in.on_artnet(datagram, kIp, 6454, 0.01);
  in.on_artnet(kArtSync, kIp, 6454, 0.05);
  in.on_artnet(datagram, kIp, 6454, 0.1);
  in.on_artnet(kArtSync, kIp, 6454, 0.15);
  in.on_artnet(datagram, kIp, 6454, 0.2);
  in.expire(3.0);  // past the loss timeout: a frame still buffered is dropped with its source
  in.expire(8.0);  // and past ArtSync's 4 s
  papilio::fuzz::check_show_state(in);
  const show::ShowCounters& k = in.counters();
  require(k.received == 6, "every datagram counted");
  require(k.synced <= k.held_for_sync && k.held_for_sync <= k.accepted, "an ArtSync releases only buffered data");
  require(k.synced + k.sync_ignored <= k.sync, "an ArtSync acts at most once, or is ignored");
  return 0;
}
