#include "papilio/sim/sim_servo_bus.hpp"

#include <algorithm>

namespace papilio::sim {

namespace {
constexpr std::int64_t kPlantStepNs = 1000000;  // the plant's own 1 ms step
}

SimServoBus::SimServoBus(const hal::Clock& clock, const SimBusParams& params, const hal::DigitalOut* power_relay)
    : clock_(clock), params_(params), relay_(power_relay) {
  params_.channels = std::clamp(params_.channels, 1, hal::kMaxChannels);
  plants_.fill(ServoPlant(params_.plant, params_.start_us));
  targets_.fill(params_.start_us);
}

bool SimServoBus::powered() const { return enabled_ && !tripped_ && (relay_ == nullptr || relay_->asserted()); }

void SimServoBus::advance() {
  const std::int64_t now = clock_.now_ns();
  const bool power = powered();
  while (last_ns_ + kPlantStepNs <= now) {
    last_ns_ += kPlantStepNs;
    for (int c = 0; c < params_.channels; ++c) {
      auto& plant = plants_[static_cast<std::size_t>(c)];
      const double target =
          channel_dead_[static_cast<std::size_t>(c)] ? plant.position_us() : targets_[static_cast<std::size_t>(c)];
      plant.step(1e-3, target, power && !channel_dead_[static_cast<std::size_t>(c)]);
    }
  }
}

hal::Status SimServoBus::fail() {
  ++health_.timeouts;
  if (health_.consecutive_failures++ == 0) first_failure_ns_ = clock_.now_ns();
  health_.failing_for_ns = clock_.now_ns() - first_failure_ns_;
  // No frame has reached the board for that long: its watchdog switches the outputs off.
  if (params_.watchdog_s > 0.0 && static_cast<double>(health_.failing_for_ns) * 1e-9 >= params_.watchdog_s)
    tripped_ = true;
  return hal::Status::timeout;
}

hal::Status SimServoBus::open() {
  last_ns_ = clock_.now_ns();
  wire_.reset();
  open_ = true;
  return dead_ ? hal::Status::timeout : hal::Status::ok;
}

hal::Status SimServoBus::set_enabled(bool enabled) {
  if (!open_) return hal::Status::not_open;
  advance();
  if (dead_) return fail();
  enabled_ = enabled;
  return hal::Status::ok;
}

hal::Status SimServoBus::write(const hal::ServoFrame& frame) {
  if (!open_) return hal::Status::not_open;
  const std::int64_t started = hal::monotonic_ns();  // the "transaction" starts here, as a threaded bus's cycle
  advance();
  if (dead_) return fail();
  wire_.note(frame.tick, started);
  // A pulse of 0 means "no pulse" (an unused channel): the servo keeps its last target.
  for (int c = 0; c < std::min(frame.count, params_.channels); ++c)
    if (frame.pulse_us[static_cast<std::size_t>(c)] > 0.0)
      targets_[static_cast<std::size_t>(c)] = frame.pulse_us[static_cast<std::size_t>(c)];
  ++health_.frames_ok;
  if (tripped_) {
    // Back: like the threaded buses, it switches the outputs on again when the loop wants them, and
    // says so, since its servos went limp meanwhile.
    tripped_ = false;
    ++health_.outputs_lost;
  }
  health_.consecutive_failures = 0;
  health_.failing_for_ns = 0;
  return hal::Status::ok;
}

hal::Status SimServoBus::read(hal::ServoFeedback& fb) {
  if (!open_) return hal::Status::not_open;
  advance();
  if (dead_) return fail();
  fb.count = params_.channels;
  for (int c = 0; c < params_.channels; ++c) {
    const auto i = static_cast<std::size_t>(c);
    fb.pulse_us[i] = frozen_[i] ? frozen_at_[i] : plants_[i].position_us();
    fb.valid[i] = true;
  }
  fb.fault_bits = 0;
  fb.age_ns = 0;
  return hal::Status::ok;
}

void SimServoBus::freeze_feedback(int channel, bool frozen) {
  const auto i = static_cast<std::size_t>(channel);
  frozen_.at(i) = frozen;
  frozen_at_.at(i) = plants_.at(i).position_us();
}

hal::ServoCapabilities SimServoBus::capabilities() const {
  hal::ServoCapabilities c;
  c.channels = params_.channels;
  c.pulse_resolution_us = 0.25;
  c.max_update_hz = params_.max_update_hz;
  c.has_feedback = true;
  c.has_watchdog = false;
  return c;
}

}  // namespace papilio::sim
