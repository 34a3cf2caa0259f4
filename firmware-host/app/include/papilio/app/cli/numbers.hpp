#pragma once
// The checks every number on papilio's command line passes before it is used: finite (CLI11's own
// range checks let "nan" through, as every comparison with NaN is false), inside its range, and
// a whole number where one is asked for (a negative --seed wrapped to 18446744073709551611). A
// refusal says what came, what is allowed and the fix, in the words of a config error.
#include <CLI/CLI.hpp>

#include <limits>
#include <string>

namespace papilio::app {

/// A finite number from `lo` to `hi` (inclusive), `unit` for the message ("s", "µs", "").
CLI::Validator finite_number(double lo, double hi, const std::string& unit = "");
/// A finite number above 0 (up to `hi`).
CLI::Validator positive_number(double hi = std::numeric_limits<double>::max(), const std::string& unit = "");
/// A finite number, 0 or more (up to `hi`).
CLI::Validator nonnegative_number(double hi = std::numeric_limits<double>::max(), const std::string& unit = "");
/// A whole number from `lo` to `hi`, written in decimal digits (no sign for lo >= 0).
CLI::Validator whole_number(long long lo, long long hi);
/// A path that is not empty (`--trace ""` was ignored, and the run wrote no trace).
CLI::Validator nonempty_path();

}  // namespace papilio::app
