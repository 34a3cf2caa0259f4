#include "papilio/sim/maestro_device.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace papilio::sim {

namespace mm = hal::maestro;

namespace {

constexpr std::size_t kUnknown = std::numeric_limits<std::size_t>::max();
// User's Guide 5.e: speed in (0.25 µs)/(10 ms) = 100 quarter-µs/s per unit; acceleration in
// (0.25 µs)/(10 ms)/(80 ms) = 1250 quarter-µs/s² per unit. 0 means no limit.
constexpr double kSpeedUnit = 100.0;
constexpr double kAccelUnit = 1250.0;

}  // namespace

MaestroDevice::MaestroDevice(mm::Model model, const MaestroDeviceOptions& options)
    : model_(model), channels_(mm::info(model).channels), opt_(options), timeout_units_(options.serial_timeout_units) {
  for (Channel& c : channels_state_) c.plant = ServoPlant(opt_.plant, opt_.start_us);
  parameters_[mm::parameter::serial_timeout] = static_cast<std::uint8_t>(timeout_units_ & 0xff);
  parameters_[mm::parameter::serial_timeout + 1] = static_cast<std::uint8_t>(timeout_units_ >> 8);
  parameters_[mm::parameter::serial_device_number] = static_cast<std::uint8_t>(opt_.device_number & 0x7f);
}

std::uint16_t MaestroDevice::position(int channel) const {
  return static_cast<std::uint16_t>(std::lround(ch(channel).position));
}

void MaestroDevice::set_target(int channel, std::uint16_t target) {
  Channel& c = ch(channel);
  c.target = target == 0 ? 0 : std::clamp(target, opt_.min_qus, opt_.max_qus);
  if (c.target == 0) {
    c.position = 0.0;
    c.velocity = 0.0;
  } else if (c.position <= 0.0) {
    // An output that was off has no known position, so it starts at its target (5.f, Go Home note).
    c.position = c.target;
    c.velocity = 0.0;
  }
}

void MaestroDevice::go_home() {
  for (int i = 0; i < channels_; ++i) set_target(i, 0);  // home is "off": no pulses
}

void MaestroDevice::raise(std::uint16_t bits) {
  errors_ |= bits;
  go_home();  // 4.e: an error sends every servo home
}

void MaestroDevice::step(double dt) {
  if (dt <= 0.0) return;
  if (timeout_units_ > 0) {
    since_command_s_ += dt;
    if (since_command_s_ >= timeout_units_ * 0.01) {
      ++stats_.serial_timeouts;
      since_command_s_ = 0.0;
      raise(mm::error::serial_timeout);
    }
  }
  for (int i = 0; i < channels_; ++i) {
    Channel& c = ch(i);
    if (c.target != 0 && c.position > 0.0 && c.position != c.target) {
      const double err = c.target - c.position;
      const double dir = err > 0 ? 1.0 : -1.0;
      const double vmax = c.speed ? c.speed * kSpeedUnit : std::numeric_limits<double>::infinity();
      if (c.acceleration == 0) {
        c.position += dir * std::min(std::abs(err), vmax * dt);
        c.velocity = 0.0;
      } else {
        // Ramp up to the speed limit, and down again so as to stop at the target.
        const double a = c.acceleration * kAccelUnit;
        const double wanted = dir * std::min(vmax, std::sqrt(2.0 * a * std::abs(err)));
        c.velocity += std::clamp(wanted - c.velocity, -a * dt, a * dt);
        c.position += c.velocity * dt;
        if ((c.target - c.position) * dir <= 0.0) {
          c.position = c.target;
          c.velocity = 0.0;
        }
      }
    }
    c.plant.step(dt, c.position * 0.25, c.position > 0.0);
  }
}

void MaestroDevice::put_variables(ControlResult& r) const {
  const bool micro = model_ == mm::Model::micro6;
  const std::size_t header = micro ? mm::kMicroVariablesBytes : mm::kMiniVariablesBytes;
  r.data.fill(0);
  r.data[mm::kVariablesErrorsOffset] = static_cast<std::uint8_t>(errors_ & 0xff);
  r.data[mm::kVariablesErrorsOffset + 1] = static_cast<std::uint8_t>(errors_ >> 8);
  // scriptDone = 1: no script runs (Micro: byte 96, after the stacks; Mini: byte 6).
  r.data[micro ? 96 : 6] = 1;
  r.length = header;
  if (micro) {
    for (int i = 0; i < channels_; ++i)
      mm::put_servo_status(r.data, mm::servo_status_offset(model_, i),
                           {position(i), ch(i).target, ch(i).speed, ch(i).acceleration});
    r.length += static_cast<std::size_t>(channels_) * mm::kServoStatusBytes;
  }
}

