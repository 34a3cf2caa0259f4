#include "papilio/panel/panel_link.hpp"

#include <algorithm>
#include <cmath>

#include "papilio/hal/clock.hpp"

namespace papilio::panel {

PanelLink::PanelLink(PanelServer& server, control::ControlLoop& loop)
    : server_(server),
      loop_(loop),
      // Ten times a second: the page's bus counters and safety state need no more.
      every_ticks_(std::max<std::int64_t>(1, std::llround(0.1 / loop.params().period_s))) {}

PanelStatus PanelLink::status(const control::TickSample& s) const {
  PanelStatus out;
  out.tick = s.tick;
  out.loop_s = s.t_s;
  out.state = s.state;
  out.reason = loop_.supervisor().reason();
  out.estops = s.estops;
  out.refused_resets = s.refused_resets;
  out.power = s.power;
  out.overruns = loop_.overruns();
  out.guard_clips = loop_.guard_clips();
  out.lateness_p99_ns = lateness_p99_ns_;
  out.lateness_max_ns = loop_.lateness().max();
  out.work_p99_ns = work_p99_ns_;
  const auto& buses = loop_.sculpture().buses;
  out.buses = static_cast<int>(buses.size());
  for (std::size_t b = 0; b < buses.size() && b < out.bus.size(); ++b) out.bus[b] = buses[b]->health();
  const auto& joints = loop_.sculpture().joints;
  out.joints = static_cast<int>(std::min<std::size_t>(joints.size(), out.gain.size()));
  for (std::size_t j = 0; j < static_cast<std::size_t>(out.joints); ++j) out.gain[j] = joints[j].gain;
  return out;
}

void PanelLink::on_tick(const control::TickSample& sample) {
  // The percentiles walk their histograms' 50,000 bins: once a second, not with every status.
  if (sample.tick % (10 * every_ticks_) == 0) {
    lateness_p99_ns_ = loop_.lateness().percentile(0.99);
    work_p99_ns_ = loop_.work().percentile(0.99);
  }
  if (sample.tick % every_ticks_ == 0) server_.publish_status(status(sample));
  if (!server_.take_controls(controls_)) return;
  ++taken_;
  fresh_ = true;
  if (controls_.gain_serial != gain_seen_) {
    gain_seen_ = controls_.gain_serial;
    for (std::size_t j = 0; j < static_cast<std::size_t>(controls_.joints) && j < controls_.gain.size(); ++j)
      if (!loop_.set_joint_gain(j, controls_.gain[j])) ++gains_held_;
  }
}

bool PanelLink::take(show::ShowSnapshot& out) {
  if (!fresh_) return false;
  fresh_ = false;
  out = show::ShowSnapshot{};
  out.state = controls_.show;
  out.accepted_ns = hal::monotonic_ns();
  return true;
}

}  // namespace papilio::panel
