// Fuzz target "osc": a datagram on the OSC port (a message, or a bundle of them, whose layout
// osc_liblo.cpp checks), through liblo's message deserialiser
// (lo_message_deserialise: the address, the type tag string, each argument's size and padding)
// and papilio's address map (show::ShowInputs::on_osc), as the receiver thread takes it. Whatever
// the bytes, the faders stay finite and in range, and every packet is counted once.
#include <vector>

#include "papilio/show/osc_liblo.hpp"
#include "show_fuzz.hpp"

using papilio::fuzz::require;
namespace show = papilio::show;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The receiver hands liblo its own buffer; so does this.
  std::vector<std::uint8_t> datagram(data, data + size);
  show::ShowInputs in{show::Patch{}, show::Patch{}};
  show::osc::dispatch(in, datagram, 0x7f000001, {});
  // A message, or a refused datagram, counts one; a bundle one for each of its messages (64 at most).
  const std::uint64_t once = in.counters().received;
  require(once >= 1 && once <= 64, "a datagram counts 1 .. 64 messages");
  datagram.assign(data, data + size);
  show::osc::dispatch(in, datagram, 0x7f000001, {0x7f000002});  // and once from a source not allowed
  papilio::fuzz::check_show_state(in);
  const show::ShowCounters& k = in.counters();
  require(k.received == 2 * once, "both datagrams counted, alike");
  require(k.not_allowed <= once, "the second only is off the allow-list");
  require(in.state().levels.tempo.value_or(0.0) <= 3.0, "an OSC tempo is 0..3");
  return 0;
}
