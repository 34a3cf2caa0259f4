#pragma once
// Reads a papilio trace CSV by column name (tests only).
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

namespace papilio::testing {

/// The trace as columns by name.
struct Trace {
  std::vector<std::string> names;
  std::vector<std::vector<std::string>> rows;
  int col(const std::string& n) const {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == n) return static_cast<int>(i);
    ADD_FAILURE() << "no column " << n;
    return 0;
  }
  std::string str(std::size_t row, const std::string& n) const { return rows[row][static_cast<std::size_t>(col(n))]; }
  double num(std::size_t row, const std::string& n) const { return std::stod(str(row, n)); }
};

inline Trace load_trace(const std::filesystem::path& p) {
  Trace t;
  std::istringstream in(read_file(p));
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cell;
    std::stringstream ss(l);
    while (std::getline(ss, cell, ',')) out.push_back(cell);
    if (!l.empty() && l.back() == ',') out.emplace_back();
    return out;
  };
  std::getline(in, line);
  t.names = split(line);
  while (std::getline(in, line)) t.rows.push_back(split(line));
  return t;
}

inline const std::vector<std::string> kJoints{"thorax_pitch",    "left_fore_flap", "right_fore_flap", "left_hind_flap",
                                              "right_hind_flap", "left_feather",   "right_feather",   "left_sweep",
                                              "right_sweep",     "abdomen"};

}  // namespace papilio::testing
