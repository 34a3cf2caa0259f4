#include "papilio/app/tools/trace_csv.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <system_error>

namespace papilio::app {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n'))
    s.remove_suffix(1);
  return s;
}

std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return trim(s);
}

/// Parses a whole field as a decimal number; nullopt if it is not one.
std::optional<double> parse_number(std::string_view field) {
  if (!field.empty() && field.front() == '+') field.remove_prefix(1);
  if (field.empty()) return std::nullopt;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
  if (ec != std::errc() || end != field.data() + field.size()) return std::nullopt;
  return v;
}

}  // namespace

TraceCsvReader::TraceCsvReader(std::istream& in, std::string path, std::string tool)
    : in_(in), path_(std::move(path)), tool_(std::move(tool)) {
  bool have_header = false;
  while (std::getline(in_, line_)) {
    ++line_no_;
    if (!trim(line_).empty()) {
      have_header = true;
      break;
    }
  }
  if (!have_header) throw std::runtime_error(fmt::format("{}: trace '{}' is empty (no header row)", tool_, path_));
  header_line_ = line_no_;
  std::string_view header = line_;
  if (header.substr(0, 3) == "\xEF\xBB\xBF") header.remove_prefix(3);  // UTF-8 byte-order mark
  for (std::size_t pos = 0;;) {
    const std::size_t comma = header.find(',', pos);
    names_.emplace_back(unquote(header.substr(pos, comma == std::string_view::npos ? comma : comma - pos)));
    slot_of_field_.push_back(-1);
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  // A flock's trace: whose each row is, and its tick's time, are read from every row.
  if (has("butterfly")) {
    butterfly_slot_ = select("butterfly", TraceValues::text);
    t_slot_ = select("t_s");
  }
}

void TraceCsvReader::expect_butterfly(std::string name) {
  if (!flock())
    throw std::runtime_error(fmt::format("{}: trace '{}' is one butterfly's (it has no butterfly column), so there is "
                                         "no butterfly '{}' to pick. Fix: leave out --butterfly",
                                         tool_, path_, name));
  only_ = std::move(name);
}

std::string TraceCsvReader::flock_list() const {
  std::string list;
  for (std::size_t i = 0; i < order_.size(); ++i) {
    if (i == 3 && order_.size() > 5) {
      list += fmt::format(", ..., {}", order_.back());
      break;
    }
    list += fmt::format("{}{}", i ? ", " : "", order_[i]);
  }
  return fmt::format("{} ({} butterfl{})", list, order_.size(), order_.size() == 1 ? "y" : "ies");
}

void TraceCsvReader::check_flock_row() {
  const std::string_view name = text(butterfly_slot_);
  auto fail = [&](const std::string& what) {
    throw std::runtime_error(fmt::format("{}: {}:{}: {}. Fix: give one run's trace as papilio run --trace wrote it",
                                         tool_, path_, line_no_, what));
  };
  if (name.empty()) fail("no butterfly named in column 'butterfly'");
  const double t = t_slot_ >= 0 ? value(t_slot_) : 0.0;
  const auto known = std::find(order_.begin(), order_.end(), name);
  bool new_tick = false;
  int index = 0;
  if (!order_whole_) {
    // The first tick: the flock's order is what it gives, up to the first butterfly's next row.
    if (order_.empty() || known == order_.end()) {
      if (!order_.empty() && t != tick_t_)
        fail(fmt::format("t_s {} of butterfly '{}' differs from its tick's {} (line {}): a tick's rows share t_s", t,
                         name, tick_t_, tick_line_));
      // A first tick that never ends is no flock's (and would cost a search of it every row).
      if (order_.size() >= kMostButterflies)
        fail(fmt::format("the first tick has more than {} rows, each of another butterfly", kMostButterflies));
      new_tick = order_.empty();
      order_.emplace_back(name);
      index = static_cast<int>(order_.size()) - 1;
    } else if (known == order_.begin()) {
      order_whole_ = true;
      new_tick = true;
    } else {
      fail(fmt::format("butterfly '{}' has a second row in the first tick before '{}' has its next: a tick's rows "
                       "come in the flock's order, one each",
                       name, order_.front()));
    }
  } else {
    index = (butterfly_index_ + 1) % static_cast<int>(order_.size());
    if (name != order_[static_cast<std::size_t>(index)])
      fail(fmt::format("the row of butterfly '{}' where '{}' was due: a tick's rows come in the flock's order, {}",
                       name, order_[static_cast<std::size_t>(index)], flock_list()));
    new_tick = index == 0;
    if (!new_tick && t != tick_t_)
      fail(fmt::format("t_s {} of butterfly '{}' differs from its tick's {} (line {}): a tick's rows share t_s", t,
                       name, tick_t_, tick_line_));
  }
  if (new_tick) {
    if (rows_seen_ > 0 && t_slot_ >= 0 && !(t > tick_t_))
      fail(fmt::format("t_s {} does not rise past the tick before's {}", t, tick_t_));
    tick_t_ = t;
    tick_line_ = line_no_;
  }
  butterfly_index_ = index;
  ++rows_seen_;
  // A joint the butterfly lacks is empty in all of its rows; one it has, in none.
  const auto b = static_cast<std::size_t>(index);
  if (given_.size() <= b) {
    given_.resize(b + 1);
    given_line_.resize(b + 1, 0);
  }
  auto& given = given_[b];
  if (given.empty()) given_line_[b] = line_no_;
  given.resize(selected_.size(), 0);
  for (std::size_t slot = 0; slot < selected_.size(); ++slot) {
    if (selected_[slot].values != TraceValues::finite_or_absent) continue;
    const char now = std::isnan(values_[slot]) ? 2 : 1;
    if (given[slot] == 0) given[slot] = now;
    if (given[slot] != now)
      fail(fmt::format("column '{}' of butterfly '{}' is {} here but {} on its first row (line {}): a butterfly "
                       "gives a joint's value in every row or, lacking the joint, in none",
                       selected_[slot].name, name, now == 2 ? "empty" : "given", now == 2 ? "given" : "empty",
                       given_line_[b]));
  }
}

bool TraceCsvReader::has(std::string_view name) const {
  for (const auto& n : names_)
    if (n == name) return true;
  return false;
}

void TraceCsvReader::require(const std::vector<std::string>& names) const {
  std::string list;
  std::size_t missing = 0;
  for (const auto& n : names) {
    if (has(n)) continue;
    list += fmt::format("{}'{}'", list.empty() ? "" : ", ", n);
    ++missing;
  }
  if (missing == 0) return;
  throw std::runtime_error(fmt::format("{}: trace '{}' lacks the column{} {} (header on line {}). Fix: give a trace "
                                       "written by papilio run --trace",
                                       tool_, path_, missing == 1 ? "" : "s", list, header_line_));
}

int TraceCsvReader::select(std::string_view name, TraceValues values) {
  for (std::size_t f = 0; f < names_.size(); ++f) {
    if (names_[f] != name) continue;
    if (slot_of_field_[f] >= 0) return slot_of_field_[f];  // selected already
    const int slot = static_cast<int>(selected_.size());
    selected_.push_back({std::string(name), static_cast<int>(f), values});
    slot_of_field_[f] = slot;
    last_field_ = std::max(last_field_, static_cast<int>(f));
    values_.push_back(0.0);
    texts_.emplace_back();
    return slot;
  }
  return -1;
}

bool TraceCsvReader::next() {
  while (std::getline(in_, line_)) {
    ++line_no_;
    const std::string_view row = line_;
    if (trim(row).empty()) continue;
    int got = 0;
    int field = 0;
    for (std::size_t pos = 0;; ++field) {
      const std::size_t comma = row.find(',', pos);
      if (field < static_cast<int>(slot_of_field_.size()) && slot_of_field_[field] >= 0) {
        const int slot = slot_of_field_[field];
        const Selected& col = selected_[static_cast<std::size_t>(slot)];
        const std::string_view text = unquote(row.substr(pos, comma == std::string_view::npos ? comma : comma - pos));
        texts_[static_cast<std::size_t>(slot)] = text;
        double v = std::numeric_limits<double>::quiet_NaN();
        // An empty field: "no feedback", or in a flock's trace a joint the butterfly lacks.
        const bool may_be_empty = col.values == TraceValues::finite_or_empty ||
                                  (col.values == TraceValues::finite_or_absent && butterfly_slot_ >= 0);
        if (col.values != TraceValues::text && !(may_be_empty && text.empty())) {
          const auto num = parse_number(text);
          const bool ok =
              num && (std::isfinite(*num) || (col.values == TraceValues::finite_or_nan && std::isnan(*num)));
          if (!ok) {
            throw std::runtime_error(fmt::format("{}: {}:{}: {} '{}' in column '{}'. Fix: give the trace as papilio "
                                                 "run --trace wrote it",
                                                 tool_, path_, line_no_, num ? "non-finite value" : "malformed number",
                                                 text, col.name));
          }
          v = *num;
        }
        values_[static_cast<std::size_t>(slot)] = v;
        ++got;
      }
      if (comma == std::string_view::npos || field >= last_field_) break;
      pos = comma + 1;
    }
    if (got < static_cast<int>(selected_.size())) {
      for (const auto& col : selected_) {
        if (col.field > field) {
          throw std::runtime_error(fmt::format("{}: {}:{}: row has {} fields, no value for column '{}'. Fix: give "
                                               "the whole trace (a cut-off last row is one to delete)",
                                               tool_, path_, line_no_, field + 1, col.name));
        }
      }
    }
    if (flock()) {
      check_flock_row();
      if (!only_.empty() && butterfly() == only_) ++only_rows_;
      else if (only_rows_of_it_) continue;
    }
    ++rows_;
    return true;
  }
  if (in_.bad()) throw std::runtime_error(fmt::format("{}: error reading trace '{}'", tool_, path_));
  if (!only_.empty() && only_rows_ == 0)
    throw std::runtime_error(fmt::format("{}: trace '{}' has no butterfly '{}': its flock is {}. Fix: name one of "
                                         "them (--butterfly)",
                                         tool_, path_, only_, order_.empty() ? std::string("empty") : flock_list()));
  return false;
}

}  // namespace papilio::app
