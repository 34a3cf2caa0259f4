#include "papilio/app/run/show_network.hpp"

#include <systemd/sd-id128.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "papilio/show/direct_personality.hpp"

namespace papilio::app {

DirectJoints::DirectJoints(show::ShowReceiver& receiver, const std::vector<control::JointSpec>& joints)
    : receiver_(receiver), deg_(joints.size(), 0.0) {
  for (const control::JointSpec& j : joints) {
    min_deg_.push_back(j.min_deg);
    max_deg_.push_back(j.max_deg);
  }
}

bool DirectJoints::poll(std::span<double> deg, control::SourcedFrame& frame) {
  bool fresh = false;
  if (receiver_.take_direct(state_)) {
    superseded_ += state_.replaced - replaced_;  // frames replaced while they waited for a sync
    replaced_ = state_.replaced;
    if (state_.serial != serial_) {
      superseded_ += state_.serial - serial_ - 1;  // frames the mailbox replaced before this tick
      serial_ = state_.serial;
      fresh = true;
      have_frame_ = true;
      for (std::size_t j = 0; j < deg_.size(); ++j)
        deg_[j] = j < static_cast<std::size_t>(state_.levels.joints)
                      ? show::direct_degrees(state_.levels.value[j], min_deg_[j], max_deg_[j])
                      : 0.5 * (min_deg_[j] + max_deg_[j]);
    }
  }
  // Lost with on_loss = "rest", or never driven: nothing to follow, the loop ramps them home (a
  // frame that came with the loss is not followed either).
  if (!have_frame_ || (!state_.held && state_.on_loss == show::OnLoss::rest)) {
    if (fresh) ++superseded_;
    return false;
  }
  if (fresh) {
    ++frames_;
    frame.sequence = state_.sequence;
    frame.arrival_ns = std::llround(state_.arrival_s * 1e9);
  }
  std::copy(deg_.begin(), deg_.end(), deg.begin());
  return true;
}

void DirectJoints::finish() {
  if (!receiver_.take_direct(state_)) return;
  superseded_ += (state_.serial - serial_) + (state_.replaced - replaced_);
  serial_ = state_.serial;
  replaced_ = state_.replaced;
}

void DirectJoints::on_tick(const control::TickSample& sample) {
  const bool applied = sample.sourced.sequence >= 0;
  if (applied) to_write_.record(sample.write_ns - sample.sourced.arrival_ns);
  if (!lock_) return;
  // The loop calls its observers after the tick and before it moves its deadline on: the shift
  // moves the next one.
  if (applied) clock_->shift(lock_->on_frame(sample.sourced.arrival_ns, sample.write_ns));
  else lock_->on_no_frame();
}

hal::Clock& DirectJoints::phase_locked(hal::Clock& base, double period_s) {
  if (base.is_virtual()) return base;
  clock_.emplace(base);
  lock_.emplace(std::llround(period_s * 1e9));
  return *clock_;
}

Conductor::Conductor(show::SacnSender& sender, const std::vector<control::JointSpec>& joints, int butterflies)
    : sender_(sender) {
  joints_of_.resize(static_cast<std::size_t>(std::clamp(butterflies, 1, show::ConductorFrame::kMaxButterflies)));
  for (std::size_t j = 0; j < joints.size(); ++j) {
    min_deg_.push_back(joints[j].min_deg);
    max_deg_.push_back(joints[j].max_deg);
    const auto b = static_cast<std::size_t>(joints[j].butterfly);
    if (b < joints_of_.size() && joints_of_[b].size() < static_cast<std::size_t>(show::kMaxDirectJoints))
      joints_of_[b].push_back(j);
  }
  // A flock's butterflies on consecutive universes, each with as many slots as the one with the
  // most joints (a butterfly with fewer leaves its last slots at zero, which no node of it reads).
  frame_.butterflies = static_cast<int>(joints_of_.size());
  for (const auto& own : joints_of_) frame_.joints = std::max(frame_.joints, static_cast<int>(own.size()));
}

void Conductor::on_tick(const control::TickSample& sample) {
  for (std::size_t b = 0; b < joints_of_.size(); ++b)
    for (std::size_t k = 0; k < joints_of_[b].size(); ++k) {
      const std::size_t j = joints_of_[b][k];
      frame_.value[b][k] = show::direct_value(sample.cmd_deg[j], min_deg_[j], max_deg_[j]);
    }
  frame_.sequence = static_cast<std::uint8_t>(sample.tick & 0xff);
  sender_.publish(frame_);
}

show::e131::Cid conductor_cid(const show::SacnOutSettings& s) {
  if (s.has_cid) return s.cid;
  // papilio's application id: with the machine's id it gives the board's own CID, the same at every
  // start (E1.31 section 5.6: a CID stays with the component), and no file to keep.
  // Its bytes as an aggregate: SD_ID128_MAKE is a C compound literal, which clang refuses in C++.
  constexpr sd_id128_t kApp = {
      {0x6e, 0x2a, 0x41, 0x9c, 0x0d, 0x57, 0x4b, 0x3e, 0x9f, 0x11, 0x8c, 0x52, 0xe4, 0x70, 0xa3, 0x1d}};
  sd_id128_t id{};
  if (const int r = sd_id128_get_machine_app_specific(kApp, &id); r < 0)
    throw std::runtime_error(
        std::string("[sacn_out] this machine has no id to derive the CID from (/etc/machine-id: ") + std::strerror(-r) +
        "). Fix: set cid = \"...\" in [sacn_out], e.g. the output of uuidgen");
  show::e131::Cid cid{};
  std::memcpy(cid.data(), id.bytes, cid.size());
  return cid;
}

}  // namespace papilio::app
