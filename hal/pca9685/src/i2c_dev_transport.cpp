#include "papilio/hal/pca9685/i2c_dev_transport.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <linux/i2c-dev.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace papilio::hal::pca9685 {

namespace {

class SystemI2cDevPort final : public I2cDevPort {
 public:
  ~SystemI2cDevPort() override { close(); }
  int open(const std::string& path) override {
    close();
    fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    return fd_ < 0 ? errno : 0;
  }
  int transfer(i2c_msg* msgs, int count) override {
    i2c_rdwr_ioctl_data data{msgs, static_cast<__u32>(count)};
    return ::ioctl(fd_, I2C_RDWR, &data) < 0 ? errno : 0;
  }
  void close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

I2cDevPortFactory& i2c_dev_factory_slot() {
  static I2cDevPortFactory factory;
  return factory;
}

}  // namespace

std::unique_ptr<I2cDevPort> make_i2c_dev_port() { return std::make_unique<SystemI2cDevPort>(); }
void set_i2c_dev_port_factory(I2cDevPortFactory factory) { i2c_dev_factory_slot() = std::move(factory); }
I2cDevPortFactory i2c_dev_port_factory() {
  if (i2c_dev_factory_slot()) return i2c_dev_factory_slot();
  return [] { return make_i2c_dev_port(); };
}

I2cResult classify_i2c_errno(int err) {
  switch (err) {
    case 0: return I2cResult::ok;
    case ENXIO:
    case EREMOTEIO: return I2cResult::nack;
    case ETIMEDOUT: return I2cResult::timeout;
    case EAGAIN:
    case EBUSY: return I2cResult::busy;
    case ENODEV:
    case ESHUTDOWN:
    case ENOENT: return I2cResult::gone;
    default: return I2cResult::io_error;
  }
}

I2cDevTransport::I2cDevTransport(I2cDevSettings settings, std::unique_ptr<I2cDevPort> port)
    : settings_(std::move(settings)), port_(port ? std::move(port) : i2c_dev_port_factory()()) {}

I2cDevTransport::~I2cDevTransport() { close(); }

void I2cDevTransport::close() {
  if (port_) port_->close();
  open_ = false;
}

double i2c_dev_write_seconds(const I2cDevSettings& settings, std::size_t bytes) {
  return static_cast<double>(bytes + 1) * 9.0 / settings.bus_hz + 0.0005;
}

I2cResult I2cDevTransport::open() {
  close();
  const int err = port_->open(settings_.device);
  if (err != 0) {
    const std::string fix =
        err == EACCES ? "Fix: add your user to the i2c group (or install packaging/udev/60-papilio-mcp2221.rules "
                        "for an MCP2221A's adapter)"
        : err == ENOENT
            ? "Fix: check the device number (i2cdetect -l lists the adapters); on a Raspberry Pi enable I2C "
              "(dtparam=i2c_arm=on) and load i2c-dev"
            : "";
    error_ = fmt::format("cannot open {}: {}. {}", settings_.device, std::strerror(err), fix);
    return err == ENOENT || err == ENODEV ? I2cResult::gone : I2cResult::io_error;
  }
  open_ = true;
  return I2cResult::ok;
}

I2cResult I2cDevTransport::run(std::uint8_t address, i2c_msg* msgs, int count, const char* what) {
  if (!open_) {
    error_ = settings_.device + " is not open";
    return I2cResult::gone;
  }
  I2cResult r = I2cResult::ok;
  int err = 0;
  for (int attempt = 0; attempt <= settings_.retries; ++attempt) {
    if (attempt > 0) ++stats_.retries;
    ++stats_.transactions;
    err = port_->transfer(msgs, count);
    r = classify_i2c_errno(err);
    if (r == I2cResult::ok) return r;
    if (r == I2cResult::gone) {
      open_ = false;
      break;
    }
  }
  const char* fix = r == I2cResult::nack   ? ". Fix: check the PCA9685's wiring and power, and its address (the A0-A5 "
                                             "jumpers; address in the [[bus]])"
                    : r == I2cResult::gone ? ". Fix: plug the adapter in again"
                                           : "";
  error_ = fmt::format("{} to 0x{:02X} on {} failed: {}{}", what, address, settings_.device, std::strerror(err), fix);
  return r;
}

I2cResult I2cDevTransport::write(std::uint8_t address, std::span<const std::uint8_t> data) {
  i2c_msg msg{address, 0, static_cast<__u16>(data.size()), const_cast<__u8*>(data.data())};
  return run(address, &msg, 1, "I2C write");
}

I2cResult I2cDevTransport::write_read(std::uint8_t address, std::span<const std::uint8_t> out,
                                      std::span<std::uint8_t> in) {
  i2c_msg msgs[2] = {{address, 0, static_cast<__u16>(out.size()), const_cast<__u8*>(out.data())},
                     {address, I2C_M_RD, static_cast<__u16>(in.size()), in.data()}};
  return run(address, msgs, 2, "I2C register read");
}

}  // namespace papilio::hal::pca9685
