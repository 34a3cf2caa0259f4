#pragma once
// A Pololu Maestro in software: bytes in, bytes out, no I/O and no clock of its own. It answers the
// native USB vendor control requests (control()) and the serial command port's compact and Pololu
// protocol (serial()), per hal/maestro/protocol.hpp; step(dt) moves time on. Behind each channel:
// the Maestro's own speed and acceleration limiting of its output pulse (what Get Position
// reports), and a ServoPlant that follows the pulse while it is sent. The serial timeout
// (PARAMETER_SERIAL_TIMEOUT) raises the serial-timeout error and sends every channel home when no
// valid command came for that long; any error sends the channels home (User's Guide 4.e), and home
// is "off" (no pulses), the factory default (3.b). The USB emulator in tests/hwlab/usb and the
// serial emulator (`papilio emulate maestro`) put this model behind real transports.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "papilio/hal/maestro/protocol.hpp"
#include "papilio/sim/servo_plant.hpp"

namespace papilio::sim {

struct MaestroDeviceOptions {
  /// The channel range, quarter-µs; targets outside are clamped (0 still means off). The factory
  /// range is 992..2000 µs (3.b); a sculpture widens it in the Maestro Control Center.
  std::uint16_t min_qus = 2000;
  std::uint16_t max_qus = 10000;
  int device_number = hal::maestro::kDefaultDeviceNumber;  ///< Pololu protocol
  std::uint16_t serial_timeout_units = 0;                  ///< 10 ms units; 0 = off
  ServoPlantParams plant{};
  double start_us = 1500.0;  ///< where every horn sits at power-up
};

/// What the device saw, for tests and the emulators' stats lines.
struct MaestroDeviceStats {
  std::uint64_t control_requests = 0, stalls = 0;
  std::uint64_t serial_commands = 0, protocol_errors = 0;
  std::uint64_t set_target = 0, set_multiple_targets = 0, set_speed = 0, set_acceleration = 0;
  std::uint64_t get_position = 0, get_errors = 0, get_variables = 0, get_servo_settings = 0, clear_errors = 0;
  std::uint64_t set_parameter = 0, serial_timeouts = 0;
};

/// The outcome of one control transfer.
struct ControlResult {
  bool stall = false;  ///< the device refused it (unknown request, bad index)
  std::array<std::uint8_t, 256> data{};
  std::size_t length = 0;  ///< IN: bytes to return (never more than wLength)
};

class MaestroDevice {
 public:
  explicit MaestroDevice(hal::maestro::Model model, const MaestroDeviceOptions& options = {});

  /// One control transfer: the setup packet, and for OUT requests the data stage.
  ControlResult control(const hal::maestro::ControlSetup& setup, std::span<const std::uint8_t> out_data = {});
  /// Bytes received on the command port; the replies are appended to `reply`.
  void serial(std::span<const std::uint8_t> in, std::vector<std::uint8_t>& reply);
  /// Advances time by `dt` seconds: output ramps, servo plants, the serial timeout.
  void step(double dt);
  /// Sets error bits as the firmware does on a fault (fault injection); the servos go home.
  void raise_errors(std::uint16_t bits) { raise(bits); }

  hal::maestro::Model model() const { return model_; }
  int channels() const { return channels_; }
  /// The error register (not cleared by reading it here).
  std::uint16_t errors() const { return errors_; }
  std::uint16_t target(int channel) const { return ch(channel).target; }
  /// The pulse sent now, quarter-µs (0: none).
  std::uint16_t position(int channel) const;
  std::uint16_t speed(int channel) const { return ch(channel).speed; }
  std::uint8_t acceleration(int channel) const { return ch(channel).acceleration; }
  /// Where the servo horn is, µs, and whether it gets pulses.
  double horn_us(int channel) const { return ch(channel).plant.position_us(); }
  bool pulsing(int channel) const { return ch(channel).target != 0 && ch(channel).position > 0.0; }
  std::uint16_t serial_timeout_units() const { return timeout_units_; }
  const MaestroDeviceStats& stats() const { return stats_; }

 private:
  struct Channel {
    std::uint16_t target = 0;
    double position = 0.0;  // quarter-µs; 0 while off
    double velocity = 0.0;  // quarter-µs per second
    std::uint16_t speed = 0;
    std::uint8_t acceleration = 0;
    ServoPlant plant = ServoPlant();
  };
  const Channel& ch(int c) const { return channels_state_.at(static_cast<std::size_t>(c)); }
  Channel& ch(int c) { return channels_state_.at(static_cast<std::size_t>(c)); }

  void set_target(int channel, std::uint16_t target);
  void go_home();
  void raise(std::uint16_t error_bits);
  void valid_command() { since_command_s_ = 0.0; }
  std::size_t data_bytes(std::uint8_t cmd) const;  // a command's data bytes; ~0 for an unknown command
  void execute(std::vector<std::uint8_t>& reply);
  void put_variables(ControlResult& r) const;

  hal::maestro::Model model_;
  int channels_;
  MaestroDeviceOptions opt_;
  std::array<Channel, 24> channels_state_{};
  std::uint16_t errors_ = 0;
  std::uint16_t timeout_units_ = 0;
  double since_command_s_ = 0.0;
  std::array<std::uint8_t, 128> parameters_{};  // the parameter bytes papilio reads and writes

  // The serial parser: the command being assembled (compact form; a Pololu packet is rewritten).
  std::array<std::uint8_t, 260> packet_{};  // the longest: 0x9F with a 7-bit count
  std::size_t packet_len_ = 0;
  int pololu_stage_ = 0;  // 0: none, 1: 0xAA seen (want device), 2: device seen (want command)
  bool for_us_ = true;    // a Pololu packet addressed to another device is parsed but ignored
  MaestroDeviceStats stats_;
};

}  // namespace papilio::sim
