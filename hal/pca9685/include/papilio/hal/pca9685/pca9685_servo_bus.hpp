#pragma once
// hal::ServoBus on a PCA9685 16-channel PWM board, over an I2C transport (an MCP2221A through
// hidapi, or /dev/i2c-N).
//
// The loop's calls never touch the bus: write() puts the frame in a latest-frame mailbox, and
// set_enabled() records the wish (hal::ThreadedServoBus: the thread, the reconnect back-off,
// health and the logs). The bus thread sends each new frame as ONE I2C write of 65 bytes
// (LED0_ON_L and the 64 registers of all 16 channels, by auto-increment), so all channels change
// together at the STOP. Failures are counted by kind
// and logged when a streak starts and ends; an adapter that is gone is reopened with back-off
// (the chip is initialised again: it may have lost power), and while it is gone health() reports
// the bus failing, so the loop makes its controlled stop after [safety] bus_timeout_s.
//
// open() (before the loop) opens the adapter, switches every output off, initialises the chip
// (sleep, prescale, totem pole, wake, restart) and reads PRE_SCALE back to check a PCA9685
// answers. close() switches every output off. The PCA9685 has no watchdog: if the host dies the
// servos hold their last pulse, so the e-stop must cut servo power (docs/pca9685.md).
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "papilio/hal/atomic_counters.hpp"
#include "papilio/hal/pca9685/bus_config.hpp"
#include "papilio/hal/servo_bus.hpp"
#include "papilio/hal/threaded_servo_bus.hpp"

namespace papilio::hal::pca9685 {

/// Counters by kind.
struct Pca9685Stats {
  std::uint64_t frames_ok = 0;
  std::uint64_t nacks = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t busy = 0;
  std::uint64_t io_errors = 0;
  std::uint64_t gone = 0;            ///< times the adapter disappeared
  std::uint64_t reconnects = 0;      ///< adapters reopened (and chips initialised) after that
  std::uint64_t dropped_frames = 0;  ///< frames replaced in the mailbox, or taken while disconnected
  I2cTransportStats transport{};     ///< as of the last frame
};

class Pca9685ServoBus final : public ThreadedServoBus {
 public:
  /// `transport` null: make_transport(config).
  explicit Pca9685ServoBus(BusConfig config, std::unique_ptr<I2cTransport> transport = nullptr);
  /// close() first: the bus thread is joined while the members it uses still live.
  ~Pca9685ServoBus() override;

  // read(): the PCA9685 gives no feedback, so always `unsupported` once open.
  ServoCapabilities capabilities() const override;
  std::string name() const override;

  Pca9685Stats stats() const;
  const BusConfig& config() const { return config_; }

 private:
  // ThreadedServoBus's seam, by phase, each with what it uses.
  // open() and close(): the chip initialised with its outputs off; every output off at close.
  Status open_device() override;
  void disconnect() override;
  bool link_up() const override { return link_up_; }
  /// Opens the adapter and initialises the chip (outputs off first); false with `error` when not.
  bool init_chip(std::string& error);
  // The bus thread's reopen of a lost adapter: init_chip() again, and its log lines.
  bool connect(std::string& error) override;
  void reconnected() override;
  void reconnect_failed(const std::string& error, std::int64_t wait_ns) override;
  // The bus thread's turn: one 65-byte write of every channel.
  bool has_work(bool fresh, bool want_enabled) override;
  bool cycle(const ServoFrame& frame, bool fresh, bool want_enabled) override;
  void finish(ServoFrame& frame, bool cut_off) override;
  bool send(const ServoFrame& frame, bool enabled);
  void count(I2cResult r);
  // The counters, for health() and stats_line().
  void health_counters(BusHealth& h) const override;
  std::string stats_text() const override;

  BusConfig config_;
  std::unique_ptr<I2cTransport> transport_;
  int prescale_ = 0;
  bool link_up_ = false;  // bus thread (and open/close)

  // The PCA9685's own counters (frames ok, reconnects and dropped frames are the base's).
  AtomicCounters<Pca9685Stats, &Pca9685Stats::nacks, &Pca9685Stats::timeouts, &Pca9685Stats::busy,
                 &Pca9685Stats::io_errors, &Pca9685Stats::gone>
      counts_;
  mutable std::mutex transport_stats_mutex_;
  I2cTransportStats transport_stats_{};
  std::int64_t last_retry_log_ns_ = 0;
  bool streak_logged_ = false;
  // The bus thread's state, afresh at each open.
  bool sent_enabled_ = false;  // the outputs as the last frame that went through left them
  bool have_frame_ = false;    // a frame came since open
  bool last_ok_ = true;        // the last frame went through
};

}  // namespace papilio::hal::pca9685
