#pragma once
// The "direct" personality (docs/show-control.md, "Channel map: the direct personality"): two DMX
// slots per joint at a butterfly's start address, coarse then fine, a 16-bit position within the
// joint's own travel. A console, or another papilio (the conductor, sacn_sender.hpp), drives the
// joints with it; the node's limiter, guard, calibration and safety still apply. Pure: slot levels
// in, positions out, and back.
#include <array>
#include <cstdint>
#include <span>

namespace papilio::show {

/// The most joints a direct personality carries (a bus's channels: hal::kMaxChannels).
inline constexpr int kMaxDirectJoints = 32;

/// The slots of the direct personality, as a console's patch shows them.
struct DirectSlots {
  static constexpr int per_joint = 2;  ///< coarse (the high byte) at +2j, fine (the low byte) at +2j+1
  static constexpr int footprint(int joints) { return per_joint * joints; }
};

/// The 16-bit value of joint j's slots, coarse × 256 + fine, for `joints` joints.
struct DirectLevels {
  int joints = 0;
  std::array<std::uint16_t, kMaxDirectJoints> value{};
  bool operator==(const DirectLevels&) const = default;
};

/// The 16-bit value that is a joint's centre, (min + max) / 2.
inline constexpr std::uint16_t kDirectCentre = 32768;

/// Decodes `joints` joints from `start_address` (1-based, as consoles number slots) of a universe's
/// `slots`. Slots past the universe's end read 0, as DMX512 receivers treat a short packet.
DirectLevels decode_direct(std::span<const std::uint8_t> slots, int start_address, int joints);

/// A joint's angle for a 16-bit value, within its travel [min_deg, max_deg]:
/// centre + (value − 32768) / 32767 × (max − min) / 2, held at min_deg: 65535 is max_deg, 32768
/// the centre, 1 and 0 min_deg.
double direct_degrees(std::uint16_t value, double min_deg, double max_deg);
/// The 16-bit value of an angle, the inverse of direct_degrees (an angle outside the travel is held
/// to its end): 1 at min_deg, 32768 at the centre, 65535 at max_deg.
std::uint16_t direct_value(double deg, double min_deg, double max_deg);

/// Writes `values` as the personality at `start_address` into `slots` (coarse then fine per joint);
/// the slots past the universe are left out.
void encode_direct(std::span<std::uint8_t> slots, int start_address, std::span<const std::uint16_t> values);

}  // namespace papilio::show
