#pragma once
// A fake libgpiod seam for tests: chips and named lines in memory, the requests papilio made, and
// edges a test injects. Each requested input has an eventfd, so the bank's reader polls it exactly
// as it polls a real line request.
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "papilio/hal/gpiod/seam.hpp"

namespace papilio::testing {

namespace gp = hal::gpiod;

struct FakeLineState {
  std::string name;
  bool high = false;   ///< the pin's physical level
  std::string holder;  ///< another consumer holding it ("" when free)
  bool requested = false;
  gp::LineRequest request;  ///< how papilio requested it
  std::deque<gp::RawEdge> pending;
  int fd = -1;
  int set_error = 0;  ///< make set() fail with this errno
  int writes = 0;
};

struct FakeChipState {
  gp::ChipInfo info;
  std::vector<FakeLineState> lines;
};

class FakeGpio {
 public:
  /// Adds a chip with named lines (an empty name is an unnamed line).
  FakeChipState& add_chip(const std::string& label, const std::vector<std::string>& names, int error = 0) {
    FakeChipState c;
    const int n = static_cast<int>(chips.size());
    c.info.path = "/dev/gpiochip" + std::to_string(n);
    c.info.name = "gpiochip" + std::to_string(n);
    c.info.label = error ? "" : label;
    c.info.lines = error ? 0 : static_cast<unsigned>(names.size());
    c.info.error = error;
    for (const auto& name : names) {
      c.lines.emplace_back();
      c.lines.back().name = name;
    }
    chips.push_back(std::move(c));
    return chips.back();
  }
  FakeLineState& line(int chip, unsigned offset) { return chips.at(static_cast<std::size_t>(chip)).lines.at(offset); }
  FakeLineState* find(const std::string& path, unsigned offset) {
    for (auto& c : chips)
      if (c.info.path == path && offset < c.lines.size()) return &c.lines[offset];
    return nullptr;
  }
  /// The outside world moves an input: the pin's level and, when papilio watches it, an edge.
  void drive(int chip, unsigned offset, bool high, std::int64_t t_ns) {
    FakeLineState& l = line(chip, offset);
    if (l.high == high) return;
    l.high = high;
    if (l.requested && l.request.edges) {
      l.pending.push_back({high, t_ns});
      const std::uint64_t one = 1;
      [[maybe_unused]] auto w = ::write(l.fd, &one, sizeof one);
    }
  }
  ~FakeGpio() {
    for (auto& c : chips)
      for (auto& l : c.lines)
        if (l.fd >= 0) close(l.fd);
  }

  std::vector<FakeChipState> chips;
};

class FakeLine final : public gp::Line {
 public:
  FakeLine(FakeGpio& gpio, FakeLineState& state) : gpio_(gpio), s_(state) {}
  ~FakeLine() override { s_.requested = false; }
  int get(bool& high) override {
    high = s_.high;
    return 0;
  }
  int set(bool high) override {
    if (s_.set_error) return -s_.set_error;
    s_.high = high;
    ++s_.writes;
    return 0;
  }
  int event_fd() const override { return s_.request.edges ? s_.fd : -1; }
  int read_edges(gp::RawEdge* out, int max) override {
    std::uint64_t v = 0;
    [[maybe_unused]] auto r = ::read(s_.fd, &v, sizeof v);
    int n = 0;
    while (n < max && !s_.pending.empty()) {
      out[n++] = s_.pending.front();
      s_.pending.pop_front();
    }
    return n;
  }

 private:
  [[maybe_unused]] FakeGpio& gpio_;
  FakeLineState& s_;
};

class FakeSeam final : public gp::Seam {
 public:
  explicit FakeSeam(FakeGpio& gpio) : gpio_(gpio) {}
  std::string version() const override { return "fake"; }
  std::vector<gp::ChipInfo> chips() override {
    std::vector<gp::ChipInfo> out;
    for (const auto& c : gpio_.chips) out.push_back(c.info);
    return out;
  }
  int find_line(const std::string& chip_path, const std::string& name) override {
    for (auto& c : gpio_.chips) {
      if (c.info.path != chip_path) continue;
      if (c.info.error) return -c.info.error;
      for (std::size_t i = 0; i < c.lines.size(); ++i)
        if (c.lines[i].name == name) return static_cast<int>(i);
    }
    return -ENOENT;
  }
  std::string consumer(const std::string& chip_path, unsigned offset) override {
    FakeLineState* l = gpio_.find(chip_path, offset);
    return l ? (l->requested ? l->request.consumer : l->holder) : "";
  }
  std::unique_ptr<gp::Line> request(const gp::LineRequest& r, int& error) override {
    FakeLineState* l = gpio_.find(r.chip_path, r.offset);
    if (!l) {
      error = ENOENT;
      return nullptr;
    }
    if (l->requested || !l->holder.empty()) {
      error = EBUSY;
      return nullptr;
    }
    l->requested = true;
    l->request = r;
    if (r.output) l->high = r.initial_high;
    if (l->fd < 0) l->fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    return std::make_unique<FakeLine>(gpio_, *l);
  }

 private:
  FakeGpio& gpio_;
};

}  // namespace papilio::testing
