#pragma once
// hal::ServoBus for a Pololu Maestro, over its native USB interface (vendor control requests,
// through the UsbSeam over libusb) or over its serial command port (the USB CDC ACM port or a UART,
// termios; the compact or Pololu protocol).
//
// As in hal/modbus, the control loop's calls never touch the wire: write() puts the frame in a
// latest-frame mailbox, read() copies the newest feedback out of another, and a bus thread does the
// I/O (hal::ThreadedServoBus: the thread, the reconnect back-off, health and the logs). Per frame:
// the targets (USB: one Set Target request per channel; serial: one Set Multiple Targets command
// for all channels on the Minis, one Set Target per channel on the Micro), then, with feedback on,
// the positions and the error register (which it clears). Output "off" is target
// 0 (no pulses). open() finds the device (USB: by serial number), applies the speed and
// acceleration limits, arms the serial timeout (USB), switches the outputs off and reads where the
// servos are. A device that goes away is counted, reported by health() while it lasts (the loop's
// controlled stop), and reconnected with back-off; timeouts are counted and retried.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "papilio/hal/atomic_counters.hpp"
#include "papilio/hal/maestro/bus_config.hpp"
#include "papilio/hal/maestro/usb_seam.hpp"
#include "papilio/hal/servo_bus.hpp"
#include "papilio/hal/threaded_servo_bus.hpp"

namespace papilio::hal::maestro {

class MaestroLink;  // the USB or serial transport (src/links.hpp)

/// Counters by kind.
struct MaestroStats {
  std::uint64_t frames_ok = 0;
  std::uint64_t requests = 0;  ///< USB control transfers, or serial command batches
  std::uint64_t retries = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t stalls = 0;     ///< requests the device refused, short or odd replies
  std::uint64_t io_errors = 0;  ///< device gone, write errors, failed reconnects
  std::uint64_t reconnects = 0;
  std::uint64_t dropped_frames = 0;
  std::uint64_t device_errors = 0;    ///< times the error register was non-zero (then cleared)
  std::uint64_t serial_timeouts = 0;  ///< of those, with the serial-timeout bit: the watchdog tripped
};

class MaestroServoBus final : public ThreadedServoBus {
 public:
  /// A USB bus takes its seam (null: the real libusb one); a serial bus ignores it.
  explicit MaestroServoBus(BusConfig config, std::unique_ptr<UsbSeam> seam = nullptr);
  /// close() first: the bus thread is joined while the members it uses still live.
  ~MaestroServoBus() override;

  /// The newest positions, with every error bit reported since the last read().
  Status read(ServoFeedback& feedback) override;
  ServoCapabilities capabilities() const override;
  std::string name() const override;

  MaestroStats stats() const;
  /// The model found at open (or configured).
  std::optional<Model> model() const;
  const BusConfig& config() const { return config_; }

 private:
  enum class Kind { timeout, stall, io, reconnect, device_error, count };

  // ThreadedServoBus's seam, by phase, each with what it uses.
  // open() and close(): the link, the device's settings, the outputs off (no pulses).
  Status open_device() override;
  void disconnect() override;
  bool link_up() const override { return link_up_; }
  // The bus thread's reconnect: the link, then the settings again. connect() logs what failed.
  bool connect(std::string& error) override;
  void reconnected() override;
  bool prepare_device();  // limits, serial timeout
  // The bus thread's turn: the targets, then (with feedback on) the positions and the errors.
  bool has_work(bool fresh, bool want_enabled) override;
  bool cycle(const ServoFrame& frame, bool fresh, bool want_enabled) override;
  void finish(ServoFrame& frame, bool cut_off) override;
  /// Runs `op` with retries, counting failures by kind; false when it failed (and drops a gone link).
  template <class Op>
  bool transact(const char* what, Op&& op);
  bool read_feedback(ServoFeedback& fb);
  // The counters, for health() and stats_line().
  void health_counters(BusHealth& h) const override;
  std::string stats_text() const override;

  BusConfig config_;
  FrameBudget budget_;
  std::unique_ptr<UsbSeam> seam_;
  std::unique_ptr<MaestroLink> link_;
  bool link_up_ = false;

  // Error bits the Maestro reported that no read() has returned yet. The feedback mailbox keeps only
  // the newest reading, and the error register reads 0 again once cleared, so without this a
  // reader slower than the bus thread could miss an error altogether.
  std::atomic<std::uint32_t> unread_errors_{0};

  // The Maestro's own counters (frames ok, reconnects and dropped frames are the base's).
  AtomicCounters<MaestroStats, &MaestroStats::requests, &MaestroStats::retries, &MaestroStats::timeouts,
                 &MaestroStats::stalls, &MaestroStats::io_errors, &MaestroStats::device_errors,
                 &MaestroStats::serial_timeouts>
      counts_;
  bool last_cycle_ok_ = true;
  bool sent_off_ = false;  // the outputs-off frame went out since the last enable
};

}  // namespace papilio::hal::maestro
