#include "papilio/hal/modbus/bus_config.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace papilio::hal::modbus {

Profile generic_profile() { return Profile{}; }

std::optional<Profile> builtin_profile(std::string_view name) {
  if (name == "generic") return generic_profile();
  // The same board with targets and positions in 0.1° from the centre (signed), as many
  // "smart servo" controllers report them.
  if (name == "generic-decidegree") {
    Profile p = generic_profile();
    p.name = "generic-decidegree";
    p.target_unit = TargetUnit::tenth_degree;
    p.no_pulse_value = 0x8000;
    p.pulse_resolution_us = 0.1 * p.us_per_degree;
    return p;
  }
  return std::nullopt;
}

std::vector<std::string> builtin_profile_names() { return {"generic", "generic-decidegree"}; }

int BusConfig::total_channels() const {
  int n = 0;
  for (const Driver& d : drivers) n += d.channels;
  return n;
}

double BusConfig::frame_rate_bound_hz() const { return wire_budget(*this).max_update_hz; }

int BusConfig::frame_bytes() const {
  const WireBudget w = wire_budget(*this);
  return w.request_bytes + w.response_bytes;
}

std::vector<std::string> BusConfig::describe() const {
  const WireBudget budget = wire_budget(*this);
  std::vector<std::string> lines{modbus::describe(*this) +
                                 (watchdog_s > 0 ? fmt::format(", watchdog {:g} ms", watchdog_s * 1e3) : "")};
  for (const Driver& d : drivers) {
    const Profile& p = d.profile;
    std::string faults;
    if (p.fault_register >= 0)
      faults =
          fmt::format("; fault bits in input register {}: 0x{:04x} watchdog (re-armed), 0x{:04x} travel (stops "
                      "the run){}",
                      p.fault_register, p.watchdog_fault_bit, p.travel_fault_bit,
                      p.stop_fault_bits ? fmt::format(", 0x{:04x} stop_fault_bits (stop the run)", p.stop_fault_bits)
                                        : "");
    lines.push_back(fmt::format("unit {}: {} channels, profile {}{}", d.unit_id, d.channels, p.name, faults));
  }
  lines.push_back(fmt::format("{} → {:g} frames/s", budget.explain, budget.computed_hz));
  return lines;
}

double rtu_frame_gap_s(const RtuSettings& rtu) {
  // Modbus over Serial Line V1.02, 2.5.1.1: t3.5 is 3.5 character times, and "for baud rates
  // greater than 19200 Bps, fixed values for the 2 timers should be used: ... 1.750ms for t3.5".
  if (rtu.baud > 19200) return 1.75e-3;
  return 3.5 * rtu.bits_per_char() / static_cast<double>(rtu.baud);
}

Span feedback_span(const Profile& p, int channels) {
  int lo = std::numeric_limits<int>::max(), hi = -1;
  auto cover = [&](int first, int count) {
    if (first < 0 || count <= 0) return;
    lo = std::min(lo, first);
    hi = std::max(hi, first + count - 1);
  };
  cover(p.fault_register, 1);
  cover(p.heartbeat_register, 1);
  cover(p.position_register, channels);
  if (hi < 0) return {};
  return {lo, hi - lo + 1};
}

Span target_span(const Profile& p, int channels) { return {p.target_register, channels}; }

std::uint16_t encode_target(const Profile& p, double pulse_us) {
  if (!(pulse_us > 0.0)) return p.no_pulse_value;
  if (p.target_unit == TargetUnit::pulse_us) {
    const long v = std::lround(pulse_us);
    return static_cast<std::uint16_t>(std::clamp<long>(v, 1, 65535));
  }
  const long tenths = std::lround((pulse_us - p.center_us) / p.us_per_degree * 10.0);
  // -32768 (0x8000) is "no pulse"; a real angle never needs it.
  const auto v = static_cast<std::int16_t>(std::clamp<long>(tenths, -32767, 32767));
  return static_cast<std::uint16_t>(v);
}

bool decode_position(const Profile& p, std::uint16_t value, double& pulse_us) {
  if (value == p.no_pulse_value) return false;
  if (p.target_unit == TargetUnit::pulse_us) {
    pulse_us = value;
    return true;
  }
  const auto tenths = static_cast<std::int16_t>(value);
  pulse_us = p.center_us + tenths * 0.1 * p.us_per_degree;
  return true;
}

bool decode_feedback(const Profile& p, int channels, std::span<const std::uint16_t> regs, FeedbackReading& out) {
  out = FeedbackReading{};
  const Span span = feedback_span(p, channels);
  if (channels < 1 || channels > kMaxChannels || span.count <= 0 || regs.size() != static_cast<std::size_t>(span.count))
    return false;
  // Every register the profile names lies inside the span (feedback_span covers them all).
  auto reg = [&](int address) { return regs[static_cast<std::size_t>(address - span.first)]; };
  if (p.fault_register >= 0) out.faults = reg(p.fault_register);
  if (p.heartbeat_register >= 0) out.heartbeat = reg(p.heartbeat_register);
  for (int c = 0; c < channels && p.has_position(); ++c) {
    const auto k = static_cast<std::size_t>(c);
    out.valid[k] = decode_position(p, reg(p.position_register + c), out.pulse_us[k]);
    if (!out.valid[k]) out.pulse_us[k] = 0.0;
  }
  return true;
}

