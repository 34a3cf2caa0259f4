#include "papilio/sim/mcp2221_model.hpp"

#include <algorithm>
#include <cmath>

namespace papilio::sim {

namespace mcp2221 {

std::uint8_t divider_for(double hz) {
  const long d = std::lround(kClockHz / std::max(hz, 1.0)) - 3;
  return static_cast<std::uint8_t>(std::clamp<long>(d, 0, 255));
}

bool is_timeout_state(std::uint8_t s) {
  return s == kStateStartTimeout || s == kStateAddressTimeout || s == kStateWriteDataTimeout || s == kStateStopTimeout;
}

}  // namespace mcp2221

using namespace mcp2221;

namespace {
// How long a hung transfer holds the engine before it gives up (the chip's own I2C timeout).
constexpr double kHangUs = 5000.0;
}  // namespace

Mcp2221Model::Mcp2221Model() = default;

void Mcp2221Model::attach(I2cTarget& target) { targets_.push_back(&target); }

void Mcp2221Model::detach_all() {
  targets_.clear();
  held_ = nullptr;
  active_ = nullptr;
}

double Mcp2221Model::i2c_speed_hz() const { return kClockHz / (static_cast<double>(divider_) + 3.0); }

double Mcp2221Model::byte_time_us() const { return 9.0 / i2c_speed_hz() * 1e6; }  // 8 bits + ACK

I2cTarget* Mcp2221Model::find(std::uint8_t address7, bool read) {
  I2cTarget* found = nullptr;
  // Every target sees the START; only the one with that address answers.
  for (I2cTarget* t : targets_)
    if (t->start(address7, read) && !found) found = t;
  return found;
}

std::optional<Mcp2221Model::Reply> Mcp2221Model::handle(std::span<const std::uint8_t> report) {
  std::array<std::uint8_t, kReportSize> r{};
  std::copy_n(report.begin(), std::min(report.size(), kReportSize), r.begin());
  ++stats_.reports;
  switch (r[0]) {
    case kStatusSetParameters: return status(r);
    case kI2cWrite:
    case kI2cWriteRepeatedStart:
    case kI2cWriteNoStop: return write(r);
    case kI2cRead:
    case kI2cReadRepeatedStart: return read(r);
    case kGetI2cData: return get_data();
    default: return std::nullopt;
  }
}

Mcp2221Model::Reply Mcp2221Model::status(std::span<const std::uint8_t> r) {
  Reply out{};
  out[0] = kStatusSetParameters;
  out[1] = kOk;
  if (r[2] == kCancelTransfer) {
    if (phase_ != Phase::idle || held_) {
      // The engine drops the transfer and releases the bus (a STOP for whoever was addressed).
      if (active_) active_->stop();
      else if (held_) held_->stop();
      active_ = held_ = nullptr;
      phase_ = Phase::idle;
      state_ = kStateIdle;
      ack_failed_ = false;
      buffer_.clear();
      out[2] = kCancelMarked;
      ++stats_.cancels;
    } else {
      out[2] = kCancelAlreadyIdle;
    }
  }
  if (r[3] == kSetSpeed) {
    if (phase_ == Phase::collecting || phase_ == Phase::transferring) {
      out[3] = kSpeedNotSet;
    } else {
      divider_ = r[4];
      out[3] = kSpeedSet;
      out[4] = divider_;
      ++stats_.speed_changes;
    }
  }
  out[kStatusState] = state_;
  out[kStatusRequestedLo] = static_cast<std::uint8_t>(requested_ & 0xFF);
  out[kStatusRequestedLo + 1] = static_cast<std::uint8_t>(requested_ >> 8);
  std::uint16_t done = transferred_;
  if (phase_ == Phase::transferring && !hang_) {
    // Bytes go out one byte time apiece after the address byte.
    const double elapsed = now_us_ - started_us_;
    const long n = static_cast<long>(elapsed / byte_time_us()) - 1;
    done = static_cast<std::uint16_t>(std::clamp<long>(n, 0, transferred_));
  }
  out[kStatusTransferredLo] = static_cast<std::uint8_t>(done & 0xFF);
  out[kStatusTransferredLo + 1] = static_cast<std::uint8_t>(done >> 8);
  out[kStatusBufferCount] =
      static_cast<std::uint8_t>(std::min<std::size_t>(buffer_.size() - std::min(buffer_.size(), fetched_), 255));
  out[kStatusDivider] = divider_;
  out[kStatusAddressLo] = address8_;
  out[kStatusAck] = ack_failed_ ? kAckFailMask : 0;
  out[kStatusScl] = hang_ && phase_ == Phase::transferring ? 0 : 1;  // a hung target holds SCL low
  out[kStatusSda] = 1;
  out[kStatusReadPending] = phase_ == Phase::done_read ? 1 : 0;
  return out;
}

Mcp2221Model::Reply Mcp2221Model::write(std::span<const std::uint8_t> r) {
  Reply out{};
  out[0] = r[0];
  out[2] = state_;
  const bool more = phase_ == Phase::collecting && r[0] == command_;
  if (inject_busy_ > 0 || (phase_ != Phase::idle && !more)) {
    if (inject_busy_ > 0) --inject_busy_;
    out[1] = kBusy;
    ++stats_.busy_replies;
    return out;
  }
  if (!more) {
    begin(r);
    phase_ = Phase::collecting;
  }
  const std::size_t n = std::min<std::size_t>(kMaxChunk, requested_ - buffer_.size());
  buffer_.insert(buffer_.end(), r.begin() + 4, r.begin() + 4 + static_cast<std::ptrdiff_t>(n));
  // The chip collects the whole transfer from the host, then sends it (hid-mcp2221.c: "it first
  // collect all the data from host and then send to i2c slave device").
  if (buffer_.size() >= requested_) start_transfer();
  out[1] = kOk;
  return out;
}

void Mcp2221Model::begin(std::span<const std::uint8_t> r) {
  command_ = r[0];
  requested_ = static_cast<std::uint16_t>(r[1] | (r[2] << 8));  // bytes 1-2: the length (Table 3-20)
  address8_ = r[3];                                             // byte 3: the 8-bit address
  buffer_.clear();
  fetched_ = 0;
  transferred_ = 0;
  ack_failed_ = false;
}

Mcp2221Model::Reply Mcp2221Model::read(std::span<const std::uint8_t> r) {
  Reply out{};
  out[0] = r[0];
  out[2] = state_;
  if (inject_busy_ > 0 || phase_ != Phase::idle) {
    if (inject_busy_ > 0) --inject_busy_;
    out[1] = kBusy;
    ++stats_.busy_replies;
    return out;
  }
  begin(r);
  start_transfer();
  out[1] = kOk;
  return out;
}

Mcp2221Model::Reply Mcp2221Model::get_data() {
  Reply out{};
  out[0] = kGetI2cData;
  out[2] = state_;
  if (phase_ != Phase::done_read) {
    out[1] = kGetDataError;
    out[3] = kGetDataErrorCount;
    return out;
  }
  const std::size_t n = std::min(kMaxChunk, buffer_.size() - fetched_);
  out[1] = kOk;
  out[3] = static_cast<std::uint8_t>(n);
  std::copy_n(buffer_.begin() + static_cast<std::ptrdiff_t>(fetched_), n, out.begin() + 4);
  fetched_ += n;
  if (fetched_ >= buffer_.size()) {
    phase_ = Phase::idle;
    state_ = kStateIdle;
  }
  return out;
}

void Mcp2221Model::start_transfer() {
  const bool reading = (address8_ & 1) != 0 || command_ == kI2cRead || command_ == kI2cReadRepeatedStart;
  const auto address7 = static_cast<std::uint8_t>(address8_ >> 1);
  phase_ = Phase::transferring;
  state_ = kStateTransferring;
  started_us_ = now_us_;
  hang_ = false;
  nacked_ = false;
  active_ = nullptr;
  held_ = nullptr;  // a new START or repeated START ends what a no-STOP write held
  if (inject_timeout_ > 0) {
    --inject_timeout_;
    hang_ = true;
    busy_until_us_ = now_us_ + kHangUs;
    return;
  }
  I2cTarget* t = inject_nack_ > 0 ? nullptr : find(address7, reading);
  if (inject_nack_ > 0) --inject_nack_;
  busy_until_us_ = now_us_ + byte_time_us();  // the address byte
  if (!t) {
    nacked_ = true;
    return;
  }
  active_ = t;
  std::size_t done = 0;
  if (reading) {
    buffer_.resize(requested_);
    for (auto& b : buffer_) b = t->read();
    done = requested_;
  } else {
    for (; done < requested_; ++done)
      if (!t->write(buffer_[done])) {
        nacked_ = true;  // the target refused a data byte: the engine stops there
        ++done;
        break;
      }
  }
  transferred_ = static_cast<std::uint16_t>(done);
  busy_until_us_ += static_cast<double>(done) * byte_time_us();
}

void Mcp2221Model::finish_transfer() {
  if (hang_) {
    state_ = kStateWriteDataTimeout;
    phase_ = Phase::failed;
    ++stats_.timeouts;
    return;
  }
  if (nacked_) {
    if (active_) active_->stop();
    active_ = nullptr;
    state_ = kStateAddressNack;
    ack_failed_ = true;
    phase_ = Phase::failed;
    ++stats_.nacks;
    return;
  }
  ++stats_.transfers_ok;
  const bool reading = (address8_ & 1) != 0 || command_ == kI2cRead || command_ == kI2cReadRepeatedStart;
  if (command_ == kI2cWriteNoStop) {
    held_ = active_;  // no STOP: the bus stays with this target for a repeated START
  } else if (active_) {
    active_->stop();
  }
  active_ = nullptr;
  if (reading) {
    state_ = kStateReadComplete;
    phase_ = Phase::done_read;
    fetched_ = 0;
  } else {
    state_ = kStateIdle;
    phase_ = Phase::idle;
  }
}

void Mcp2221Model::advance_us(double us) {
  now_us_ += us;
  if (phase_ == Phase::transferring && now_us_ >= busy_until_us_) finish_transfer();
}

}  // namespace papilio::sim
