#pragma once
// The simulated sculpture's servo bus: a ServoPlant per channel, stepped in lockstep with the
// loop's clock, powered only while enabled and while the power relay is closed.
#include <array>

#include "papilio/hal/bus_backend.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/digital_io.hpp"
#include "papilio/hal/servo_bus.hpp"
#include "papilio/hal/wire_log.hpp"
#include "papilio/sim/servo_plant.hpp"

namespace papilio::sim {

/// A [[bus]] of type "sim": the simulated board's channels, its servos and its frame rate.
struct SimBusParams final : hal::BusBackendConfig {
  int channels = 16;
  ServoPlantParams plant{};
  double max_update_hz = 333.0;  ///< a digital hobby servo's frame rate
  double start_us = 1500.0;      ///< where every horn sits at power-up
  double watchdog_s = 0.0;       ///< a board watchdog: dead this long, the outputs go off (0: none)

  // hal::BusBackendConfig
  int channel_count() const override { return channels; }
  double frame_rate_bound_hz() const override { return max_update_hz; }
};

/// Registers the [[bus]] type "sim", whose keys (channels and the servo plant) are read in
/// sim_backend.cpp.
void register_backend(hal::BusBackendRegistry& registry);

class SimServoBus final : public hal::ServoBus {
 public:
  /// `power_relay` may be null (always powered while enabled).
  SimServoBus(const hal::Clock& clock, const SimBusParams& params, const hal::DigitalOut* power_relay);

  hal::Status open() override;
  void close() override { open_ = false; }
  hal::Status set_enabled(bool enabled) override;
  hal::Status write(const hal::ServoFrame& frame) override;
  hal::Status read(hal::ServoFeedback& feedback) override;
  hal::ServoCapabilities capabilities() const override;
  hal::BusHealth health() const override { return health_; }
  std::string name() const override { return "sim"; }
  /// Its frames reach the "wire" inside write(), on the caller's thread: noted then, on
  /// hal::monotonic_ns()'s timeline like every bus's (also in lockstep, whose clock is virtual).
  hal::WireTime wire_time(std::int64_t tick) const override { return wire_.lookup(tick); }

  // Fault injection, for tests and `papilio run --sim-event`.
  /// Every call times out, as a bus with its cable pulled.
  void set_dead(bool dead) { dead_ = dead; }
  /// The channel's feedback stops changing while its servo still moves.
  void freeze_feedback(int channel, bool frozen);
  /// The channel's servo ignores its targets from now on.
  void set_channel_dead(int channel, bool dead) { channel_dead_.at(static_cast<std::size_t>(channel)) = dead; }

  /// Whether the servos have power now.
  bool powered() const;
  const ServoPlant& plant(int channel) const { return plants_.at(static_cast<std::size_t>(channel)); }
  /// The pulse last written to a channel.
  double target_us(int channel) const { return targets_.at(static_cast<std::size_t>(channel)); }

 private:
  void advance();
  hal::Status fail();

  const hal::Clock& clock_;
  SimBusParams params_;
  const hal::DigitalOut* relay_;
  std::array<ServoPlant, hal::kMaxChannels> plants_;
  std::array<double, hal::kMaxChannels> targets_{};
  std::array<double, hal::kMaxChannels> frozen_at_{};
  std::array<bool, hal::kMaxChannels> frozen_{};
  std::array<bool, hal::kMaxChannels> channel_dead_{};
  std::int64_t last_ns_ = 0;
  std::int64_t first_failure_ns_ = 0;
  bool open_ = false;
  bool enabled_ = false;
  bool dead_ = false;
  bool tripped_ = false;  ///< the watchdog switched the outputs off while the bus was dead
  hal::BusHealth health_{};
  hal::WireLog wire_;
};

}  // namespace papilio::sim
