#pragma once
// A servo bus: one device (or one link with several devices) that takes a frame of channel
// targets per tick. Modelled on ros2_control's hardware_interface: a small lifecycle (open,
// enable, write/read, disable, close) with each call returning a Status.
#include <array>
#include <cstdint>
#include <string>

#include "papilio/hal/status.hpp"

namespace papilio::hal {

/// The most channels any bus carries; frames are fixed-size so a tick never allocates.
inline constexpr int kMaxChannels = 32;

/// One tick's targets: a pulse width per channel, in microseconds.
struct ServoFrame {
  int count = 0;  ///< channels used, from 0
  std::array<double, kMaxChannels> pulse_us{};
  /// The loop's tick this frame belongs to, counting up; -1 for none (the bench, tests). A bus notes
  /// when the frame of a tick reached the wire (ServoBus::wire_time()), for the skew between buses.
  std::int64_t tick = -1;
};

/// Whether, and when, the frame of one tick reached a bus's wire (ServoBus::wire_time()).
struct WireTime {
  enum class State : std::uint8_t {
    not_reported,  ///< this bus keeps no wire times: leave it out of any comparison
    pending,       ///< not on the wire yet: the bus has sent no frame of this tick or a later one
    sent,          ///< on the wire at `ns`
    missed,        ///< never will be: the bus sent a later tick's frame instead (this one was replaced by
                   ///< a newer frame, or lost to a failure), or the tick is older than the bus remembers
  };
  State state = State::not_reported;
  /// When `sent`: hal::monotonic_ns() just before the bus began the device transaction that carried
  /// the frame (see ThreadedServoBus, "WIRE TIMES", for why the start).
  std::int64_t ns = 0;
};

/// The latest feedback a device reported.
struct ServoFeedback {
  int count = 0;
  std::array<double, kMaxChannels> pulse_us{};  ///< measured position, as a pulse width
  std::array<bool, kMaxChannels> valid{};       ///< false where the device gave no reading
  std::uint32_t fault_bits = 0;                 ///< device-specific; 0 is healthy
  std::int64_t age_ns = 0;                      ///< how old the newest reading is
};

/// What a device can do, for the loop and `papilio check`.
struct ServoCapabilities {
  int channels = 0;
  double pulse_resolution_us = 1.0;  ///< smallest step the device resolves
  double max_update_hz = 50.0;       ///< highest rate at which a new frame is useful
  bool has_feedback = false;
  bool has_watchdog = false;  ///< the device fails safe by itself when frames stop
  double watchdog_s = 0.0;    ///< ... this long after the last frame that got through (0: not known)
};

/// Fault counters by kind, and how long the bus has been failing. The frame counters say how many
/// of the frames the loop handed over reached the device: `frames_ok` of `frames_written`, and
/// `dropped_frames` of them were replaced by a newer one before they were sent.
struct BusHealth {
  std::uint64_t frames_ok = 0;       ///< frames delivered: the device took them
  std::uint64_t frames_written = 0;  ///< frames the loop handed over (write()); 0 where a bus does not count them
  std::uint64_t timeouts = 0;
  std::uint64_t io_errors = 0;
  std::uint64_t protocol_errors = 0;
  std::uint64_t reconnects = 0;
  std::uint64_t dropped_frames = 0;  ///< frames replaced in the mailbox before they were sent
  /// Times the device's outputs went off behind the loop's back (its watchdog tripped, or it was
  /// reopened after a reconnect, which opens with them off): where its servos are is then unknown,
  /// and the loop homes that bus's joints again before they rejoin the flight.
  std::uint64_t outputs_lost = 0;
  std::uint64_t stop_faults = 0;  ///< faults the device reported that mean harm: the loop stops (stop_cause())
  std::uint32_t consecutive_failures = 0;
  std::int64_t failing_for_ns = 0;  ///< 0 while healthy
};

class ServoBus {
 public:
  virtual ~ServoBus() = default;

  /// Connects to the device and checks it answers. Called before the loop, never in the tick.
  virtual Status open() = 0;
  /// Disconnects. Safe to call twice.
  virtual void close() = 0;
  /// Switches output power or torque on or off (where the device can; otherwise a no-op).
  virtual Status set_enabled(bool enabled) = 0;
  /// Hands over one frame of targets. Never blocks on the wire: a slow bus keeps the newest frame.
  virtual Status write(const ServoFrame& frame) = 0;
  /// Copies out the latest feedback. `unsupported` when the device has none.
  virtual Status read(ServoFeedback& feedback) = 0;
  /// What the device can do.
  virtual ServoCapabilities capabilities() const = 0;
  /// Fault counters so far.
  virtual BusHealth health() const = 0;
  /// A name for logs ("sim", "modbus-tcp 10.0.0.5:502", ...).
  virtual std::string name() const = 0;
  /// Why open() failed, in words with the fix; empty when it did not, or the bus has no words for it.
  virtual std::string open_error() const { return {}; }
  /// Once health().stop_faults is above 0: the first such fault in words, naming the device, what
  /// it reported and the fix. Not in the tick (it formats text). Empty while there is none.
  virtual std::string stop_cause() const { return {}; }
  /// On the loop's thread, wait-free and allocation-free (once a tick): whether and when the frame
  /// of `tick` (ServoFrame::tick) reached the wire. A bus remembers its last WireLog::kKept sent
  /// ticks. By default `not_reported` (a bus that keeps no wire times).
  virtual WireTime wire_time(std::int64_t tick) const {
    (void)tick;
    return {};
  }
  /// Before the loop: a bus that counts its frames warns (rate-limited) when, over `window_s`, it
  /// delivers less than `warn_fraction` of the frames the loop handed it. By default nothing.
  virtual void watch_rate(double warn_fraction, double window_s) {
    (void)warn_fraction;
    (void)window_s;
  }
};

}  // namespace papilio::hal