ControlResult MaestroDevice::control(const mm::ControlSetup& s, std::span<const std::uint8_t> out_data) {
  ControlResult r;
  ++stats_.control_requests;
  auto stall = [&] {
    ++stats_.stalls;
    r.stall = true;
    r.length = 0;
    return r;
  };
  if (s.request_type == mm::kRequestTypeOut) {
    switch (s.request) {
      case mm::request::set_target:
        if (s.index >= channels_) return stall();
        ++stats_.set_target;
        set_target(s.index, s.value);
        valid_command();
        return r;
      case mm::request::set_servo_variable: {
        const int c = s.index & 0x7f;
        if ((s.index & ~0xff) != 0 || c >= channels_) return stall();
        if (s.index & 0x80) {
          ++stats_.set_acceleration;
          ch(c).acceleration = static_cast<std::uint8_t>(std::min<int>(s.value, 255));
        } else {
          ++stats_.set_speed;
          ch(c).speed = s.value;
        }
        valid_command();
        return r;
      }
      case mm::request::clear_errors:
        ++stats_.clear_errors;
        errors_ = 0;
        valid_command();
        return r;
      case mm::request::set_parameter: {
        const std::size_t p = s.index & 0xff, bytes = s.index >> 8;
        if (bytes < 1 || bytes > 2 || p + bytes > parameters_.size()) return stall();
        ++stats_.set_parameter;
        parameters_[p] = static_cast<std::uint8_t>(s.value & 0xff);
        if (bytes == 2) parameters_[p + 1] = static_cast<std::uint8_t>(s.value >> 8);
        if (p == mm::parameter::serial_timeout) timeout_units_ = parameters_[p] | (parameters_[p + 1] << 8);
        if (p == mm::parameter::serial_device_number) opt_.device_number = parameters_[p] & 0x7f;
        return r;
      }
      case mm::request::reinitialize:
        go_home();
        since_command_s_ = 0.0;
        return r;
      default: return stall();
    }
  }
  (void)out_data;
  if (s.request_type == mm::kRequestTypeIn) {
    switch (s.request) {
      case mm::request::get_variables:
        ++stats_.get_variables;
        put_variables(r);
        break;
      case mm::request::get_servo_settings:
        if (model_ == mm::Model::micro6) return stall();  // the Micro's servos come with Get Variables
        ++stats_.get_servo_settings;
        for (int i = 0; i < channels_; ++i)
          mm::put_servo_status(r.data, mm::servo_status_offset(model_, i),
                               {position(i), ch(i).target, ch(i).speed, ch(i).acceleration});
        r.length = static_cast<std::size_t>(channels_) * mm::kServoStatusBytes;
        break;
      case mm::request::get_parameter: {
        const std::size_t p = s.index & 0xff;
        if (s.length < 1 || s.length > 2 || p + s.length > parameters_.size()) return stall();
        r.data[0] = parameters_[p];
        r.data[1] = s.length == 2 ? parameters_[p + 1] : 0;
        r.length = s.length;
        break;
      }
      default: return stall();
    }
    r.length = std::min<std::size_t>(r.length, s.length);
    return r;
  }
  return stall();
}

std::size_t MaestroDevice::data_bytes(std::uint8_t cmd) const {
  switch (cmd) {
    case mm::command::set_target:
    case mm::command::set_speed:
    case mm::command::set_acceleration: return 3;
    case mm::command::get_position: return 1;
    case mm::command::get_moving_state:
    case mm::command::get_errors:
    case mm::command::go_home: return 0;
    case mm::command::set_multiple_targets:
      if (model_ == mm::Model::micro6) return kUnknown;  // Minis only (5.e)
      return packet_len_ < 2 ? 1 : 2 + 2 * static_cast<std::size_t>(packet_[1]);
    default: return kUnknown;
  }
}

