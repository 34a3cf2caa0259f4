#include "papilio/control/bus_skew.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <limits>

namespace papilio::control {

namespace {

std::string us(std::int64_t ns) { return fmt::format("{:.0f}", static_cast<double>(ns) * 1e-3); }

}  // namespace

BusSkew::BusSkew(std::size_t buses, std::size_t ticks_kept)
    : buses_(buses),
      ticks_(std::max<std::size_t>(1, ticks_kept), -1),
      times_(std::max<std::size_t>(1, ticks_kept) * buses) {}

void BusSkew::follow(std::int64_t tick) {
  if (tick < 0) return;
  const auto slot = static_cast<std::size_t>(tick % static_cast<std::int64_t>(ticks_.size()));
  if (ticks_[slot] == tick) return;          // followed already (observe() twice in a tick)
  if (ticks_[slot] >= 0) ++counts_.expired;  // `ticks_kept` ticks on, some bus has still not sent it
  ticks_[slot] = tick;
  std::fill_n(times_.begin() + static_cast<std::ptrdiff_t>(slot * buses_), buses_, hal::WireTime{});
}

void BusSkew::settle(std::size_t slot) {
  using State = hal::WireTime::State;
  std::size_t reporting = 0;
  bool pending = false;
  std::int64_t first = std::numeric_limits<std::int64_t>::max(), last = std::numeric_limits<std::int64_t>::min();
  for (std::size_t b = 0; b < buses_; ++b) {
    const hal::WireTime& w = times_[slot * buses_ + b];
    switch (w.state) {
      case State::not_reported: continue;
      case State::missed:  // not comparable, whatever the others say
        ++counts_.missed;
        ticks_[slot] = -1;
        return;
      case State::pending: pending = true; break;
      case State::sent:
        first = std::min(first, w.ns);
        last = std::max(last, w.ns);
        break;
    }
    ++reporting;
  }
  if (pending) return;
  if (reporting < 2) ++counts_.alone;
  else {
    skew_.record(last - first);
    ++counts_.measured;
  }
  ticks_[slot] = -1;
}

std::size_t BusSkew::pending() const {
  return static_cast<std::size_t>(std::count_if(ticks_.begin(), ticks_.end(), [](std::int64_t t) { return t >= 0; }));
}

std::string BusSkew::summary() const {
  if (counts_.measured == 0 && counts_.missed == 0 && counts_.expired == 0) {
    if (counts_.alone > 0) return "one bus, no skew";
    return "no tick reached every bus's wire";
  }
  return fmt::format(
      "p50 {} µs, p99 {} µs, max {} µs over {} ticks; {} not comparable (a bus sent a later tick instead), {} not "
      "sent by every bus within {} ticks",
      us(skew_.percentile(0.5)), us(skew_.percentile(0.99)), us(skew_.max()), counts_.measured, counts_.missed,
      counts_.expired, ticks_.size());
}

}  // namespace papilio::control
