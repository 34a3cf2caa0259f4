// The seam over libgpiod v1.6 (Debian 12, Raspberry Pi OS bookworm): a few library calls per
// method, no logic (seam.hpp). Tested against gpio-sim in the hardware lab (tests/hwlab/gpiod).
#include <gpiod.h>

#include <cerrno>
#include <memory>
#include <string>

#include "papilio/hal/gpiod/seam.hpp"

namespace papilio::hal::gpiod {
namespace {

struct ChipCloser {
  void operator()(gpiod_chip* c) const { gpiod_chip_close(c); }
};
using ChipPtr = std::unique_ptr<gpiod_chip, ChipCloser>;

int bias_flags(Bias b) {
  switch (b) {
    case Bias::disabled: return GPIOD_LINE_REQUEST_FLAG_BIAS_DISABLE;
    case Bias::pull_up: return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP;
    case Bias::pull_down: return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN;
    case Bias::as_is: break;
  }
  return 0;
}

class LineV1 final : public Line {
 public:
  LineV1(ChipPtr chip, gpiod_line* line, bool edges) : chip_(std::move(chip)), line_(line), edges_(edges) {}
  ~LineV1() override { gpiod_line_release(line_); }

  int get(bool& high) override {
    const int v = gpiod_line_get_value(line_);
    if (v < 0) return -errno;
    high = v != 0;
    return 0;
  }
  int set(bool high) override { return gpiod_line_set_value(line_, high ? 1 : 0) == 0 ? 0 : -errno; }
  int event_fd() const override { return edges_ ? gpiod_line_event_get_fd(line_) : -1; }
  int read_edges(RawEdge* out, int max) override {
    gpiod_line_event events[16];
    const int n = gpiod_line_event_read_multiple(line_, events, static_cast<unsigned>(max < 16 ? max : 16));
    if (n < 0) return -errno;
    for (int i = 0; i < n; ++i) {
      out[i].high = events[i].event_type == GPIOD_LINE_EVENT_RISING_EDGE;
      out[i].timestamp_ns = static_cast<std::int64_t>(events[i].ts.tv_sec) * 1000000000LL + events[i].ts.tv_nsec;
    }
    return n;
  }

 private:
  ChipPtr chip_;  // a v1 line lives inside its open chip
  gpiod_line* line_;
  bool edges_;
};

class SeamV1 final : public Seam {
 public:
  std::string version() const override { return std::string("libgpiod ") + gpiod_version_string() + " (v1 API)"; }

  std::vector<ChipInfo> chips() override {
    std::vector<ChipInfo> out;
    for (const std::string& path : gpiochip_paths()) {
      ChipInfo info;
      info.path = path;
      info.name = path.substr(path.rfind('/') + 1);
      ChipPtr chip(gpiod_chip_open(path.c_str()));
      if (!chip) {
        info.error = errno;
      } else {
        info.name = gpiod_chip_name(chip.get());
        info.label = gpiod_chip_label(chip.get());
        info.lines = gpiod_chip_num_lines(chip.get());
      }
      out.push_back(info);
    }
    return out;
  }

  int find_line(const std::string& chip_path, const std::string& name) override {
    ChipPtr chip(gpiod_chip_open(chip_path.c_str()));
    if (!chip) return -errno;
    gpiod_line* line = gpiod_chip_find_line(chip.get(), name.c_str());
    if (!line) return -(errno ? errno : ENOENT);
    return static_cast<int>(gpiod_line_offset(line));
  }

  std::string consumer(const std::string& chip_path, unsigned offset) override {
    ChipPtr chip(gpiod_chip_open(chip_path.c_str()));
    if (!chip) return {};
    gpiod_line* line = gpiod_chip_get_line(chip.get(), offset);
    const char* c = line ? gpiod_line_consumer(line) : nullptr;
    return c ? c : "";
  }

  std::unique_ptr<Line> request(const LineRequest& r, int& error) override {
    ChipPtr chip(gpiod_chip_open(r.chip_path.c_str()));
    if (!chip) {
      error = errno;
      return nullptr;
    }
    gpiod_line* line = gpiod_chip_get_line(chip.get(), r.offset);
    if (!line) {
      error = errno;
      return nullptr;
    }
    gpiod_line_request_config cfg{};
    cfg.consumer = r.consumer.c_str();
    cfg.request_type = r.output  ? GPIOD_LINE_REQUEST_DIRECTION_OUTPUT
                       : r.edges ? GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES
                                 : GPIOD_LINE_REQUEST_DIRECTION_INPUT;
    cfg.flags = r.output ? 0 : bias_flags(r.bias);
    if (gpiod_line_request(line, &cfg, r.initial_high ? 1 : 0) != 0) {
      error = errno;
      return nullptr;
    }
    return std::make_unique<LineV1>(std::move(chip), line, !r.output && r.edges);
  }
};

std::unique_ptr<Seam> make_v1() { return std::make_unique<SeamV1>(); }
[[maybe_unused]] const bool registered = register_libgpiod(&make_v1, "v1");

}  // namespace
}  // namespace papilio::hal::gpiod
