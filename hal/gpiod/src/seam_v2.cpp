// The seam over libgpiod v2 (Debian 13, current Raspberry Pi OS): a few library calls per method, no
// logic (seam.hpp). Built where pkg-config finds libgpiod >= 2, and against papilio::gpiod2 (a
// fetched v2 development package, scripts/fetch-libgpiod2.sh) so CI tests it on Debian 12 too,
// against gpio-sim in the hardware lab (tests/hwlab/gpiod).
#include <gpiod.h>

#include <cerrno>
#include <memory>
#include <string>

#include "papilio/hal/gpiod/seam.hpp"

namespace papilio::hal::gpiod {
namespace {

template <typename T, void (*Free)(T*)>
struct Freer {
  void operator()(T* p) const { Free(p); }
};
using ChipPtr = std::unique_ptr<gpiod_chip, Freer<gpiod_chip, gpiod_chip_close>>;
using ChipInfoPtr = std::unique_ptr<gpiod_chip_info, Freer<gpiod_chip_info, gpiod_chip_info_free>>;
using LineInfoPtr = std::unique_ptr<gpiod_line_info, Freer<gpiod_line_info, gpiod_line_info_free>>;
using SettingsPtr = std::unique_ptr<gpiod_line_settings, Freer<gpiod_line_settings, gpiod_line_settings_free>>;
using LineConfigPtr = std::unique_ptr<gpiod_line_config, Freer<gpiod_line_config, gpiod_line_config_free>>;
using RequestConfigPtr = std::unique_ptr<gpiod_request_config, Freer<gpiod_request_config, gpiod_request_config_free>>;
using RequestPtr = std::unique_ptr<gpiod_line_request, Freer<gpiod_line_request, gpiod_line_request_release>>;
using BufferPtr =
    std::unique_ptr<gpiod_edge_event_buffer, Freer<gpiod_edge_event_buffer, gpiod_edge_event_buffer_free>>;

gpiod_line_bias bias_of(Bias b) {
  switch (b) {
    case Bias::disabled: return GPIOD_LINE_BIAS_DISABLED;
    case Bias::pull_up: return GPIOD_LINE_BIAS_PULL_UP;
    case Bias::pull_down: return GPIOD_LINE_BIAS_PULL_DOWN;
    case Bias::as_is: break;
  }
  return GPIOD_LINE_BIAS_AS_IS;
}

class LineV2 final : public Line {
 public:
  LineV2(RequestPtr request, unsigned offset, bool edges)
      : request_(std::move(request)), offset_(offset), edges_(edges), buffer_(gpiod_edge_event_buffer_new(16)) {}

  int get(bool& high) override {
    const gpiod_line_value v = gpiod_line_request_get_value(request_.get(), offset_);
    if (v == GPIOD_LINE_VALUE_ERROR) return -errno;
    high = v == GPIOD_LINE_VALUE_ACTIVE;
    return 0;
  }
  int set(bool high) override {
    return gpiod_line_request_set_value(request_.get(), offset_,
                                        high ? GPIOD_LINE_VALUE_ACTIVE : GPIOD_LINE_VALUE_INACTIVE) == 0
               ? 0
               : -errno;
  }
  int event_fd() const override { return edges_ ? gpiod_line_request_get_fd(request_.get()) : -1; }
  int read_edges(RawEdge* out, int max) override {
    if (!buffer_) return -ENOMEM;
    const int n = gpiod_line_request_read_edge_events(request_.get(), buffer_.get(),
                                                      static_cast<std::size_t>(max < 16 ? max : 16));
    if (n < 0) return -errno;
    for (int i = 0; i < n; ++i) {
      gpiod_edge_event* e = gpiod_edge_event_buffer_get_event(buffer_.get(), static_cast<unsigned long>(i));
      out[i].high = gpiod_edge_event_get_event_type(e) == GPIOD_EDGE_EVENT_RISING_EDGE;
      out[i].timestamp_ns = static_cast<std::int64_t>(gpiod_edge_event_get_timestamp_ns(e));
    }
    return n;
  }

