#pragma once
// A Maestro bus as the config describes it ([[bus]] type "maestro-usb" or "maestro-serial",
// docs/maestro.md): which Maestro, which link, the per-channel limits it applies itself, its
// serial-timeout watchdog and the fault handling. Plain data, shared by the backend, the config
// reader, `papilio check` and the tests.
#include <optional>
#include <string>

#include "papilio/hal/bus_backend.hpp"
#include "papilio/hal/maestro/protocol.hpp"

namespace papilio::hal::maestro {

enum class Link { usb, serial };

struct BusConfig final : BusBackendConfig {
  std::string name;  ///< the [[bus]] name, for logs
  Link link = Link::usb;
  std::optional<Model> model;  ///< USB: checked against the device when set; serial: required
  int channels = 6;            ///< channels used, from 0
  // USB
  std::string serial_number;  ///< which Maestro (empty: the only one plugged in)
  // Serial command port
  std::string device;      ///< the tty: /dev/ttyACM0 (its command port), /dev/serial0 (a UART), a pty
  int baud = 115200;       ///< a UART's rate; the USB command port ignores it
  int device_number = -1;  ///< Pololu protocol device number (0..127); -1: the compact protocol
  // Both
  std::uint16_t speed = 0;         ///< the Maestro's own speed limit per channel, (0.25 µs)/(10 ms); 0: none
  std::uint16_t acceleration = 0;  ///< (0.25 µs)/(10 ms)/(80 ms), 0..255; 0: none
  /// The serial timeout: the Maestro sends its servos home when no command came for this long.
  /// USB: papilio arms it at open (PARAMETER_SERIAL_TIMEOUT). Serial: what the Maestro is set to
  /// in the Maestro Control Center (the command port cannot set it). 0: off.
  double serial_timeout_s = 0.5;
  bool feedback = true;              ///< read positions and errors back every frame
  double response_timeout_s = 0.05;  ///< a request without its answer this long is a timeout
  int retries = 1;                   ///< extra tries of a failed request within a frame
  double reconnect_min_s = 0.05;     ///< back-off after a lost device: doubles from here ...
  double reconnect_max_s = 2.0;      ///< ... up to here
  double servo_period_s = 0.02;      ///< the Maestro's pulse period: new targets faster are wasted
  double max_update_hz = 0.0;        ///< a cap from config; 0: the computed rate

  // BusBackendConfig
  int channel_count() const override { return channels; }
  /// frame_budget()'s rate.
  double frame_rate_bound_hz() const override;
  /// frame_budget()'s bytes out and in.
  int frame_bytes() const override;
};

/// What one frame costs on the link, and the update rate that follows.
struct FrameBudget {
  int transfers = 0;         ///< USB control transfers per frame
  int bytes_out = 0;         ///< serial bytes sent per frame ...
  int bytes_in = 0;          ///< ... and received
  double seconds = 0.0;      ///< one frame on the link
  double max_update_hz = 0;  ///< the lowest of the link's rate, the servo period and the config's cap
  std::string explain;       ///< one line for `papilio check`
};

/// USB: a full-speed control transfer takes up to a 1 ms frame. Serial: 10 bits per byte at the
/// baud rate (the USB command port is faster than any baud, so this is conservative), plus the
/// Maestro's answer time.
FrameBudget frame_budget(const BusConfig& config);

/// "maestro-usb Mini Maestro 12 serial 00123456" or "maestro-serial /dev/ttyACM0 (Micro Maestro 6)".
std::string describe(const BusConfig& config);

}  // namespace papilio::hal::maestro
