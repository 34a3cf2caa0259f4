#pragma once
// A Modbus servo bus as the config describes it: the transport (TCP or RTU), the drivers on it
// (one slave/unit id each), and each driver's register-map profile. Plain data, shared by the
// backend (ModbusServoBus), the emulator in sim/, `papilio check` and the tests.
//
// Addresses are 0-based protocol (PDU) addresses, as they travel on the wire: holding register 0
// is what many manuals call 40001, and mbpoll reaches it with `-0 -r 0`.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/hal/bus_backend.hpp"

namespace papilio::hal::modbus {

enum class Transport { tcp, rtu };

/// How a channel target (and its measured position) is encoded in a register.
enum class TargetUnit {
  pulse_us,      ///< unsigned, the pulse width in µs; `no_pulse_value` (0) means no pulse
  tenth_degree,  ///< signed (two's complement), 0.1° from the centre; `no_pulse_value` (0x8000) means no pulse
};

/// Where the board's "outputs on" switch lives.
enum class EnableKind { none, holding_register, coil };

/// A board's register map. `generic_profile()` is the one papilio's emulator serves; a real board's
/// profile is the generic one with the fields its manual differs in (docs/modbus.md).
struct Profile {
  std::string name = "generic";
  int max_channels = 32;  ///< channels the board has
  // Holding registers (read/write).
  int target_register = 0;  ///< the first channel's target; channel c is at target_register + c
  TargetUnit target_unit = TargetUnit::pulse_us;
  double center_us = 1500.0;             ///< 0.1° units: the pulse that is 0°
  double us_per_degree = 1000.0 / 90.0;  ///< 0.1° units: the slope
  std::uint16_t no_pulse_value = 0;      ///< written for a channel without a target
  EnableKind enable = EnableKind::holding_register;
  int enable_address = 64;  ///< a holding register or a coil, per `enable`
  std::uint16_t enable_on = 1;
  std::uint16_t enable_off = 0;
  int watchdog_register = 65;  ///< communication watchdog in ms (0 = off); -1: the board has none
  // Input registers (read-only), all optional (-1: none).
  int fault_register = 0;      ///< fault bits, 0 is healthy
  int heartbeat_register = 1;  ///< counts up while the board's firmware runs
  int position_register = 2;   ///< the first channel's measured position, in the target unit
  // The fault bits (docs/modbus.md, "Fault bits"): each is counted and logged when it comes up.
  std::uint16_t watchdog_fault_bit = 0x0001;  ///< the watchdog tripped: re-armed, the outputs restored
  std::uint16_t travel_fault_bit = 0x0002;    ///< a target outside the servo's travel: a controlled stop
  std::uint16_t stop_fault_bits = 0x0000;     ///< more bits that mean harm on this board: a controlled stop
  double pulse_resolution_us = 1.0;           ///< the smallest step the board's outputs resolve

  bool has_position() const { return position_register >= 0; }
  bool has_watchdog() const { return watchdog_register >= 0; }
  /// Any input register to read each frame.
  bool reads_feedback() const { return position_register >= 0 || fault_register >= 0 || heartbeat_register >= 0; }
};

/// The generic servo board of docs/modbus.md (and of `papilio emulate modbus`).
Profile generic_profile();
/// A built-in profile by name; nullopt when there is none of that name.
std::optional<Profile> builtin_profile(std::string_view name);
/// The built-in profiles' names, for messages.
std::vector<std::string> builtin_profile_names();

/// One servo board on the bus.
struct Driver {
  int unit_id = 1;    ///< the slave address (RTU 1..247; TCP unit identifier 0..255)
  int channels = 16;  ///< channels used, from 0; the bus's channels are its drivers' in config order
  Profile profile = generic_profile();
};

struct TcpSettings {
  std::string host = "127.0.0.1";
  int port = 502;
  double link_mbps = 10.0;  ///< the board's Ethernet rate, for the rate estimate (most boards: 10 or 100)
};

enum class Rs485Mode { automatic, on, off };  ///< automatic: ask the UART, warn when it cannot
enum class RtsMode { none, up, down };        ///< software RTS direction control (modbus_rtu_set_rts)

struct RtuSettings {
  std::string device;
  int baud = 115200;
  char parity = 'E';  ///< 'N', 'E' or 'O'; the Modbus serial spec's default is even
  int data_bits = 8;
  int stop_bits = 1;
  Rs485Mode rs485 = Rs485Mode::automatic;
  RtsMode rts = RtsMode::none;
  int rts_delay_us = -1;  ///< -1: libmodbus's default (one character time)
  /// Bits on the wire per character: start + data + parity + stop.
  int bits_per_char() const { return 1 + data_bits + (parity == 'N' ? 0 : 1) + stop_bits; }
};

struct BusConfig final : BusBackendConfig {
  std::string name;  ///< the [[bus]] name, for logs
  Transport transport = Transport::tcp;
  TcpSettings tcp;
  RtuSettings rtu;
  std::vector<Driver> drivers;
  double response_timeout_s = 0.05;  ///< a request without a reply this long is a timeout
  double byte_timeout_s = 0.01;      ///< silence inside a reply this long ends it
  /// After a timeout: wait until the line has been quiet this long, then flush, so a late reply is
  /// never taken for the next request's. 0: the response timeout.
  double settle_s = 0.0;
  int retries = 1;                   ///< extra tries of a failed request within a frame
  double watchdog_s = 0.25;          ///< armed on each board at open (0: leave the board's watchdog off)
  double reconnect_min_s = 0.05;     ///< back-off after a lost link: doubles from here ...
  double reconnect_max_s = 2.0;      ///< ... up to here
  int reconnect_after_timeouts = 5;  ///< TCP: renew a link that timed out this often in a row (0: never)
  double turnaround_s = 0.001;       ///< the board's time to answer a request (rate estimate)
  double max_update_hz = 0.0;        ///< a cap from config; 0: the computed rate
  double heartbeat_timeout_s = 0.1;  ///< a heartbeat that stands still this long marks feedback stale