namespace {
// ADU sizes. RTU: address + PDU + CRC-16. TCP: the 7-byte MBAP header (transaction, protocol,
// length, unit) + PDU. PDUs (Modbus Application Protocol V1.1b3, 6.12 and 6.4):
// write multiple registers request fc, start, quantity, byte count, 2n data = 6 + 2n; its
// response fc, start, quantity = 5; read input registers request = 5, response fc, byte count,
// 2m data = 2 + 2m.
constexpr int kRtuOverhead = 1 + 2;
constexpr int kTcpOverhead = 7;
// Per TCP segment on Ethernet: preamble+SFD 8, MAC header 14, FCS 4, inter-frame gap 12, IPv4 20,
// TCP 20 + 12 (timestamps option).
constexpr int kTcpSegmentOverhead = 8 + 14 + 4 + 12 + 20 + 32;
}  // namespace

WireBudget wire_budget(const BusConfig& c) {
  WireBudget b;
  const bool rtu = c.transport == Transport::rtu;
  const int adu = rtu ? kRtuOverhead : kTcpOverhead;
  double wire_bytes = 0.0;  // bytes whose time counts, incl. TCP/IP overhead
  int writes = 0, reads = 0, write_regs = 0, read_regs = 0;
  for (const Driver& d : c.drivers) {
    const int req = adu + 6 + 2 * d.channels, rsp = adu + 5;
    b.request_bytes += req;
    b.response_bytes += rsp;
    ++writes;
    write_regs += d.channels;
    if (!rtu) wire_bytes += 2 * kTcpSegmentOverhead;
    const Span fs = feedback_span(d.profile, d.channels);
    if (fs.count > 0) {
      b.request_bytes += adu + 5;
      b.response_bytes += adu + 2 + 2 * fs.count;
      ++reads;
      read_regs += fs.count;
      if (!rtu) wire_bytes += 2 * kTcpSegmentOverhead;
    }
  }
  b.requests_per_frame = writes + reads;
  wire_bytes += b.request_bytes + b.response_bytes;
  const double turnaround = b.requests_per_frame * c.turnaround_s;
  std::string what = fmt::format("{} request{} a frame (write {} register{}{}), {} bytes", b.requests_per_frame,
                                 b.requests_per_frame == 1 ? "" : "s", write_regs, write_regs == 1 ? "" : "s",
                                 reads ? fmt::format(", read {}", read_regs) : "", b.request_bytes + b.response_bytes);
  if (rtu) {
    const double char_s = c.rtu.bits_per_char() / static_cast<double>(c.rtu.baud);
    const double chars = wire_bytes * char_s;
    const double gaps = 2.0 * b.requests_per_frame * rtu_frame_gap_s(c.rtu);
    b.seconds_per_frame = chars + gaps + turnaround;
    b.explain = fmt::format("{} at {} baud {}{}{} ({} bits a character): {:.2f} ms of characters + {} gaps of "
                            "{:.2f} ms + turnaround {:.2f} ms = {:.2f} ms",
                            what, c.rtu.baud, c.rtu.data_bits, c.rtu.parity, c.rtu.stop_bits, c.rtu.bits_per_char(),
                            chars * 1e3, 2 * b.requests_per_frame, rtu_frame_gap_s(c.rtu) * 1e3, turnaround * 1e3,
                            b.seconds_per_frame * 1e3);
  } else {
    const double line = wire_bytes * 8.0 / (c.tcp.link_mbps * 1e6);
    b.seconds_per_frame = line + turnaround;
    b.explain = fmt::format("{} ({} on the wire with TCP/IP) at {:g} Mbit/s: {:.3f} ms + turnaround {:.2f} ms = "
                            "{:.2f} ms",
                            what, static_cast<int>(wire_bytes), c.tcp.link_mbps, line * 1e3, turnaround * 1e3,
                            b.seconds_per_frame * 1e3);
  }
  b.computed_hz = b.seconds_per_frame > 0.0 ? 1.0 / b.seconds_per_frame : 0.0;
  // Shown and compared with one decimal, rounded down so the loop never asks for more.
  b.computed_hz = std::floor(b.computed_hz * 10.0) / 10.0;
  b.max_update_hz = c.max_update_hz > 0.0 ? std::min(c.max_update_hz, b.computed_hz) : b.computed_hz;
  return b;
}

std::string describe(const BusConfig& c) {
  if (c.transport == Transport::tcp) return fmt::format("modbus-tcp {}:{}", c.tcp.host, c.tcp.port);
  return fmt::format("modbus-rtu {} {} {}{}{}", c.rtu.device, c.rtu.baud, c.rtu.data_bits, c.rtu.parity,
                     c.rtu.stop_bits);
}

}  // namespace papilio::hal::modbus
