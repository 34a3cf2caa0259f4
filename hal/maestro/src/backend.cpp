// The [[bus]] types "maestro-usb" and "maestro-serial" (docs/maestro.md): the keys of a Maestro
// [[bus]] (which Maestro and link, the limits it applies itself, its serial-timeout watchdog and
// the fault handling), read through configfile's bounded getters so every error names the file,
// line, key and a fix, and the factory of its MaestroServoBus.
#include "papilio/hal/maestro/backend.hpp"

#include <fmt/format.h>

#include <cmath>

#include "papilio/hal/maestro/bus_config.hpp"
#include "papilio/hal/maestro/maestro_servo_bus.hpp"

namespace papilio::hal::maestro {

namespace {

using configfile::ConfigSection;
namespace mm = hal::maestro;

std::shared_ptr<const BusBackendConfig> read_bus(ConfigSection& b, const std::string& bus_name, std::string_view type) {
  const bool usb = type == "maestro-usb";
  mm::BusConfig c;
  c.name = bus_name;
  c.link = usb ? mm::Link::usb : mm::Link::serial;
  const std::string model = b.get_choice("model", "", {"micro6", "mini12", "mini18", "mini24"});
  if (!model.empty()) c.model = mm::model_by_key(model);
  if (!usb && !c.model)
    b.fail("model", fmt::format("is missing: the serial port cannot tell which Maestro it is. Fix: model = one of {}",
                                mm::model_keys()));
  const int most = c.model ? mm::info(*c.model).channels : 24;
  if (!b.has("channels")) b.fail("channels", fmt::format("is missing. Fix: channels = 1 .. {}", most));
  c.channels = static_cast<int>(b.get_int("channels", 1, 1, most));
  if (usb) {
    c.serial_number = b.get_string("serial_number", "");
  } else {
    c.device = b.get_string("device", "");
    if (c.device.empty())
      b.fail("device", "is missing. Fix: the Maestro's command port, e.g. device = "
                       "\"/dev/serial/by-id/usb-Pololu_Corporation_Pololu_Mini_Maestro_12-Channel_USB_Servo_Controller_"
                       "00123456-if00\" (`papilio devices` lists them), or a UART such as \"/dev/serial0\"");
    c.baud = static_cast<int>(b.get_int("baud", c.baud, 9600, 230400));
    if (c.baud != 9600 && c.baud != 19200 && c.baud != 38400 && c.baud != 57600 && c.baud != 115200 && c.baud != 230400)
      b.fail("baud",
             fmt::format("{} is not a standard rate. Fix: 9600, 19200, 38400, 57600, 115200 or 230400", c.baud));
    const std::string protocol = b.get_choice("protocol", "compact", {"compact", "pololu"});
    const int number = static_cast<int>(b.get_int("device_number", mm::kDefaultDeviceNumber, 0, 127));
    if (protocol == "compact" && b.has("device_number"))
      b.fail("device_number", "is set, but protocol is \"compact\", which has no device number. Fix: protocol = "
                              "\"pololu\", or remove device_number");
    c.device_number = protocol == "pololu" ? number : -1;
  }
  // User's Guide 5.e: speed in (0.25 µs)/(10 ms), acceleration in (0.25 µs)/(10 ms)/(80 ms), 0 = none.
  c.speed = static_cast<std::uint16_t>(b.get_int("speed", 0, 0, 3968));
  c.acceleration = static_cast<std::uint16_t>(b.get_int("acceleration", 0, 0, 255));
  c.feedback = b.get_bool("feedback", c.feedback);
  c.response_timeout_s = b.get_double("response_timeout_ms", c.response_timeout_s * 1e3, 1.0, 5000.0, "ms") * 1e-3;
  c.retries = static_cast<int>(b.get_int("retries", c.retries, 0, 5));
  c.reconnect_min_s = b.get_double("reconnect_min_ms", c.reconnect_min_s * 1e3, 1.0, 60000.0, "ms") * 1e-3;
  c.reconnect_max_s = b.get_double("reconnect_max_ms", c.reconnect_max_s * 1e3, 1.0, 600000.0, "ms") * 1e-3;
  if (c.reconnect_max_s < c.reconnect_min_s) b.fail("reconnect_max_ms", "is below reconnect_min_ms. Fix: swap them");
  c.servo_period_s = b.get_double("servo_period_ms", c.servo_period_s * 1e3, 3.0, 100.0, "ms") * 1e-3;
  c.max_update_hz = b.get_optional_double("max_update_hz", 1.0, 1000.0, "Hz").value_or(0.0);
  // The serial timeout: 10 ms units, 0..655.35 s (USB SDK, PARAMETER_SERIAL_TIMEOUT).
  c.serial_timeout_s =
      b.get_double("serial_timeout_ms", usb ? c.serial_timeout_s * 1e3 : 0.0, 0.0, 655350.0, "ms") * 1e-3;
  const double one_fault = (1 + c.retries) * c.response_timeout_s + c.servo_period_s;
  if (c.serial_timeout_s > 0.0 && c.serial_timeout_s < one_fault)
    b.fail("serial_timeout_ms", fmt::format("{:g} ms would trip on a single lost reply ({} tr{} of response_timeout_ms "
                                            "plus a servo period = {:g} ms). Fix: serial_timeout_ms = {:g}",
                                            c.serial_timeout_s * 1e3, 1 + c.retries, c.retries == 0 ? "y" : "ies",
                                            one_fault * 1e3, std::ceil(one_fault * 2e3 / 50.0) * 50.0));
  return std::make_shared<const mm::BusConfig>(std::move(c));
}

}  // namespace

void register_backends(BusBackendRegistry& registry) {
  // Real time only ("Maestro"): its serial timeout counts wall-clock time.
  const auto make = make_bus_from<MaestroServoBus, mm::BusConfig>;
  registry.add({"maestro-usb", "a Pololu Maestro on its native USB interface (libusb)", "Maestro", read_bus, make});
  registry.add({"maestro-serial", "a Pololu Maestro on its serial command port or a UART", "Maestro", read_bus, make});
}

}  // namespace papilio::hal::maestro
