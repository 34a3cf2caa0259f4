#pragma once
// OSC (Open Sound Control 1.0) datagrams through liblo: its deserialiser checks the message (the
// address, the type tag string, each argument's size and padding) and papilio's address map
// (ShowInputs::on_osc) checks what the message asks for. papilio owns the socket, bound to [osc]'s
// interface and port; liblo 0.31's servers bind every interface, which a show network must not
// have.
#include <cstdint>
#include <span>
#include <vector>

#include "papilio/show/show_inputs.hpp"

namespace papilio::show::osc {

/// One datagram from `from_ip` (host order) through liblo and the address map. `datagram` is the
/// receiver's own buffer (liblo's deserialiser takes it as mutable). A bundle's messages act in
/// order, each checked as one alone; a bundle that breaks OSC's layout, or nests deeper than 4 or
/// holds more than 64 messages, is refused whole and counted.
void dispatch(ShowInputs& inputs, std::span<std::uint8_t> datagram, std::uint32_t from_ip,
              const std::vector<std::uint32_t>& allow);

}  // namespace papilio::show::osc
