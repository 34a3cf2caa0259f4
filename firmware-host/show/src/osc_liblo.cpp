#include "papilio/show/osc_liblo.hpp"

#include <lo/lo.h>

#include <array>
#include <cstring>
#include <memory>
#include <optional>

namespace papilio::show::osc {

namespace {

// OSC 1.0: a bundle is "#bundle\0", an 8-byte time tag, then elements, each a big-endian int32
// size (a multiple of 4) and that many bytes: a message, or a bundle in its turn.
constexpr char kBundle[8] = {'#', 'b', 'u', 'n', 'd', 'l', 'e', '\0'};
constexpr std::size_t kBundleHeader = 16;
// A bundle is looked at whole before any of it acts, within these bounds (a datagram of 1500 bytes
// holds at most about 90 of the shortest messages).
constexpr int kMaxBundleDepth = 4;
constexpr int kMaxBundleMessages = 64;

bool is_bundle(std::span<const std::uint8_t> d) {
  return d.size() >= sizeof kBundle && std::memcmp(d.data(), kBundle, sizeof kBundle) == 0;
}

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}

// Why the bundle `d` cannot be taken (its layout, or its bounds), or none; `messages` counts the
// messages in it and the bundles inside it.
std::optional<OscError> check_bundle(std::span<const std::uint8_t> d, int depth, int& messages) {
  if (d.size() < kBundleHeader) return OscError::malformed;
  if (depth > kMaxBundleDepth) return OscError::bundle;
  for (std::size_t at = kBundleHeader; at < d.size();) {
    if (d.size() - at < 4) return OscError::malformed;
    const std::uint32_t n = be32(d.data() + at);
    at += 4;
    if (n == 0 || n % 4 != 0 || n > d.size() - at) return OscError::malformed;
    const auto element = d.subspan(at, n);
    if (is_bundle(element)) {
      if (auto e = check_bundle(element, depth + 1, messages)) return e;
    } else if (++messages > kMaxBundleMessages) {
      return OscError::bundle;
    }
    at += n;
  }
  return std::nullopt;
}

void dispatch_message(ShowInputs& inputs, std::span<std::uint8_t> d, std::uint32_t from_ip,
                      const std::vector<std::uint32_t>& allow);

// Every message of a checked bundle, in order (nested bundles in place).
void dispatch_bundle(ShowInputs& inputs, std::span<std::uint8_t> d, std::uint32_t from_ip,
                     const std::vector<std::uint32_t>& allow) {
  for (std::size_t at = kBundleHeader; at < d.size();) {
    const std::uint32_t n = be32(d.data() + at);
    at += 4;
    const auto element = d.subspan(at, n);
    if (is_bundle(element)) dispatch_bundle(inputs, element, from_ip, allow);
    else dispatch_message(inputs, element, from_ip, allow);
    at += n;
  }
}

void dispatch_message(ShowInputs& inputs, std::span<std::uint8_t> d, std::uint32_t from_ip,
                      const std::vector<std::uint32_t>& allow) {
  int result = 0;
  const std::unique_ptr<std::remove_pointer_t<lo_message>, decltype(&lo_message_free)> m(
      d.empty() ? nullptr : lo_message_deserialise(d.data(), d.size(), &result), &lo_message_free);
  const char* path = m ? lo_get_path(d.data(), static_cast<ssize_t>(d.size())) : nullptr;
  if (!m || !path) return inputs.osc_refused(OscError::malformed);
  const char* types = lo_message_get_types(m.get());
  const int argc = lo_message_get_argc(m.get());
  lo_arg** argv = lo_message_get_argv(m.get());
  std::array<OscArg, 8> args{};
  // More arguments than any address takes: no address's types.
  const std::size_t n = argc < 0 ? 0 : static_cast<std::size_t>(argc);
  if (n > args.size() || !types || std::strlen(types) != n) {
    const OscArg too_many[9] = {};
    return inputs.on_osc(path, std::span<const OscArg>(too_many, 9), from_ip, allow);
  }
  // liblo's argv points into its copy of the message, where OSC aligns each argument to 4 bytes
  // only: an int64 or a double there is misaligned for a load of its type (found by fuzz/), so
  // each value is copied out byte-wise.
  const auto read = [&](std::size_t i, auto value) {
    std::memcpy(&value, argv[i], sizeof value);
    return static_cast<double>(value);
  };
  for (std::size_t i = 0; i < n; ++i) {
    args[i].type = types[i];
    switch (types[i]) {
      case LO_INT32: args[i].number = read(i, std::int32_t{}); break;
      case LO_INT64: args[i].number = read(i, std::int64_t{}); break;
      case LO_FLOAT: args[i].number = read(i, float{}); break;
      case LO_DOUBLE: args[i].number = read(i, double{}); break;
      default: break;
    }
  }
  inputs.on_osc(path, std::span<const OscArg>(args.data(), n), from_ip, allow);
}

}  // namespace

void dispatch(ShowInputs& inputs, std::span<std::uint8_t> d, std::uint32_t from_ip,
              const std::vector<std::uint32_t>& allow) {
  if (!is_bundle(d)) return dispatch_message(inputs, d, from_ip, allow);
  // A bundle's messages act at once, in order, each checked as a message alone is: papilio does
  // not schedule by its time tag (QLab and TouchDesigner send "immediately"). A bundle that breaks
  // OSC's layout, or its bounds, is refused whole, before any of it acts.
  int messages = 0;
  if (auto e = check_bundle(d, 1, messages)) return inputs.osc_refused(*e);
  if (messages == 0) return inputs.osc_refused(OscError::malformed);  // an empty bundle asks nothing
  dispatch_bundle(inputs, d, from_ip, allow);
}

}  // namespace papilio::show::osc
