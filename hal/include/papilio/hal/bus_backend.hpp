#pragma once
// The servo-bus backends by [[bus]] type, after libmodbus's one API over a backend table: each
// backend (sim included) is one entry, with its type name, the reader of its own keys (beside it,
// in its own folder), its factory, and what `papilio check` says of it. The config loader, the
// assembled hardware and `papilio check` dispatch through the registry, so adding a backend is one
// folder and one registration line (docs/architecture.md, "Adding a backend").
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "papilio/configfile/section.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/digital_io.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::hal {

/// A [[bus]]'s settings as its backend read them: the backend's own data, and what every bus must
/// tell the rest of papilio before it is built.
class BusBackendConfig {
 public:
  virtual ~BusBackendConfig() = default;
  /// Channels the bus carries, from 0.
  virtual int channel_count() const = 0;
  /// The highest frame rate the bus sustains: the loop is never configured faster (the rate check).
  virtual double frame_rate_bound_hz() const = 0;
  /// The bytes one frame takes on the wire, both ways (what `papilio check` shows as a bus's load
  /// a tick); 0 where there is no wire (the sim).
  virtual int frame_bytes() const { return 0; }
  /// Lines that `papilio check` prints under the bus's own line (the link, devices, how the rate
  /// follows from them); none by default.
  virtual std::vector<std::string> describe() const { return {}; }

 protected:
  BusBackendConfig() = default;
  BusBackendConfig(const BusBackendConfig&) = default;
  BusBackendConfig& operator=(const BusBackendConfig&) = default;
};

/// What a factory gets besides the bus's own settings.
struct BusContext {
  const Clock& loop_clock;      ///< the control loop's clock: virtual in lockstep (--fast)
  const Clock& sim_time;        ///< the simulated hardware's timeline, which the sim bus steps on
  const DigitalOut* sim_relay;  ///< the simulated power relay a sim bus obeys; null without one
};

/// One [[bus]] type.
struct BusBackend {
  std::string_view type;     ///< the [[bus]] type string, e.g. "modbus-tcp"
  std::string_view summary;  ///< one line for `papilio check` and the docs: what it drives, over what
  /// For messages: "a Modbus bus runs in real time only". Empty for a bus that runs in lockstep too.
  std::string_view real_time_family;
  /// Reads the [[bus]]'s keys other than name and type (the caller finishes the section); `type` is
  /// this entry's, for a reader that serves several. Throws configfile::ConfigError naming the
  /// file, line, key and a fix.
  std::shared_ptr<const BusBackendConfig> (*read)(configfile::ConfigSection& section, const std::string& bus_name,
                                                  std::string_view type);
  /// The bus for what `read` returned. Called before the loop, never in the tick.
  std::unique_ptr<ServoBus> (*make)(const BusBackendConfig& config, const BusContext& context);
};

/// The backends a program knows, in registration order (the order messages list them in).
class BusBackendRegistry {
 public:
  /// Adds `backend`. Throws std::logic_error when its type is registered already.
  void add(const BusBackend& backend);
  /// The backend of `type`, or null.
  const BusBackend* find(std::string_view type) const;
  /// Every type, in registration order.
  std::vector<std::string_view> types() const;
  /// Builds a bus, refusing lockstep for a real-time backend; null with `error` set when it cannot.
  static std::unique_ptr<ServoBus> make(const BusBackend& backend, const BusBackendConfig& config,
                                        const BusContext& context, std::string& error);

 private:
  std::vector<BusBackend> backends_;
};

/// The factory of a backend whose bus is built from its own settings alone.
template <class Bus, class Config>
std::unique_ptr<ServoBus> make_bus_from(const BusBackendConfig& config, const BusContext&) {
  return std::make_unique<Bus>(dynamic_cast<const Config&>(config));
}

/// Reads `T` out of a bus's backend settings: null when the bus is of another backend.
template <class T>
const T* backend_config_as(const std::shared_ptr<const BusBackendConfig>& config) {
  return dynamic_cast<const T*>(config.get());
}

}  // namespace papilio::hal
