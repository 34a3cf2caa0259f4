#pragma once
// hal::ServoBus for a Pololu Maestro, over its native USB interface (vendor control requests,
// through the UsbSeam over libusb) or over its serial command port (the USB CDC ACM port or a UART,
// termios; the compact or Pololu protocol).
//
// As in hal/modbus, the control loop's calls never touch the wire: write() puts the frame in a
// latest-frame mailbox, read() copies the newest feedback out of another, and a bus thread does the
// I/O. Per frame: the targets (USB: one Set Target request per channel; serial: one Set Multiple
// Targets command for all channels on the Minis, one Set Target per channel on the Micro), then,
// with feedback on, the positions and the error register (which it clears). Output "off" is target
// 0 (no pulses). open() finds the device (USB: by serial number), applies the speed and
// acceleration limits, arms the serial timeout (USB), switches the outputs off and reads where the
// servos are. A device that goes away is counted, reported by health() while it lasts (the loop's
// controlled stop), and reconnected with back-off; timeouts are counted and retried.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "papilio/hal/bus_worker.hpp"
#include "papilio/hal/failure_tracker.hpp"
#include "papilio/hal/limited_warnings.hpp"
#include "papilio/hal/maestro/bus_config.hpp"
#include "papilio/hal/maestro/usb_seam.hpp"
#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/hal/servo_bus.hpp"

namespace papilio::hal::maestro {

class MaestroLink;  // the USB or serial transport (src/links.hpp)

/// Counters by kind.
struct MaestroStats {
  std::uint64_t frames_ok = 0;
  std::uint64_t requests = 0;         ///< USB control transfers, or serial command batches
  std::uint64_t retries = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t stalls = 0;           ///< requests the device refused, short or odd replies
  std::uint64_t io_errors = 0;        ///< device gone, write errors, failed reconnects
  std::uint64_t reconnects = 0;
  std::uint64_t dropped_frames = 0;
  std::uint64_t device_errors = 0;    ///< times the error register was non-zero (then cleared)
  std::uint64_t serial_timeouts = 0;  ///< of those, with the serial-timeout bit: the watchdog tripped
};

class MaestroServoBus final : public ServoBus {
 public:
  /// A USB bus takes its seam (null: the real libusb one); a serial bus ignores it.
  explicit MaestroServoBus(BusConfig config, std::unique_ptr<UsbSeam> seam = nullptr);
  ~MaestroServoBus() override;
  MaestroServoBus(const MaestroServoBus&) = delete;
  MaestroServoBus& operator=(const MaestroServoBus&) = delete;

  Status open() override;
  void close() override;
  Status set_enabled(bool enabled) override;
  Status write(const ServoFrame& frame) override;
  Status read(ServoFeedback& feedback) override;
  ServoCapabilities capabilities() const override;
  BusHealth health() const override;
  std::string name() const override;

  MaestroStats stats() const;
  /// Why open() failed, in words with the fix (empty after a successful open).
  std::string open_error() const { return open_error_; }
  /// The counters as one line, for the end of a run.
  std::string stats_line() const;
  /// The model found at open (or configured).
  std::optional<Model> model() const;
  const BusConfig& config() const { return config_; }

 private:
  enum class Kind { timeout, stall, io, reconnect, device_error, count };
  bool connect(std::string& error);
  bool prepare_device();  // limits, serial timeout
  void thread_main();
  bool ensure_connected();
  void cycle(const ServoFrame& frame, bool want_enabled);
  /// Runs `op` with retries, counting failures by kind; false when it failed (and drops a gone link).
  template <class Op>
  bool transact(const char* what, Op&& op);
  bool read_feedback(ServoFeedback& fb);
  void note_failure();
  void log_limited(Kind kind, const std::string& message);

  BusConfig config_;
  FrameBudget budget_;
  std::unique_ptr<UsbSeam> seam_;
  std::unique_ptr<MaestroLink> link_;
  bool link_up_ = false;
  std::string open_error_;

  struct StampedFeedback {
    ServoFeedback fb{};
    std::int64_t stamp_ns = 0;
  };
  LatestMailbox<StampedFeedback> feedback_;
  StampedFeedback last_feedback_{};
  // Error bits the Maestro reported that no read() has returned yet. The feedback mailbox keeps only
  // the newest reading, and the error register reads 0 again once cleared, so without this a
  // reader slower than the bus thread could miss an error altogether.
  std::atomic<std::uint32_t> unread_errors_{0};

  struct AtomicStats {
    std::atomic<std::uint64_t> frames_ok{0}, requests{0}, retries{0}, timeouts{0}, stalls{0}, io_errors{0},
        reconnects{0}, dropped_frames{0}, device_errors{0}, serial_timeouts{0};
  } stats_;
  FailureTracker failures_;
  bool last_cycle_ok_ = true;
  bool sent_off_ = false;  // the outputs-off frame went out since the last enable

  std::int64_t next_connect_ns_ = 0;
  std::int64_t backoff_ns_ = 0;
  int failed_connects_ = 0;

  LimitedWarnings<Kind> warnings_;  // bus thread, and open()

  // Last, so it is destroyed first: its thread is joined while every member it uses still lives.
  BusWorker worker_{stats_.dropped_frames};  // the loop hands frames and the enable to the bus thread
};

}  // namespace papilio::hal::maestro
