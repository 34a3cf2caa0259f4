#pragma once
// The panel's side of the loop's thread (docs/panel.md, "How it reaches the loop"): a tick observer
// that publishes the loop's status to the server ten times a second, and takes the newest
// controls the clients asked for. Gains go to the loop (ControlLoop::set_joint_gain, bounded
// there); speed, tempo, cues and the e-stop are handed on, as a show snapshot, to the run's
// ShowDriver, which applies them exactly as it applies a console's. Wait-free, no allocation.
#include <cstdint>

#include "papilio/control/loop.hpp"
#include "papilio/panel/panel_server.hpp"
#include "papilio/show/show_receiver.hpp"

namespace papilio::panel {

class PanelLink final : public control::TickObserver {
 public:
  PanelLink(PanelServer& server, control::ControlLoop& loop);

  void on_tick(const control::TickSample& sample) override;
  /// For ShowDriver, on the loop's thread after on_tick: the panel's newest speed, tempo, cues and
  /// e-stop when they changed since the last take; else false.
  bool take(show::ShowSnapshot& out);
  /// Controls taken so far, and gains the loop had to hold inside their bounds.
  long taken() const { return taken_; }
  long gains_held() const { return gains_held_; }

 private:
  PanelStatus status(const control::TickSample& s) const;

  PanelServer& server_;
  control::ControlLoop& loop_;
  std::int64_t every_ticks_;
  PanelControls controls_{};
  std::uint32_t gain_seen_ = 0;
  std::int64_t lateness_p99_ns_ = 0, work_p99_ns_ = 0;  // refreshed once a second
  bool fresh_ = false;
  long taken_ = 0, gains_held_ = 0;
};

}  // namespace papilio::panel
