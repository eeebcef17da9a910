// The simulated PM100-class meter as a USB device (pm100_device.hpp): the USBTMC device side
// (bulk headers, reply framing and its faults, class requests) around the SCPI interpreter.
#include "gonio/sim/pm100_device.hpp"

#include <algorithm>

#include "gonio/drivers/usbtmc.hpp"

namespace gonio::sim {

using namespace drivers::usbtmc;

SimulatedPm100::SimulatedPm100(Pm100SimConfig config, std::shared_ptr<OpticalBench> bench,
                               std::shared_ptr<drivers::Clock> clock)
    : config_(std::move(config)),
      bench_(std::move(bench)),
      physics_(config_, bench_, clock),
      scpi_(config_, physics_) {
  if (!bench_) throw Error("simulated power meter: no optical bench");
  if (!clock) throw Error("simulated power meter: no clock");
  if (config_.channels < 1 || config_.channels > 8)
    throw Error("simulated power meter: 1 to 8 channels");
  if (config_.ranges_w.empty() || !std::is_sorted(config_.ranges_w.begin(), config_.ranges_w.end()))
    throw Error("simulated power meter: ranges must be given in ascending order");
  name_ = device_label(config_.identity, "simulated power meter");
  reset_state();
}

void SimulatedPm100::reset_state() {
  physics_.reset();
  scpi_.reset();
  reset_transfers();
}

// The USBTMC side: no message being received, no request pending, no reply being sent.
void SimulatedPm100::reset_transfers() {
  input_.clear();
  input_overflow_ = false;
  pending_.reset();
  in_transfer_.clear();
  in_offset_ = 0;
}

drivers::UsbIdentity SimulatedPm100::identity() const {
  return config_.identity;
}
drivers::UsbEndpoints SimulatedPm100::endpoints() const {
  return config_.endpoints;
}

void SimulatedPm100::reconnect() {
  std::lock_guard lock(mutex_);
  disconnected_ = false;
  reset_state();
}

bool SimulatedPm100::disconnected() const {
  std::lock_guard lock(mutex_);
  return disconnected_;
}

void SimulatedPm100::set_faults(Pm100SimFaults faults) {
  std::lock_guard lock(mutex_);
  config_.faults = std::move(faults);
}

Pm100SimStats SimulatedPm100::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

double SimulatedPm100::wavelength(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.wavelength(static_cast<std::size_t>(channel));
}
int SimulatedPm100::averaging(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.averaging(static_cast<std::size_t>(channel));
}
bool SimulatedPm100::auto_range(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.auto_range(static_cast<std::size_t>(channel));
}
double SimulatedPm100::range(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.range(static_cast<std::size_t>(channel));
}
double SimulatedPm100::zero_offset(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.zero_offset(static_cast<std::size_t>(channel));
}
double SimulatedPm100::expected_reading(int channel) const {
  std::lock_guard lock(mutex_);
  return physics_.expected_reading(static_cast<std::size_t>(channel));
}

void SimulatedPm100::count_transfer() {
  if (disconnected_)
    throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected,
                               name_ + " is disconnected");
  ++stats_.transfers;
  if (config_.faults.disconnect_at_transfer != 0 &&
      stats_.transfers == config_.faults.disconnect_at_transfer) {
    disconnected_ = true;
    throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected,
                               name_ + " was disconnected");
  }
}

// ---- USBTMC device side -------------------------------------------------------------------

