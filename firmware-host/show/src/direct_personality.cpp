#include "papilio/show/direct_personality.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::show {

DirectLevels decode_direct(std::span<const std::uint8_t> slots, int start_address, int joints) {
  const auto at = [&](long i) -> unsigned {
    return i >= 0 && static_cast<std::size_t>(i) < slots.size() ? slots[static_cast<std::size_t>(i)] : 0u;
  };
  DirectLevels d;
  d.joints = std::clamp(joints, 0, kMaxDirectJoints);
  for (int j = 0; j < d.joints; ++j) {
    const long coarse = static_cast<long>(start_address) - 1 + DirectSlots::per_joint * j;
    d.value[static_cast<std::size_t>(j)] = static_cast<std::uint16_t>((at(coarse) << 8) | at(coarse + 1));
  }
  return d;
}

double direct_degrees(std::uint16_t value, double min_deg, double max_deg) {
  const double centre = 0.5 * (min_deg + max_deg), half = 0.5 * (max_deg - min_deg);
  // 32767 steps each side of the centre, so the centre is a value (32768) and both ends are too
  // (1 and 65535); 0, one step past min_deg, is held there.
  return std::max(min_deg, centre + (static_cast<double>(value) - kDirectCentre) / 32767.0 * half);
}

std::uint16_t direct_value(double deg, double min_deg, double max_deg) {
  const double centre = 0.5 * (min_deg + max_deg), half = 0.5 * (max_deg - min_deg);
  if (!(half > 0.0) || !std::isfinite(deg)) return kDirectCentre;
  const double steps = std::clamp((deg - centre) / half, -1.0, 1.0) * 32767.0;
  return static_cast<std::uint16_t>(kDirectCentre + std::lround(steps));
}

void encode_direct(std::span<std::uint8_t> slots, int start_address, std::span<const std::uint16_t> values) {
  const auto put = [&](long i, unsigned v) {
    if (i >= 0 && static_cast<std::size_t>(i) < slots.size())
      slots[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v);
  };
  for (std::size_t j = 0; j < values.size(); ++j) {
    const long coarse = static_cast<long>(start_address) - 1 + DirectSlots::per_joint * static_cast<long>(j);
    put(coarse, values[j] >> 8u);
    put(coarse + 1, values[j] & 0xffu);
  }
}

}  // namespace papilio::show