void MaestroDevice::execute(std::vector<std::uint8_t>& reply) {
  const std::uint8_t* p = packet_.data();
  const std::size_t n = packet_len_;
  packet_len_ = 0;
  if (!for_us_) return;
  ++stats_.serial_commands;
  auto bad = [&] {
    ++stats_.protocol_errors;
    raise(mm::error::serial_protocol);
  };
  auto value14 = [](std::uint8_t lo, std::uint8_t hi) { return static_cast<std::uint16_t>(lo | (hi << 7)); };
  switch (p[0]) {
    case mm::command::set_target:
      if (p[1] >= channels_) return bad();
      ++stats_.set_target;
      set_target(p[1], value14(p[2], p[3]));
      break;
    case mm::command::set_speed:
      if (p[1] >= channels_) return bad();
      ++stats_.set_speed;
      ch(p[1]).speed = value14(p[2], p[3]);
      break;
    case mm::command::set_acceleration:
      if (p[1] >= channels_) return bad();
      ++stats_.set_acceleration;
      ch(p[1]).acceleration = static_cast<std::uint8_t>(std::min<int>(value14(p[2], p[3]), 255));
      break;
    case mm::command::set_multiple_targets: {
      const int count = p[1], first = p[2];
      if (count < 1 || first + count > channels_) return bad();
      ++stats_.set_multiple_targets;
      for (int i = 0; i < count; ++i) set_target(first + i, value14(p[3 + 2 * i], p[4 + 2 * i]));
      break;
    }
    case mm::command::get_position: {
      if (p[1] >= channels_) return bad();
      ++stats_.get_position;
      const std::uint16_t pos = position(p[1]);
      reply.push_back(static_cast<std::uint8_t>(pos & 0xff));
      reply.push_back(static_cast<std::uint8_t>(pos >> 8));
      break;
    }
    case mm::command::get_moving_state: {
      bool moving = false;
      for (int i = 0; i < channels_; ++i) moving = moving || (ch(i).target != 0 && position(i) != ch(i).target);
      reply.push_back(moving ? 1 : 0);
      break;
    }
    case mm::command::get_errors:
      ++stats_.get_errors;
      reply.push_back(static_cast<std::uint8_t>(errors_ & 0xff));
      reply.push_back(static_cast<std::uint8_t>(errors_ >> 8));
      errors_ = 0;  // 5.e: sent, then all the error bits are cleared
      break;
    case mm::command::go_home: go_home(); break;
    default: return bad();
  }
  (void)n;
  valid_command();
}

void MaestroDevice::serial(std::span<const std::uint8_t> in, std::vector<std::uint8_t>& reply) {
  for (const std::uint8_t b : in) {
    const bool is_command = (b & 0x80) != 0;
    if (pololu_stage_ == 1 && !is_command) {  // 0xAA, then the device number
      for_us_ = b == (opt_.device_number & 0x7f);
      pololu_stage_ = 2;
      continue;
    }
    if (pololu_stage_ == 2 && !is_command) {  // then the command with its MSB cleared
      pololu_stage_ = 0;
      packet_[0] = static_cast<std::uint8_t>(b | 0x80);
      packet_len_ = 1;
      if (data_bytes(packet_[0]) == kUnknown) {
        packet_len_ = 0;
        if (for_us_) {
          ++stats_.protocol_errors;
          raise(mm::error::serial_protocol);
        }
      } else if (data_bytes(packet_[0]) == 0) {
        execute(reply);
      }
      continue;
    }
    if (is_command) {
      // A command byte inside an unfinished packet interrupts it: a protocol error (4.e).
      if ((packet_len_ > 0 || pololu_stage_ == 2) && for_us_) {
        ++stats_.protocol_errors;
        raise(mm::error::serial_protocol);
      }
      packet_len_ = 0;
      pololu_stage_ = 0;
      for_us_ = true;
      if (b == mm::command::pololu) {
        pololu_stage_ = 1;  // also the baud-rate indication byte; harmless here
        continue;
      }
      packet_[0] = b;
      packet_len_ = 1;
      const std::size_t need = data_bytes(b);
      if (need == kUnknown) {
        packet_len_ = 0;
        ++stats_.protocol_errors;
        raise(mm::error::serial_protocol);
      } else if (need == 0) {
        execute(reply);
      }
      continue;
    }
    pololu_stage_ = 0;
    if (packet_len_ == 0) {  // a data byte with no command
      if (for_us_) {
        ++stats_.protocol_errors;
        raise(mm::error::serial_protocol);
      }
      continue;
    }
    if (packet_len_ >= packet_.size()) {  // cannot happen with a 7-bit count; guards the buffer
      packet_len_ = 0;
      continue;
    }
    packet_[packet_len_++] = b;
    if (packet_len_ == 1 + data_bytes(packet_[0])) execute(reply);
  }
}

}  // namespace papilio::sim
