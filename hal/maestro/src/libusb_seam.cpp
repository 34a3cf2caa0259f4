// The UsbSeam over libusb-1.0: a few lines per call, no logic of its own.
#include <libusb-1.0/libusb.h>

#include <memory>

#include "papilio/hal/maestro/usb_seam.hpp"

namespace papilio::hal::maestro {

namespace {

// One libusb context; an open handle keeps the context it came from alive.
struct Context {
  libusb_context* ctx = nullptr;
  ~Context() {
    if (ctx) libusb_exit(ctx);
  }
};

class LibusbHandle final : public UsbHandle {
 public:
  LibusbHandle(libusb_device_handle* h, std::shared_ptr<Context> ctx) : h_(h), ctx_(std::move(ctx)) {}
  ~LibusbHandle() override { libusb_close(h_); }
  int control(std::uint8_t type, std::uint8_t request, std::uint16_t value, std::uint16_t index, std::uint8_t* data,
              std::uint16_t length, unsigned timeout_ms) override {
    return libusb_control_transfer(h_, type, request, value, index, data, length, timeout_ms);
  }

 private:
  libusb_device_handle* h_;
  std::shared_ptr<Context> ctx_;
};

class LibusbSeam final : public UsbSeam {
 public:
  explicit LibusbSeam(std::shared_ptr<Context> ctx) : ctx_(std::move(ctx)) {}

  int list(std::uint16_t vendor_id, std::vector<UsbDeviceInfo>& out) override {
    // A fresh context per enumeration: libusb keeps its device list up to date from udev's hotplug
    // events, and where no udev runs (a container, the hardware lab) a replugged device would
    // never show up in the old one.
    auto fresh = std::make_shared<Context>();
    if (const int rc = libusb_init(&fresh->ctx); rc != 0) return rc;
    ctx_ = std::move(fresh);
    libusb_device** devs = nullptr;
    const ssize_t n = libusb_get_device_list(ctx_->ctx, &devs);
    if (n < 0) return static_cast<int>(n);
    for (ssize_t i = 0; i < n; ++i) {
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(devs[i], &d) != 0 || d.idVendor != vendor_id) continue;
      UsbDeviceInfo info{
          d.idVendor, d.idProduct, {}, libusb_get_bus_number(devs[i]), libusb_get_device_address(devs[i])};
      libusb_device_handle* h = nullptr;
      if (d.iSerialNumber != 0 && libusb_open(devs[i], &h) == 0) {  // the serial number needs an open device
        unsigned char text[128] = {};
        if (libusb_get_string_descriptor_ascii(h, d.iSerialNumber, text, sizeof text) > 0)
          info.serial_number = reinterpret_cast<char*>(text);
        libusb_close(h);
      }
      out.push_back(info);
    }
    libusb_free_device_list(devs, 1);
    return 0;
  }

  int open(const UsbDeviceInfo& want, std::unique_ptr<UsbHandle>& out) override {
    libusb_device** devs = nullptr;
    const ssize_t n = libusb_get_device_list(ctx_->ctx, &devs);
    if (n < 0) return static_cast<int>(n);
    int rc = LIBUSB_ERROR_NO_DEVICE;
    for (ssize_t i = 0; i < n; ++i) {
      if (libusb_get_bus_number(devs[i]) != want.bus || libusb_get_device_address(devs[i]) != want.address) continue;
      libusb_device_handle* h = nullptr;
      rc = libusb_open(devs[i], &h);
      if (rc == 0) out = std::make_unique<LibusbHandle>(h, ctx_);
      break;
    }
    libusb_free_device_list(devs, 1);
    return rc;
  }

 private:
  std::shared_ptr<Context> ctx_;
};

}  // namespace

std::unique_ptr<UsbSeam> make_libusb_seam(std::string& error) {
  auto ctx = std::make_shared<Context>();
  if (const int rc = libusb_init(&ctx->ctx); rc != 0) {
    error = std::string("libusb cannot start: ") + libusb_strerror(static_cast<libusb_error>(rc));
    return nullptr;
  }
  return std::make_unique<LibusbSeam>(std::move(ctx));
}

namespace {
std::function<std::unique_ptr<UsbSeam>()>& seam_factory() {
  static std::function<std::unique_ptr<UsbSeam>()> f;
  return f;
}
}  // namespace

std::unique_ptr<UsbSeam> make_default_usb_seam(std::string& error) {
  if (seam_factory()) return seam_factory()();
  return make_libusb_seam(error);
}

void set_usb_seam_factory(std::function<std::unique_ptr<UsbSeam>()> factory) { seam_factory() = std::move(factory); }

std::string usb_error_name(int code) { return libusb_error_name(code); }

std::string usb_error_text(int code) {
  std::string name = usb_error_name(code);
  switch (code) {
    case LIBUSB_ERROR_ACCESS:
      return "access denied (" + name +
             "). Fix: install the udev rule and replug the Maestro: sudo cp "
             "packaging/udev/60-papilio-maestro.rules /etc/udev/rules.d/ && sudo udevadm control --reload && "
             "sudo udevadm trigger (docs/maestro.md, \"udev\")";
    case LIBUSB_ERROR_NO_DEVICE: return "the Maestro is gone: unplugged or reset (" + name + ")";
    case LIBUSB_ERROR_NOT_FOUND: return "the Maestro is not there any more (" + name + ")";
    case LIBUSB_ERROR_TIMEOUT: return "no answer in time (" + name + ")";
    case LIBUSB_ERROR_PIPE: return "the Maestro refused the request: a stall (" + name + ")";
    case LIBUSB_ERROR_BUSY:
      return "the device is busy (" + name + "). Fix: close the Maestro Control Center or any other program using it";
    case LIBUSB_ERROR_IO: return "a USB transfer failed (" + name + ")";
    default: return name;
  }
}

}  // namespace papilio::hal::maestro
