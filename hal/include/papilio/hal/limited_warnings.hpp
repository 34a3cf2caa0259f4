#pragma once
// A bus's warnings, at most one line per kind every two seconds: a dead board at 100 frames a
// second must not fill the journal, and the first warning of a kind still goes out at once. The
// next line that gets out says how many like it were held back. Thread-safe (the bus thread and
// open() both warn); the clock is passed in, so it is tested without waiting.
#include <array>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>

namespace papilio::hal {

template <typename Kind>  // an enum class whose last enumerator is `count`
class LimitedWarnings {
 public:
  static constexpr std::int64_t kEveryNs = 2000000000LL;

  /// The line to log for `message`, of `kind`, at `now_ns`: `message`, followed by "(N more like
  /// it in the last S s)" when N were held back since the last; nothing while the limit holds.
  std::optional<std::string> admit(Kind kind, std::int64_t now_ns, const std::string& message) {
    std::lock_guard<std::mutex> lock(mutex_);
    Limit& l = limits_[static_cast<std::size_t>(kind)];
    if (l.last_ns != 0 && now_ns - l.last_ns < kEveryNs) {
      ++l.held_back;
      return std::nullopt;
    }
    std::string line = message;
    if (l.held_back > 0) {
      char tail[64];
      std::snprintf(tail, sizeof tail, " (%llu more like it in the last %.0f s)",
                    static_cast<unsigned long long>(l.held_back), static_cast<double>(now_ns - l.last_ns) * 1e-9);
      line += tail;
    }
    l.last_ns = now_ns;
    l.held_back = 0;
    return line;
  }

 private:
  struct Limit {
    std::int64_t last_ns = 0;
    std::uint64_t held_back = 0;
  };
  std::mutex mutex_;
  std::array<Limit, static_cast<std::size_t>(Kind::count)> limits_{};
};

}  // namespace papilio::hal
