// The Maestro's native USB interface: vendor control requests to the device (no interface is
// claimed, so the kernel's cdc_acm keeps the command port), through the UsbSeam.
#include <fmt/format.h>
#include <libusb-1.0/libusb.h>

#include <array>
#include <cmath>

#include "links.hpp"

namespace papilio::hal::maestro {

namespace {

Status status_of(int code) {
  switch (code) {
    case LIBUSB_ERROR_TIMEOUT: return Status::timeout;
    case LIBUSB_ERROR_PIPE:
    case LIBUSB_ERROR_OVERFLOW:
    case LIBUSB_ERROR_INVALID_PARAM: return Status::protocol_error;
    default: return Status::io_error;  // NO_DEVICE, IO, NOT_FOUND, ACCESS, BUSY, ...
  }
}

class UsbLink final : public MaestroLink {
 public:
  UsbLink(const BusConfig& c, UsbSeam* seam) : c_(c), seam_(seam), model_(c.model) {}

  Status connect() override {
    handle_.reset();
    requests_ = 0;
    std::vector<UsbDeviceInfo> all;
    if (const int rc = seam_->list(kVendorId, all); rc < 0)
      return fail(status_of(rc), "cannot list USB devices: " + usb_error_text(rc));
    std::vector<UsbDeviceInfo> found;
    std::string serials;
    for (const UsbDeviceInfo& d : all) {
      if (!model_by_product(d.product_id)) continue;
      serials += fmt::format("{}{} ({})", serials.empty() ? "" : ", ", d.serial_number.empty() ? "?" : d.serial_number,
                             info(*model_by_product(d.product_id)).key);
      if (c_.serial_number.empty() || d.serial_number == c_.serial_number) found.push_back(d);
    }
    if (found.empty())
      return fail(Status::io_error,
                  c_.serial_number.empty()
                      ? std::string("no Maestro (USB 1ffb:0089, 008a, 008b or 008c) is plugged in. Fix: plug it in; "
                                    "`papilio devices` lists what is found")
                      : fmt::format("no Maestro with serial number {} is plugged in{}. Fix: check serial_number "
                                    "(`papilio devices` lists what is found)",
                                    c_.serial_number, serials.empty() ? "" : " (found: " + serials + ")"));
    if (found.size() > 1)
      return fail(Status::io_error, fmt::format("{} Maestros are plugged in ({}). Fix: say which with serial_number",
                                                found.size(), serials));
    const UsbDeviceInfo& d = found.front();
    const Model m = *model_by_product(d.product_id);
    if (c_.model && *c_.model != m)
      return fail(Status::io_error, fmt::format("the Maestro {} is a {}, the config says model = \"{}\". Fix: correct "
                                                "model (or leave it out)",
                                                d.serial_number, info(m).name, info(*c_.model).key));
    if (c_.channels > info(m).channels)
      return fail(Status::io_error,
                  fmt::format("the config uses {} channels, the {} has {}. Fix: channels = {} at most, "
                              "or a bigger Maestro",
                              c_.channels, info(m).name, info(m).channels, info(m).channels));
    if (const int rc = seam_->open(d, handle_); rc < 0 || !handle_)
      return fail(status_of(rc), fmt::format("cannot open the {} (bus {} device {}): {}", info(m).name, d.bus,
                                             d.address, usb_error_text(rc)));
    model_ = m;
    serial_ = d.serial_number;
    // It answers: its error register (cleared, so old errors do not count against this run).
    std::uint16_t errors = 0;
    std::array<std::uint16_t, 1> one{};
    return read_state(std::span(one).first(0), errors);
  }

  void disconnect() override { handle_.reset(); }

  Status write_targets(std::span<const std::uint16_t> targets) override {
    requests_ = 0;
    for (std::size_t c = 0; c < targets.size(); ++c)
      if (Status s = send(usb_set_target(static_cast<int>(c), targets[c]), "set target"); s != Status::ok) return s;
    return Status::ok;
  }

  Status write_limits(int channel, std::uint16_t speed, std::uint16_t acceleration) override {
    requests_ = 0;
    if (Status s = send(usb_set_speed(channel, speed), "set speed"); s != Status::ok) return s;
    return send(usb_set_acceleration(channel, acceleration), "set acceleration");
  }

  Status arm_serial_timeout(std::uint16_t units) override {
    requests_ = 0;
    // The parameter lives in the Maestro's flash: write it only when it differs.
    std::array<std::uint8_t, 2> now{};
    if (Status s = send(usb_get_parameter(parameter::serial_timeout, 2), "get serial timeout", now.data(), 2);
        s != Status::ok)
      return s;
    if (reply_u16(now[0], now[1]) == units) return Status::ok;
    if (Status s = send(usb_set_parameter(parameter::serial_timeout, units, 2), "set serial timeout"); s != Status::ok)
      return s;
    return send(usb_reinitialize(), "reinitialize");  // as the Maestro Control Center does after a settings change
  }

  Status read_state(std::span<std::uint16_t> positions, std::uint16_t& errors) override {
    requests_ = 0;
    const Model m = *model_;
    std::array<std::uint8_t, 256> buf{};
    const ControlSetup vars = usb_get_variables(m);
    if (Status s = send(vars, "get variables", buf.data(), vars.length); s != Status::ok) return s;
    if (!parse_variables_errors(std::span(buf).first(vars.length), errors))
      return fail(Status::protocol_error, "a short Get Variables reply");
    if (!positions.empty() && m != Model::micro6) {  // the Minis report servos in their own request
      const ControlSetup servos = usb_get_servo_settings(m);
      if (Status s = send(servos, "get servo settings", buf.data(), servos.length); s != Status::ok) return s;
    }
    for (std::size_t c = 0; c < positions.size(); ++c) {
      ServoStatus st;
      if (!parse_servo_status(buf, servo_status_offset(m, static_cast<int>(c)), st))
        return fail(Status::protocol_error, "a short servo status reply");
      positions[c] = st.position;
    }
    if (errors != 0) return send(usb_clear_errors(), "clear errors");
    return Status::ok;
  }

  int requests_of_last_call() const override { return requests_; }
  std::string last_error() const override { return error_; }
  std::optional<Model> model() const override { return model_; }

 private:
  Status fail(Status s, std::string why) {
    error_ = std::move(why);
    return s;
  }

  // One control transfer; an IN request must return all `want` bytes.
  Status send(const ControlSetup& s, const char* what, std::uint8_t* data = nullptr, std::uint16_t want = 0) {
    if (!handle_) return fail(Status::io_error, "not connected");
    ++requests_;
    const unsigned timeout_ms = static_cast<unsigned>(std::max(1.0, std::ceil(c_.response_timeout_s * 1e3)));
    const int rc = handle_->control(s.request_type, s.request, s.value, s.index, data, s.length, timeout_ms);
    if (rc < 0) return fail(status_of(rc), fmt::format("{}: {}", what, usb_error_text(rc)));
    if (s.in() && rc < want) return fail(Status::protocol_error, fmt::format("{}: {} of {} bytes", what, rc, want));
    return Status::ok;
  }

  const BusConfig& c_;
  UsbSeam* seam_;
  std::unique_ptr<UsbHandle> handle_;
  std::optional<Model> model_;
  std::string serial_;
  std::string error_;
  int requests_ = 0;
};

}  // namespace

std::unique_ptr<MaestroLink> make_usb_link(const BusConfig& config, UsbSeam* seam) {
  return std::make_unique<UsbLink>(config, seam);
}

}  // namespace papilio::hal::maestro
