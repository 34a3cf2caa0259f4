#include "papilio/hal/maestro/bus_config.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace papilio::hal::maestro {

double BusConfig::frame_rate_bound_hz() const { return frame_budget(*this).max_update_hz; }

int BusConfig::frame_bytes() const {
  const FrameBudget f = frame_budget(*this);
  return f.bytes_out + f.bytes_in;
}

FrameBudget frame_budget(const BusConfig& c) {
  FrameBudget b;
  const bool multiple = c.model && info(*c.model).has_set_multiple;
  const bool micro = c.model && *c.model == Model::micro6;
  double link_hz = 0.0;
  if (c.link == Link::usb) {
    // One Set Target per channel; feedback: Get Variables (+ Get Servo Settings on the Minis).
    b.transfers = c.channels + (c.feedback ? (micro ? 1 : 2) : 0);
    b.seconds = b.transfers * 1e-3;  // a full-speed control transfer: at most one 1 ms frame
    link_hz = 1.0 / b.seconds;
    b.explain = fmt::format("{} control transfers a frame at up to 1 ms each", b.transfers);
  } else {
    const int per_target = c.device_number >= 0 ? 2 : 0;  // the Pololu protocol's 0xAA, device number
    b.bytes_out = multiple ? 3 + per_target + 2 * c.channels : c.channels * (4 + per_target);
    if (c.feedback) {
      b.bytes_out += (c.channels + 1) * (per_target + 1) + c.channels;  // Get Position per channel, Get Errors
      b.bytes_in = 2 * c.channels + 2;
    }
    b.seconds = 10.0 * (b.bytes_out + b.bytes_in) / c.baud + (c.feedback ? 1e-3 : 0.0);
    link_hz = 1.0 / b.seconds;
    b.explain = fmt::format("{} bytes out, {} in at {} baud ({}), plus 1 ms for the reply", b.bytes_out, b.bytes_in,
                            c.baud, multiple ? "one Set Multiple Targets" : "one Set Target per channel");
  }
  b.max_update_hz = std::min(link_hz, 1.0 / c.servo_period_s);
  if (c.max_update_hz > 0.0) b.max_update_hz = std::min(b.max_update_hz, c.max_update_hz);
  b.explain += fmt::format(" → {:.0f} frames/s; the {:g} ms servo period → {:g}", link_hz, c.servo_period_s * 1e3,
                           1.0 / c.servo_period_s);
  return b;
}

std::string describe(const BusConfig& c) {
  const std::string model = c.model ? std::string(info(*c.model).name) : "any model";
  if (c.link == Link::usb)
    return fmt::format("maestro-usb {}{}", model, c.serial_number.empty() ? "" : " serial " + c.serial_number);
  return fmt::format("maestro-serial {} {} baud ({}, {})", c.device, c.baud, model,
                     c.device_number >= 0 ? fmt::format("Pololu protocol, device {}", c.device_number)
                                          : "compact protocol");
}

}  // namespace papilio::hal::maestro
