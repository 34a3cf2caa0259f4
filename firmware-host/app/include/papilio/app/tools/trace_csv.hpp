#pragma once
// Reading a trace CSV (docs/contracts.md, "Trace CSV") by column name, one row at a time: the one
// reader behind `papilio plot` and `papilio motion`. Every number read is checked: a malformed or a
// non-finite value is refused with the file, the line and the column, unless its column admits NaN
// (a target: "no target now") or an empty field (a joint's feedback on a bus without any).
//
// A flock's trace (a `butterfly` column: one row per butterfly a tick, docs/contracts.md) is read
// the same way, row by row; the reader also checks that a tick's rows come in the flock's order
// and share t_s, says whose each row is (butterfly()), and can return one butterfly's rows only
// (only_butterfly()).
#include <cstddef>
#include <istream>
#include <string>
#include <string_view>
#include <vector>

namespace papilio::app {

/// What a selected column may hold.
enum class TraceValues {
  finite,           ///< finite numbers only
  finite_or_nan,    ///< finite numbers or NaN
  finite_or_empty,  ///< finite numbers, or an empty field (read as NaN)
  text,             ///< any text (the state); value() is NaN, text() has it
  /// finite numbers; in a flock's trace a butterfly that lacks the joint leaves it empty (NaN) in
  /// every one of its rows: a butterfly gives the column in all of its rows or in none
  finite_or_absent,
};

/// A trace read row by row. Only the selected columns are parsed (a row is read up to the last of
/// them), so a long trace costs what the caller keeps of it.
class TraceCsvReader {
 public:
  /// The most butterflies a flock's trace may have: far more than one host flies (docs/flock.md).
  static constexpr std::size_t kMostButterflies = 4096;

  /// Reads the header: the first non-blank line, a UTF-8 byte-order mark dropped. `path` names the
  /// trace in messages, which start with `tool` ("plot", "motion"). Throws std::runtime_error when
  /// there is no header.
  TraceCsvReader(std::istream& in, std::string path, std::string tool);

  /// The header's column names, in order.
  const std::vector<std::string>& names() const { return names_; }
  /// Whether the header has a column called `name`.
  bool has(std::string_view name) const;
  /// Throws std::runtime_error naming every one of `names` the header lacks (and the fix).
  void require(const std::vector<std::string>& names) const;
  /// Selects column `name` (its first occurrence) to be read from every row; returns its slot for
  /// value() and text(), or -1 when the header has no such column.
  int select(std::string_view name, TraceValues values = TraceValues::finite);

  /// Reads the next non-blank row (of the butterfly only_butterfly() names, if any). False at the
  /// end of the trace; throws std::runtime_error naming the file, line and column for a malformed,
  /// non-finite or missing value, a flock's row out of its order, or a read error.
  bool next();
  /// The number in `slot` of the row just read (NaN for a text column or an admitted empty field).
  double value(int slot) const { return values_[static_cast<std::size_t>(slot)]; }
  /// The text in `slot` of the row just read, trimmed and unquoted.
  std::string_view text(int slot) const { return texts_[static_cast<std::size_t>(slot)]; }

  /// Whether the trace is a flock's: its header has a `butterfly` column.
  bool flock() const { return butterfly_slot_ >= 0; }
  /// The butterfly of the row just read; empty in a one-butterfly trace.
  std::string_view butterfly() const { return flock() ? text(butterfly_slot_) : std::string_view(); }
  /// Its place in butterflies() (0 in a one-butterfly trace).
  int butterfly_index() const { return butterfly_index_; }
  /// The flock's butterflies in their order, as its first tick gives them: whole once a row of the
  /// second tick is read, or the trace's end. Empty in a one-butterfly trace.
  const std::vector<std::string>& butterflies() const { return order_; }
  /// From now on next() returns only the rows of butterfly `name` (every row is still read and
  /// checked). Throws std::runtime_error at once when the trace is not a flock's; next() throws at
  /// the end of the trace, naming the flock, when no row was that butterfly's.
  void only_butterfly(std::string name) {
    expect_butterfly(std::move(name));
    only_rows_of_it_ = true;
  }
  /// Checks, as only_butterfly() does, that the trace has butterfly `name`, but next() returns
  /// every butterfly's rows.
  void expect_butterfly(std::string name);

  /// Data rows returned so far.
  long rows() const { return rows_; }
  /// The line of the row just read (1 is the first line of the file).
  long line() const { return line_no_; }
  const std::string& path() const { return path_; }

 private:
  struct Selected {
    std::string name;
    int field = 0;
    TraceValues values = TraceValues::finite;
  };

  std::istream& in_;
  std::string path_, tool_;
  std::vector<std::string> names_;
  std::vector<int> slot_of_field_;  ///< field index -> slot, or -1
  std::vector<Selected> selected_;
  int last_field_ = -1;  ///< the last field any slot reads
  std::string line_;
  long line_no_ = 0;
  long header_line_ = 0;
  long rows_ = 0;
  std::vector<double> values_;
  std::vector<std::string_view> texts_;  ///< into line_

  /// Checks a flock's row just parsed (its butterfly, its place in the tick, t_s, the absent
  /// joints) and sets butterfly_index_.
  void check_flock_row();
  /// "b01, b02, ..., b24 (24)": the flock in messages.
  std::string flock_list() const;

  int butterfly_slot_ = -1, t_slot_ = -1;
  std::vector<std::string> order_;
  bool order_whole_ = false;  ///< the first tick has ended
  int butterfly_index_ = 0;
  double tick_t_ = 0.0;           ///< t_s of the tick being read
  long tick_line_ = 0;            ///< the line of its first row
  long rows_seen_ = 0;            ///< a flock's rows checked, every butterfly's
  std::string only_;              ///< expect_butterfly(); empty: none
  bool only_rows_of_it_ = false;  ///< only_butterfly(): next() skips the others' rows
  long only_rows_ = 0;            ///< rows of it seen
  /// Per butterfly, per slot: 0 not yet seen, 1 given, 2 absent (finite_or_absent columns only).
  std::vector<std::vector<char>> given_;
  std::vector<long> given_line_;  ///< per butterfly: its first row's line
};

}  // namespace papilio::app
