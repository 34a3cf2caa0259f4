// Fuzz target "e131": a datagram on the sACN port, through show::e131::decode and then what the
// receiver thread does with it (show::ShowInputs: the allow-list, the patched universe's holder,
// the control personality), and again through a direct patch with the sync packets its source
// would send (E1.31-2018 section 11). A packet that decodes must keep ANSI E1.31-2018's ranges: universe
// 1..63999, priority 0..200, at most 512 slots inside the datagram.
#include <array>

#include "papilio/show/e131.hpp"
#include "show_fuzz.hpp"

using papilio::fuzz::require;
namespace show = papilio::show;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> datagram(data, size);
  const show::e131::Packet p = show::e131::decode(datagram);
  papilio::fuzz::note(show::e131::to_string(p.error));
  if (p.ok() && p.kind == show::e131::Kind::data) {
    const auto& d = p.data;
    require(d.universe >= 1 && d.universe <= 63999, "universe 1..63999");
    require(d.priority <= 200, "priority 0..200");
    require(d.slots.size() <= 512, "at most 512 slots");
    require(d.slots.empty() || (d.slots.data() >= data && d.slots.data() + d.slots.size() <= data + size),
            "the slots lie in the datagram");
    require(d.source_name.size() <= 64, "a source name of 64 bytes at most");
  }
  show::ShowInputs in(papilio::fuzz::fuzz_patch(p.ok() && p.kind == show::e131::Kind::data ? p.data.universe : 1),
                      show::Patch{});
  in.on_e131(datagram, 0x7f000001, 0.0);
  in.on_e131(datagram, 0x7f000001, 0.1);
  in.expire(3.0);
  papilio::fuzz::check_show_state(in);
  require(in.counters().received == 2, "both datagrams counted");
  // The direct personality, and universe sync (section 11): the datagram, the sync packet its
  // source would send for it, the datagram again and its sync, then a silence.
  show::Patch direct = papilio::fuzz::fuzz_patch(1);
  if (p.ok() && p.kind == show::e131::Kind::data) direct.universe = p.data.universe;
  direct.personality = show::Personality::direct;
  direct.joints = 10;
  show::ShowInputs node(direct, show::Patch{});
  std::array<std::uint8_t, show::e131::kSyncPacketSize> sync{};
  show::e131::encode_sync(sync, p.cid, 1, p.ok() && p.kind == show::e131::Kind::data ? p.data.sync_address : 1);
  node.on_e131(datagram, 0x7f000001, 0.0);
  node.on_e131(sync, 0x7f000001, 0.01);
  node.on_e131(datagram, 0x7f000001, 0.02);
  node.on_e131(sync, 0x7f000001, 0.03);
  node.expire(3.0);
  const show::ShowCounters& k = node.counters();
  require(node.direct().levels.joints <= show::kMaxDirectJoints, "no more joints than a personality carries");
  require(node.direct().serial <= k.accepted, "a frame applied for each accepted packet at most");
  require(k.synced <= k.held_for_sync && k.held_for_sync <= k.accepted, "a sync releases only held data");
  require(k.received == 4, "every datagram counted");
  return 0;
}
