#include "papilio/control/histogram.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::control {

void LatencyHistogram::record(std::int64_t ns) {
  ns = std::max<std::int64_t>(0, ns);
  const std::int64_t bin = std::min<std::int64_t>(ns / 1000, kBins);
  ++bins_[static_cast<std::size_t>(bin)];
  ++count_;
  max_ = std::max(max_, ns);
}

std::int64_t LatencyHistogram::percentile(double q) const {
  if (count_ == 0) return 0;
  const auto rank = static_cast<std::uint64_t>(std::ceil(std::clamp(q, 0.0, 1.0) * static_cast<double>(count_)));
  std::uint64_t seen = 0;
  for (int b = 0; b <= kBins; ++b) {
    seen += bins_[static_cast<std::size_t>(b)];
    if (seen >= std::max<std::uint64_t>(rank, 1))
      return b == kBins ? max_ : std::min<std::int64_t>((b + 1) * 1000LL, max_);
  }
  return max_;
}

void LatencyHistogram::clear() {
  bins_.fill(0);
  count_ = 0;
  max_ = 0;
}

}  // namespace papilio::control