void SimulatedPm100::bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (endpoint != config_.endpoints.bulk_out)
    throw drivers::DeviceError(drivers::DeviceError::Kind::Protocol,
                               name_ + ": no bulk OUT endpoint " + std::to_string(endpoint));
  BulkOutHeader h;
  try {
    h = decode_bulk_out_header(data, name_);
  } catch (const drivers::DeviceError&) {
    // A real meter stalls the endpoint; the host sees the transfer fail.
    ++stats_.malformed;
    throw;
  }
  switch (h.msg_id) {
    case kDevDepMsgOut: {
      last_out_tag_ = h.tag;
      const auto payload = dev_dep_msg_out_payload(data, h);
      if (input_.size() + payload.size() > config_.max_input) {
        input_overflow_ = true;
      } else {
        input_.append(reinterpret_cast<const char*>(payload.data()), payload.size());
      }
      if (h.eom()) {
        if (input_overflow_) {
          scpi_.input_overrun();
        } else {
          ++stats_.messages;
          scpi_.execute_message(input_);
          if (scpi_.take_reset_request()) reset_transfers();
        }
        input_.clear();
        input_overflow_ = false;
      }
      break;
    }
    case kRequestDevDepMsgIn: {
      ++stats_.requests_in;
      PendingRequest req;
      req.tag = h.tag;
      req.max_size = h.transfer_size;
      for (const auto& [k, fault] : config_.faults.replies)
        if (k == stats_.requests_in) req.fault = fault;
      pending_ = req;
      in_transfer_.clear();
      in_offset_ = 0;
      last_in_tag_ = h.tag;
      break;
    }
    default:  // TRIGGER: a measurement on every channel, like INIT
      scpi_.trigger();
      break;
  }
}

std::optional<std::vector<std::uint8_t>> SimulatedPm100::bulk_in(std::uint8_t endpoint,
                                                                 std::size_t max_length) {
  std::lock_guard lock(mutex_);
  if (disconnected_)
    throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected,
                               name_ + " is disconnected");
  if (endpoint != config_.endpoints.bulk_in)
    throw drivers::DeviceError(drivers::DeviceError::Kind::Protocol,
                               name_ + ": no bulk IN endpoint " + std::to_string(endpoint));
  if (in_offset_ >= in_transfer_.size()) {
    in_transfer_.clear();
    in_offset_ = 0;
    std::string& output = scpi_.output();
    if (!pending_ || output.empty()) return std::nullopt;
    if (pending_->fault == ReplyFault::NoReply) return std::nullopt;  // hung until aborted
    const PendingRequest req = *pending_;
    std::size_t n = std::min<std::size_t>(req.max_size, output.size());
    if (config_.max_reply_data > 0) n = std::min(n, config_.max_reply_data);
    const bool eom = n == output.size();
    std::string data = output.substr(0, n);
    output.erase(0, n);
    if (req.fault == ReplyFault::Garbage) data = std::string("#garbage") + (eom ? "\n" : "");
    encode_dev_dep_msg_in(
        req.tag, std::span(reinterpret_cast<const std::uint8_t*>(data.data()), data.size()), eom,
        in_transfer_);
    if (req.fault) {
      switch (*req.fault) {
        case ReplyFault::WrongTag: {
          const std::uint8_t other = req.tag == 255 ? 1 : static_cast<std::uint8_t>(req.tag + 1);
          in_transfer_[1] = other;
          in_transfer_[2] = static_cast<std::uint8_t>(~other);
          break;
        }
        case ReplyFault::WrongMsgId:
          in_transfer_[0] = kDevDepMsgOut;
          break;
        case ReplyFault::OversizeTransfer: {
          const std::uint32_t size = req.max_size + 64;
          for (int b = 0; b < 4; ++b)
            in_transfer_[4 + b] = static_cast<std::uint8_t>(size >> (8 * b));
          break;
        }
        case ReplyFault::Truncated: {
          // Announce the full length but cut the data short.
          const std::size_t keep = kHeaderSize + data.size() / 2;
          in_transfer_.resize(std::max<std::size_t>(keep, kHeaderSize + 1) - 1);
          break;
        }
        default:
          break;
      }
    }
    pending_.reset();
  }
  const std::size_t chunk = std::min(max_length, in_transfer_.size() - in_offset_);
  std::vector<std::uint8_t> out(
      in_transfer_.begin() + static_cast<std::ptrdiff_t>(in_offset_),
      in_transfer_.begin() + static_cast<std::ptrdiff_t>(in_offset_ + chunk));
  in_offset_ += chunk;
  count_transfer();
  return out;
}

