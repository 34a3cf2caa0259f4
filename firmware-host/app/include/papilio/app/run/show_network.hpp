#pragma once
// The joints over the show network in `papilio run` (docs/show-control.md, "Conductor and nodes"):
// a node's joints follow the direct personality's frames (DirectJoints, the loop's JointSource), and
// a conductor publishes its joints' commands as sACN (Conductor, a tick observer feeding the
// sender's thread). Both wait-free on the loop's thread: one mailbox take, or one publish, a tick.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "papilio/control/histogram.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/show/phase_lock.hpp"
#include "papilio/show/sacn_sender.hpp"
#include "papilio/show/show_receiver.hpp"

namespace papilio::app {

/// A node: its joints follow the direct frames the show receiver takes. While a source holds the
/// universe they follow its newest frame; once it is lost, on_loss = "hold" keeps them at its last
/// frame and "rest" sends them home (the loop's rest ramp); before any frame, they rest at home.
/// In real time the node's ticks also lock their phase to the frames' arrival (show::PhaseLock).
class DirectJoints final : public control::JointSource, public control::TickObserver {
 public:
  DirectJoints(show::ShowReceiver& receiver, const std::vector<control::JointSpec>& joints);

  bool poll(std::span<double> deg, control::SourcedFrame& frame) override;
  /// After each tick: the frame's time from its arrival to the buses' write, and the phase lock's
  /// nudge to the next deadline.
  void on_tick(const control::TickSample& sample) override;
  /// The clock the node's loop ticks on: `base`, its deadlines moved by the phase lock, which
  /// lives as long as this. A virtual clock (lockstep) is returned as it is: its ticks have no phase
  /// against frames that come in real time.
  hal::Clock& phase_locked(hal::Clock& base, double period_s);
  /// The phase lock, while the loop ticks on phase_locked()'s clock.
  const show::PhaseLock* phase_lock() const { return lock_ ? &*lock_ : nullptr; }
  /// After the loop and the receiver stopped: the frames that came after the joints' last poll
  /// (the stop, the park) count as not followed.
  void finish();

  /// Frames the joints followed, and frames they did not: replaced by a newer one before a tick
  /// took them (or while the joints were not flying: homing, the stop), or lost with their source.
  std::uint64_t frames() const { return frames_; }
  std::uint64_t superseded() const { return superseded_; }
  /// From a frame's arrival on the receiver's thread to the buses' write of the tick that took it.
  const control::LatencyHistogram& to_write() const { return to_write_; }

 private:
  show::ShowReceiver& receiver_;
  std::vector<double> min_deg_, max_deg_;
  std::vector<double> deg_;  // the newest frame's angles
  show::DirectState state_{};
  bool have_frame_ = false;
  std::uint32_t serial_ = 0, replaced_ = 0;
  std::uint64_t frames_ = 0, superseded_ = 0;
  control::LatencyHistogram to_write_;
  std::optional<show::PhaseLockedClock> clock_;
  std::optional<show::PhaseLock> lock_;
};

/// A conductor: after each tick, the joints' commands (after the limiter and the guard) go to the
/// sACN sender as butterfly 0's direct frame, its sequence the tick's number mod 256.
class Conductor final : public control::TickObserver {
 public:
  /// Publishes every butterfly's joints (JointSpec::butterfly; `butterflies` of them), each on its
  /// own universe, in its config order.
  Conductor(show::SacnSender& sender, const std::vector<control::JointSpec>& joints, int butterflies = 1);
  void on_tick(const control::TickSample& sample) override;

 private:
  show::SacnSender& sender_;
  std::vector<double> min_deg_, max_deg_;
  /// Per butterfly, its joints' indices among all the sculpture's (at most kMaxDirectJoints each).
  std::vector<std::vector<std::size_t>> joints_of_;
  show::ConductorFrame frame_{};
};

/// The conductor's CID: [sacn_out] cid, or one derived from this machine's id for papilio
/// (sd_id128_get_machine_app_specific), the same on every run of this board. Throws
/// std::runtime_error with a fix when the machine has no id.
show::e131::Cid conductor_cid(const show::SacnOutSettings& s);

}  // namespace papilio::app
