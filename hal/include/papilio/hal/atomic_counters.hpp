#pragma once
// A servo bus's counters by kind, kept as atomics: the bus thread counts (relaxed increments), and
// any thread reads them, health() with relaxed loads, stats() with one plain load each. Named by
// the fields of the bus's plain stats struct, so the struct is filled in one call rather than a
// line per counter.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace papilio::hal {

/// The std::uint64_t fields `Fields...` of `Stats`, as atomics.
template <class Stats, std::uint64_t Stats::*... Fields>
class AtomicCounters {
 public:
  /// `n` more of `Field` (the bus thread).
  template <std::uint64_t Stats::*Field>
  void add(std::uint64_t n = 1) {
    constexpr std::size_t i = index<Field>();
    counts_[i].fetch_add(n, std::memory_order_relaxed);
  }

  /// `Field` so far, a relaxed load (health(): wait-free).
  template <std::uint64_t Stats::*Field>
  std::uint64_t relaxed() const {
    constexpr std::size_t i = index<Field>();
    return counts_[i].load(std::memory_order_relaxed);
  }

  /// Copies every counter into its field of `stats`, one load each.
  void copy_to(Stats& stats) const {
    std::size_t i = 0;
    ((stats.*Fields = counts_[i++].load()), ...);
  }

 private:
  template <std::uint64_t Stats::*Field>
  static constexpr std::size_t index() {
    std::size_t i = 0, found = sizeof...(Fields);
    ((found = (found == sizeof...(Fields) && Field == Fields) ? i : found, ++i), ...);
    static_assert(((Field == Fields) || ...), "not one of the counters");
    return found;
  }

  std::array<std::atomic<std::uint64_t>, sizeof...(Fields)> counts_{};
};

}  // namespace papilio::hal
