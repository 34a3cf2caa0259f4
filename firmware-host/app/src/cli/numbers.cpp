#include "papilio/app/cli/numbers.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <system_error>

namespace papilio::app {

namespace {

std::string show(double v, const std::string& unit) {
  return unit.empty() ? fmt::format("{:g}", v) : fmt::format("{:g} {}", v, unit);
}

// The text as a number, the whole of it; nullopt when it is not one.
std::optional<double> parse_double(const std::string& text) {
  double v = 0.0;
  const char* begin = text.data() + (!text.empty() && text[0] == '+' ? 1 : 0);  // from_chars takes no '+'
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(begin, end, v);
  if (ptr != end) return std::nullopt;
  if (ec == std::errc::result_out_of_range) return std::numeric_limits<double>::infinity();  // 1e999
  if (ec != std::errc()) return std::nullopt;
  return v;
}

CLI::Validator number_check(double lo, double hi, bool open_lo, const std::string& unit, const std::string& what) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        const auto v = parse_double(text);
        if (!v) return fmt::format("'{}' is not a number. Fix: write {}", text.substr(0, 40), what);
        if (!std::isfinite(*v)) return fmt::format("'{}' is not a finite number. Fix: write {}", text, what);
        if (*v < lo || *v > hi || (open_lo && *v <= lo))
          return fmt::format("{} is out of range. Fix: write {}", show(*v, unit), what);
        return {};
      },
      what);
}

}  // namespace

CLI::Validator finite_number(double lo, double hi, const std::string& unit) {
  return number_check(lo, hi, false, unit, fmt::format("a number from {} to {}", show(lo, ""), show(hi, unit)));
}

CLI::Validator positive_number(double hi, const std::string& unit) {
  const bool bounded = hi < std::numeric_limits<double>::max();
  return number_check(0.0, hi, true, unit,
                      bounded ? fmt::format("a number above 0, up to {}", show(hi, unit))
                              : std::string(unit.empty() ? "a number above 0" : "a number above 0 " + unit));
}

CLI::Validator nonnegative_number(double hi, const std::string& unit) {
  const bool bounded = hi < std::numeric_limits<double>::max();
  return number_check(0.0, hi, false, unit,
                      bounded ? fmt::format("a number from 0 to {}", show(hi, unit)) : std::string("0 or more"));
}

CLI::Validator whole_number(long long lo, long long hi) {
  const std::string what = fmt::format("a whole number from {} to {}", lo, hi);
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        long long v = 0;
        const char* end = text.data() + text.size();
        const auto [ptr, ec] = std::from_chars(text.data(), end, v);
        if (ec == std::errc::result_out_of_range) return fmt::format("{} is out of range. Fix: write {}", text, what);
        if (ec != std::errc() || ptr != end)
          return fmt::format("'{}' is not a whole number. Fix: write {}", text.substr(0, 40), what);
        if (v < lo || v > hi) return fmt::format("{} is out of range. Fix: write {}", v, what);
        return {};
      },
      what);
}

CLI::Validator nonempty_path() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        return text.empty() ? "an empty path names no file. Fix: name one, e.g. flight.csv" : std::string();
      },
      "PATH");
}

}  // namespace papilio::app
