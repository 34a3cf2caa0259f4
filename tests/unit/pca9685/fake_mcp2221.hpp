#pragma once
// Fakes behind the pca9685 backend's seams, backed by the device models of sim/: a HidPort that
// is an MCP2221A (Mcp2221Model) with a PCA9685 (Pca9685Model) on its bus, and an I2cDevPort that
// is an i2c-dev adapter with a PCA9685 on it. Each keeps every report / message it saw, can be
// unplugged and plugged in again (a fresh chip pair, as after re-plugging a board), and lets 1 ms
// of device time pass per HID exchange (a full-speed USB interrupt transfer each way).
#include <linux/i2c.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "papilio/hal/pca9685/i2c_dev_transport.hpp"
#include "papilio/hal/pca9685/mcp2221_transport.hpp"
#include "papilio/sim/mcp2221_model.hpp"
#include "papilio/sim/pca9685_model.hpp"

namespace papilio::testing::hid {

using Report = std::array<std::uint8_t, 64>;

/// Waits (bounded) until `done` holds; the limit is generous for the sanitizer build.
template <class F>
bool eventually(F&& done, std::chrono::milliseconds limit = std::chrono::seconds(10)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

/// The MCP2221A + PCA9685 on the other end of the fake USB cable. Thread-safe: the bus thread
/// talks to it while the test looks.
class FakeMcp2221 {
 public:
  explicit FakeMcp2221(std::string serial = "FAKE0001", double oscillator_hz = 25e6)
      : serial_(std::move(serial)), oscillator_hz_(oscillator_hz) {
    replug();
  }

  // --- what the port does ---
  std::vector<hal::pca9685::HidDeviceInfo> enumerate() {
    std::lock_guard<std::mutex> l(m_);
    if (!plugged_) return {};
    return {{"/dev/hidraw-fake", serial_, "MCP2221 USB-I2C/UART Combo", 0xFF00}};
  }
  bool open() {
    std::lock_guard<std::mutex> l(m_);
    if (!plugged_) return false;
    ++opens_;
    session_ = generation_;
    return true;
  }
  int write(const std::uint8_t* data, std::size_t n) {
    std::lock_guard<std::mutex> l(m_);
    if (!plugged_ || session_ != generation_) return -1;  // ENODEV after an unplug
    if (n != 65 || data[0] != 0) return -1;               // hidraw: report ID 0 and 64 bytes
    Report r{};
    std::copy(data + 1, data + 65, r.begin());
    sent_.push_back(r);
    mcp_->advance_us(1000.0);
    pca_->advance_us(1000.0);
    if (auto reply = mcp_->handle(r)) replies_.push_back(*reply);
    return static_cast<int>(n);
  }
  int read(std::uint8_t* data, std::size_t n) {
    std::lock_guard<std::mutex> l(m_);
    if (!plugged_ || session_ != generation_) return -1;
    if (replies_.empty()) return 0;
    const std::size_t k = std::min(n, replies_.front().size());
    std::copy_n(replies_.front().begin(), k, data);
    replies_.pop_front();
    return static_cast<int>(k);
  }

  // --- what the test does ---
  void unplug() {
    std::lock_guard<std::mutex> l(m_);
    plugged_ = false;
  }
  /// A fresh chip pair on a new connection (the old handle stays dead).
  void replug() {
    std::lock_guard<std::mutex> l(m_);
    mcp_ = std::make_unique<sim::Mcp2221Model>();
    pca_ = std::make_unique<sim::Pca9685Model>(sim::Pca9685ModelParams{0x40, oscillator_hz_});
    mcp_->attach(*pca_);
    replies_.clear();
    plugged_ = true;
    ++generation_;
  }
  /// Runs `f(mcp, pca)` under the lock.
  template <class F>
  auto with(F&& f) {
    std::lock_guard<std::mutex> l(m_);
    return f(*mcp_, *pca_);
  }
  std::vector<Report> sent() {
    std::lock_guard<std::mutex> l(m_);
    return sent_;
  }
  void clear_sent() {
    std::lock_guard<std::mutex> l(m_);
    sent_.clear();
  }
  int opens() {
    std::lock_guard<std::mutex> l(m_);
    return opens_;
  }
  double pulse_us(int ch) {
    return with([&](sim::Mcp2221Model&, sim::Pca9685Model& p) { return p.pulse_us(ch); });
  }

 private:
  std::mutex m_;
  std::string serial_;
  double oscillator_hz_;
  std::unique_ptr<sim::Mcp2221Model> mcp_;
  std::unique_ptr<sim::Pca9685Model> pca_;
  std::deque<Report> replies_;
  std::vector<Report> sent_;
  bool plugged_ = false;
  int generation_ = 0, session_ = -1, opens_ = 0;
};

/// A HidPort onto a FakeMcp2221 (shared, so the test keeps a handle).
class FakeHidPort final : public hal::pca9685::HidPort {
 public:
  explicit FakeHidPort(std::shared_ptr<FakeMcp2221> dev) : dev_(std::move(dev)) {}
  std::vector<hal::pca9685::HidDeviceInfo> enumerate(std::uint16_t vid, std::uint16_t pid) override {
    if (vid != 0x04D8 || pid != 0x00DD) return {};
    return dev_->enumerate();
  }
  bool open(const std::string& path) override { return path == "/dev/hidraw-fake" && dev_->open(); }
  int write(const std::uint8_t* data, std::size_t n) override { return dev_->write(data, n); }
  int read(std::uint8_t* data, std::size_t n, int) override { return dev_->read(data, n); }
  void close() override {}
  std::string error() override { return "No such device"; }

 private:
  std::shared_ptr<FakeMcp2221> dev_;
};

/// An i2c-dev adapter with a PCA9685 on it: every I2C_RDWR message goes to the model byte by byte.
class FakeI2cBus {
 public:
  struct Message {
    std::uint16_t addr, flags;
    std::vector<std::uint8_t> bytes;
  };
  int transfer(i2c_msg* msgs, int count) {
    std::lock_guard<std::mutex> l(m_);
    if (!plugged_) return ENODEV;
    if (fail_next_ > 0) {
      --fail_next_;
      return fail_errno_;
    }
    for (int i = 0; i < count; ++i) {
      const i2c_msg& m = msgs[i];
      const bool rd = (m.flags & I2C_M_RD) != 0;
      log_.push_back({m.addr, m.flags,
                      rd ? std::vector<std::uint8_t>{} : std::vector<std::uint8_t>(m.buf, m.buf + m.len)});
      if (!pca_.start(static_cast<std::uint8_t>(m.addr), rd)) {
        pca_.stop();
        return ENXIO;
      }
      for (int k = 0; k < m.len; ++k) {
        if (rd) m.buf[k] = pca_.read();
        else if (!pca_.write(m.buf[k])) {
          pca_.stop();
          return EREMOTEIO;
        }
      }
    }
    pca_.stop();
    pca_.advance_us(1000.0);
    return 0;
  }
  void fail(int n, int err) {
    std::lock_guard<std::mutex> l(m_);
    fail_next_ = n;
    fail_errno_ = err;
  }
  void set_plugged(bool p) {
    std::lock_guard<std::mutex> l(m_);
    plugged_ = p;
  }
  std::vector<Message> log() {
    std::lock_guard<std::mutex> l(m_);
    return log_;
  }
  double pulse_us(int ch) {
    std::lock_guard<std::mutex> l(m_);
    return pca_.pulse_us(ch);
  }

 private:
  std::mutex m_;
  sim::Pca9685Model pca_;
  std::vector<Message> log_;
  bool plugged_ = true;
  int fail_next_ = 0, fail_errno_ = 0;
};

class FakeI2cDevPort final : public hal::pca9685::I2cDevPort {
 public:
  explicit FakeI2cDevPort(std::shared_ptr<FakeI2cBus> bus) : bus_(std::move(bus)) {}
  int open(const std::string& path) override { return path == "/dev/i2c-7" ? 0 : ENOENT; }
  int transfer(i2c_msg* msgs, int count) override { return bus_->transfer(msgs, count); }
  void close() override {}

 private:
  std::shared_ptr<FakeI2cBus> bus_;
};

}  // namespace papilio::testing::hid