  int total_channels() const;
  double settle() const { return settle_s > 0.0 ? settle_s : response_timeout_s; }

  // BusBackendConfig
  int channel_count() const override { return total_channels(); }
  /// wire_budget()'s rate.
  double frame_rate_bound_hz() const override;
  /// wire_budget()'s request and response bytes.
  int frame_bytes() const override;
  /// The link and watchdog, each unit with its channels and profile, and how the rate follows.
  std::vector<std::string> describe() const override;
};

/// What one frame costs on the wire, and the update rate that follows.
struct WireBudget {
  int requests_per_frame = 0;
  int request_bytes = 0;   ///< Modbus ADU bytes papilio sends per frame
  int response_bytes = 0;  ///< ... and receives
  double seconds_per_frame = 0.0;
  double computed_hz = 0.0;    ///< from line rate, frame sizes, gaps and turnaround
  double max_update_hz = 0.0;  ///< computed_hz, or the config's cap when lower
  std::string explain;         ///< one line for `papilio check`
};

/// Request and response ADU sizes of the frame's requests, and the sustainable rate. RTU: each
/// character takes bits_per_char() bit times; each request and each response is followed by a
/// 3.5-character silence (a fixed 1.75 ms above 19200 baud); the board needs turnaround_s to answer.
/// TCP: MBAP header + PDU per message, plus TCP/IP/Ethernet overhead per segment at link_mbps,
/// and the turnaround.
WireBudget wire_budget(const BusConfig& config);

/// "modbus-tcp 10.0.0.5:502" or "modbus-rtu /dev/ttyAMA0 115200 8E1".
std::string describe(const BusConfig& config);

/// The 3.5-character inter-frame silence of Modbus RTU at `baud`, in seconds (Modbus over Serial
/// Line V1.02, 2.5.1.1: 1.75 ms fixed above 19200 baud).
double rtu_frame_gap_s(const RtuSettings& rtu);

/// The contiguous input-register span that covers a profile's feedback registers for `channels`
/// channels: first address and count (count 0 when it reads none).
struct Span {
  int first = 0;
  int count = 0;
};
Span feedback_span(const Profile& profile, int channels);
/// The holding-register span of the targets.
Span target_span(const Profile& profile, int channels);

/// Pulse width → register value, per the profile's unit (pulse <= 0: no pulse).
std::uint16_t encode_target(const Profile& profile, double pulse_us);
/// Register value → pulse width; false when the value means "no reading".
bool decode_position(const Profile& profile, std::uint16_t value, double& pulse_us);

/// What one board's feedback reply says: the input registers of feedback_span(profile, channels)
/// that libmodbus returned, decoded.
struct FeedbackReading {
  std::optional<std::uint16_t> faults;          ///< the fault register, when the profile has one
  std::optional<std::uint16_t> heartbeat;       ///< the heartbeat register, when the profile has one
  std::array<double, kMaxChannels> pulse_us{};  ///< each channel's position (decode_position) where valid
  std::array<bool, kMaxChannels> valid{};       ///< false: no position register, or "no pulse"
};
/// Decodes a feedback reply. False (and `out` empty) when `registers` is not the span's size, or
/// `channels` not 1 .. kMaxChannels.
bool decode_feedback(const Profile& profile, int channels, std::span<const std::uint16_t> registers,
                     FeedbackReading& out);

}  // namespace papilio::hal::modbus