std::optional<std::size_t> SimulatedPm100::control(std::uint8_t request_type, std::uint8_t request,
                                                   std::uint16_t value, std::uint16_t index,
                                                   std::span<std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (request_type != kRequestTypeInterface && request_type != kRequestTypeEndpoint)
    return std::nullopt;
  const bool to_endpoint = request_type == kRequestTypeEndpoint;
  auto reply = [&](std::initializer_list<std::uint8_t> bytes) -> std::optional<std::size_t> {
    if (data.size() < bytes.size()) return std::nullopt;
    std::copy(bytes.begin(), bytes.end(), data.begin());
    return bytes.size();
  };
  switch (request) {
    case kInitiateAbortBulkOut: {
      if (!to_endpoint || index != config_.endpoints.bulk_out) return std::nullopt;
      ++stats_.aborts_out;
      const auto tag = static_cast<std::uint8_t>(value);
      if (tag != last_out_tag_) return reply({kStatusTransferNotInProgress, last_out_tag_});
      input_.clear();
      input_overflow_ = false;
      return reply({kStatusSuccess, tag});
    }
    case kCheckAbortBulkOutStatus:
      if (!to_endpoint || index != config_.endpoints.bulk_out) return std::nullopt;
      return reply({kStatusSuccess, 0, 0, 0, 0, 0, 0, 0});
    case kInitiateAbortBulkIn: {
      if (!to_endpoint || index != config_.endpoints.bulk_in) return std::nullopt;
      ++stats_.aborts_in;
      const auto tag = static_cast<std::uint8_t>(value);
      const bool in_progress = pending_ || in_offset_ < in_transfer_.size();
      if (!in_progress) return reply({kStatusFailed, tag});
      if (tag != last_in_tag_) return reply({kStatusTransferNotInProgress, last_in_tag_});
      pending_.reset();
      in_transfer_.clear();
      in_offset_ = 0;
      scpi_.output().clear();
      return reply({kStatusSuccess, tag});
    }
    case kCheckAbortBulkInStatus:
      if (!to_endpoint || index != config_.endpoints.bulk_in) return std::nullopt;
      return reply({kStatusSuccess, 0, 0, 0, 0, 0, 0, 0});
    case kInitiateClear:
      if (to_endpoint) return std::nullopt;
      ++stats_.clears;
      reset_transfers();
      scpi_.output().clear();
      return reply({kStatusSuccess});
    case kCheckClearStatus:
      if (to_endpoint) return std::nullopt;
      return reply({kStatusSuccess, 0});
    case kGetCapabilities: {
      if (to_endpoint || data.size() < kCapabilitiesLength) return std::nullopt;
      ++stats_.capabilities;
      Capabilities caps;
      caps.bcd_usbtmc = 0x0100;
      caps.indicator_pulse = true;
      caps.term_char = false;
      caps.bcd_usb488 = 0x0100;
      caps.usb488_interface = true;
      caps.usb488_ren_control = true;
      caps.usb488_trigger = true;
      caps.scpi = true;
      caps.sr1 = caps.rl1 = caps.dt1 = true;
      const auto bytes = encode_capabilities(caps);
      std::copy(bytes.begin(), bytes.end(), data.begin());
      return bytes.size();
    }
    case kIndicatorPulse:
      return reply({kStatusSuccess});
    case kReadStatusByte: {
      // Bit 4 (MAV) when output is queued, bit 2 when the error queue is not empty.
      const auto stb = static_cast<std::uint8_t>((scpi_.output().empty() ? 0 : 0x10) |
                                                 (scpi_.has_errors() ? 0x04 : 0));
      return reply({kStatusSuccess, static_cast<std::uint8_t>(value), stb});
    }
    case kRenControl:
    case kGoToLocal:
    case kLocalLockout:
      return reply({kStatusSuccess});
    default:
      return std::nullopt;
  }
}

}  // namespace gonio::sim