 private:
  RequestPtr request_;
  unsigned offset_;
  bool edges_;
  BufferPtr buffer_;
};

class SeamV2 final : public Seam {
 public:
  std::string version() const override { return std::string("libgpiod ") + gpiod_api_version() + " (v2 API)"; }

  std::vector<ChipInfo> chips() override {
    std::vector<ChipInfo> out;
    for (const std::string& path : gpiochip_paths()) {
      ChipInfo info;
      info.path = path;
      info.name = path.substr(path.rfind('/') + 1);
      ChipPtr chip(gpiod_chip_open(path.c_str()));
      ChipInfoPtr ci(chip ? gpiod_chip_get_info(chip.get()) : nullptr);
      if (!ci) {
        info.error = errno;
      } else {
        info.name = gpiod_chip_info_get_name(ci.get());
        info.label = gpiod_chip_info_get_label(ci.get());
        info.lines = static_cast<unsigned>(gpiod_chip_info_get_num_lines(ci.get()));
      }
      out.push_back(info);
    }
    return out;
  }

  int find_line(const std::string& chip_path, const std::string& name) override {
    ChipPtr chip(gpiod_chip_open(chip_path.c_str()));
    if (!chip) return -errno;
    const int offset = gpiod_chip_get_line_offset_from_name(chip.get(), name.c_str());
    return offset >= 0 ? offset : -(errno ? errno : ENOENT);
  }

  std::string consumer(const std::string& chip_path, unsigned offset) override {
    ChipPtr chip(gpiod_chip_open(chip_path.c_str()));
    LineInfoPtr info(chip ? gpiod_chip_get_line_info(chip.get(), offset) : nullptr);
    const char* c = info ? gpiod_line_info_get_consumer(info.get()) : nullptr;
    return c ? c : "";
  }

  std::unique_ptr<Line> request(const LineRequest& r, int& error) override {
    ChipPtr chip(gpiod_chip_open(r.chip_path.c_str()));
    SettingsPtr settings(gpiod_line_settings_new());
    LineConfigPtr line_cfg(gpiod_line_config_new());
    RequestConfigPtr req_cfg(gpiod_request_config_new());
    if (!chip || !settings || !line_cfg || !req_cfg) {
      error = errno;
      return nullptr;
    }
    if (r.output) {
      gpiod_line_settings_set_direction(settings.get(), GPIOD_LINE_DIRECTION_OUTPUT);
      gpiod_line_settings_set_output_value(settings.get(),
                                           r.initial_high ? GPIOD_LINE_VALUE_ACTIVE : GPIOD_LINE_VALUE_INACTIVE);
    } else {
      gpiod_line_settings_set_direction(settings.get(), GPIOD_LINE_DIRECTION_INPUT);
      gpiod_line_settings_set_bias(settings.get(), bias_of(r.bias));
      if (r.edges) {
        gpiod_line_settings_set_edge_detection(settings.get(), GPIOD_LINE_EDGE_BOTH);
        gpiod_line_settings_set_event_clock(settings.get(), GPIOD_LINE_CLOCK_MONOTONIC);
      }
    }
    const unsigned offset = r.offset;
    if (gpiod_line_config_add_line_settings(line_cfg.get(), &offset, 1, settings.get()) != 0) {
      error = errno;
      return nullptr;
    }
    gpiod_request_config_set_consumer(req_cfg.get(), r.consumer.c_str());
    RequestPtr request(gpiod_chip_request_lines(chip.get(), req_cfg.get(), line_cfg.get()));
    if (!request) {
      error = errno;
      return nullptr;
    }
    return std::make_unique<LineV2>(std::move(request), offset, !r.output && r.edges);
  }
};

std::unique_ptr<Seam> make_v2() { return std::make_unique<SeamV2>(); }
[[maybe_unused]] const bool registered = register_libgpiod(&make_v2, "v2");

}  // namespace
}  // namespace papilio::hal::gpiod
