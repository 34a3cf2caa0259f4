#pragma once
// A fake UsbSeam for the Maestro's USB backend: the devices it lists are MaestroDevice models of
// sim/, so every control transfer the backend makes is answered exactly as the model answers it,
// recorded (setup packets in order) and can be made to fail as libusb fails: unplugged
// (LIBUSB_ERROR_NO_DEVICE), access denied, timeouts.
#include <libusb-1.0/libusb.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "papilio/hal/maestro/usb_seam.hpp"
#include "papilio/sim/maestro_device.hpp"

namespace papilio::testing::maestro {

namespace mm = hal::maestro;

struct FakeDevice {
  mm::UsbDeviceInfo info;
  sim::MaestroDevice model;
  FakeDevice(mm::Model m, std::string serial, int address)
      : info{mm::kVendorId, mm::info(m).product_id, std::move(serial), 1, address}, model(m) {}
};

class FakeUsb {
 public:
  /// Adds a Maestro; returns its index.
  std::size_t add(mm::Model m, const std::string& serial) {
    std::lock_guard<std::mutex> l(mutex_);
    devices_.push_back(std::make_unique<FakeDevice>(m, serial, static_cast<int>(devices_.size()) + 2));
    return devices_.size() - 1;
  }
  /// Unplugs (or replugs) device i: it leaves the list, and its open handles get NO_DEVICE.
  void set_plugged(std::size_t i, bool plugged) {
    std::lock_guard<std::mutex> l(mutex_);
    unplugged_[i] = !plugged;
  }
  void set_access_denied(bool denied) { access_denied_ = denied; }
  /// The next `n` transfers time out.
  void fail_next_with_timeout(int n) {
    std::lock_guard<std::mutex> l(mutex_);
    timeouts_ = n;
  }
  /// The setup packets so far (and forgets them).
  std::vector<mm::ControlSetup> take_log() {
    std::lock_guard<std::mutex> l(mutex_);
    return std::exchange(log_, {});
  }
  /// Runs `f` on device i's model under the lock.
  template <class F>
  auto with(std::size_t i, F&& f) {
    std::lock_guard<std::mutex> l(mutex_);
    return f(devices_[i]->model);
  }
  std::unique_ptr<mm::UsbSeam> seam();

  int list(std::vector<mm::UsbDeviceInfo>& out) {
    std::lock_guard<std::mutex> l(mutex_);
    for (std::size_t i = 0; i < devices_.size(); ++i)
      if (!unplugged_[i]) out.push_back(devices_[i]->info);
    return 0;
  }
  int open(const mm::UsbDeviceInfo& d, std::size_t& index) {
    std::lock_guard<std::mutex> l(mutex_);
    if (access_denied_) return LIBUSB_ERROR_ACCESS;
    for (std::size_t i = 0; i < devices_.size(); ++i)
      if (devices_[i]->info.address == d.address && !unplugged_[i]) {
        index = i;
        return 0;
      }
    return LIBUSB_ERROR_NO_DEVICE;
  }
  int control(std::size_t i, const mm::ControlSetup& s, std::uint8_t* data) {
    std::lock_guard<std::mutex> l(mutex_);
    log_.push_back(s);
    if (unplugged_[i]) return LIBUSB_ERROR_NO_DEVICE;
    if (timeouts_ > 0) {
      --timeouts_;
      return LIBUSB_ERROR_TIMEOUT;
    }
    sim::MaestroDevice& m = devices_[i]->model;
    m.step(0.001);  // time moves on a millisecond per transfer
    const sim::ControlResult r = m.control(s, s.in() ? std::span<const std::uint8_t>()
                                                     : std::span<const std::uint8_t>(data, data ? s.length : 0));
    if (r.stall) return LIBUSB_ERROR_PIPE;
    if (s.in()) std::copy_n(r.data.begin(), r.length, data);
    return static_cast<int>(s.in() ? r.length : s.length);
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<FakeDevice>> devices_;
  std::array<bool, 8> unplugged_{};
  bool access_denied_ = false;
  int timeouts_ = 0;
  std::vector<mm::ControlSetup> log_;
};

class FakeHandle final : public mm::UsbHandle {
 public:
  FakeHandle(FakeUsb& usb, std::size_t i) : usb_(usb), i_(i) {}
  int control(std::uint8_t type, std::uint8_t request, std::uint16_t value, std::uint16_t index, std::uint8_t* data,
              std::uint16_t length, unsigned) override {
    return usb_.control(i_, {type, request, value, index, length}, data);
  }

 private:
  FakeUsb& usb_;
  std::size_t i_;
};

class FakeSeam final : public mm::UsbSeam {
 public:
  explicit FakeSeam(FakeUsb& usb) : usb_(usb) {}
  int list(std::uint16_t vendor, std::vector<mm::UsbDeviceInfo>& out) override {
    return vendor == mm::kVendorId ? usb_.list(out) : 0;
  }
  int open(const mm::UsbDeviceInfo& d, std::unique_ptr<mm::UsbHandle>& out) override {
    std::size_t i = 0;
    const int rc = usb_.open(d, i);
    if (rc == 0) out = std::make_unique<FakeHandle>(usb_, i);
    return rc;
  }

 private:
  FakeUsb& usb_;
};

inline std::unique_ptr<mm::UsbSeam> FakeUsb::seam() { return std::make_unique<FakeSeam>(*this); }

/// Waits (bounded) until `done` holds; the bound is generous because the VM is noisy.
template <class F>
bool eventually(F&& done, std::chrono::milliseconds limit = std::chrono::seconds(10)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

}  // namespace papilio::testing::maestro
