// A USBTMC instrument over a UsbTransport: messages out as DEV_DEP_MSG_OUT transfers, replies
// requested with REQUEST_DEV_DEP_MSG_IN and assembled until EOM, and the class-request recovery
// (abort the pending bulk transfer, or a full device clear) after a timeout or a malformed reply.
#include <algorithm>
#include <thread>

#include "gonio/drivers/usbtmc_device.hpp"

namespace gonio::drivers {

using namespace usbtmc;

namespace {

bool is_timeout(const DeviceError& e) {
  return e.kind() == DeviceError::Kind::Timeout;
}

// Sends one bulk OUT transfer; on a timeout, aborts it with `abort` (whose own failure is not the
// error worth reporting) and throws a Timeout whose message is `timed_out`.
template <class Abort>
void bulk_out_or_abort(UsbTransport& tx, std::uint8_t endpoint, std::span<const std::uint8_t> bytes,
                       std::chrono::milliseconds timeout, Abort&& abort,
                       const std::string& timed_out) {
  try {
    tx.bulk_write(endpoint, bytes, timeout);
  } catch (const DeviceError& e) {
    if (!is_timeout(e)) throw;
    try {
      abort();
    } catch (const DeviceError&) {
    }
    throw DeviceError(DeviceError::Kind::Timeout, timed_out);
  }
}

}  // namespace

UsbtmcDevice::UsbtmcDevice(std::unique_ptr<UsbTransport> transport, UsbtmcOptions options,
                           std::string name)
    : transport_(std::move(transport)),
      options_(options),
      name_(std::move(name)),
      assembler_(options.max_reply, {}) {
  if (!transport_) throw Error("UsbtmcDevice needs an open transport");
  if (name_.empty()) name_ = device_label(transport_->identity());
  if (options_.read_chunk == 0 || options_.read_chunk > (1u << 24))
    throw Error(name_ + ": USBTMC read chunk must be between 1 and 16 MiB");
  if (options_.write_chunk == 0) options_.write_chunk = 4096;
  endpoints_ = transport_->endpoints();
  if (endpoints_.max_packet == 0) endpoints_.max_packet = 64;
  assembler_ = ReplyAssembler(options_.max_reply, name_);
}

void UsbtmcDevice::replace_transport(std::unique_ptr<UsbTransport> transport) {
  if (!transport) throw Error(name_ + ": no transport to replace with");
  transport_ = std::move(transport);
  endpoints_ = tx().endpoints();
  if (endpoints_.max_packet == 0) endpoints_.max_packet = 64;
  assembler_.reset();
}

void UsbtmcDevice::close_transport() {
  transport_.reset();
  assembler_.reset();
}

UsbTransport& UsbtmcDevice::tx() {
  if (!transport_) throw DeviceError(DeviceError::Kind::Disconnected, name_ + " is not open");
  return *transport_;
}

void UsbtmcDevice::fail(const std::string& what) const {
  throw DeviceError(DeviceError::Kind::Protocol, name_ + ": " + what);
}

void UsbtmcDevice::write_message(std::string_view message) {
  write(std::span(reinterpret_cast<const std::uint8_t*>(message.data()), message.size()));
}

std::string UsbtmcDevice::read_message() {
  const auto bytes = read();
  return std::string(bytes.begin(), bytes.end());
}

void UsbtmcDevice::write(std::span<const std::uint8_t> message) {
  std::size_t offset = 0;
  do {
    const std::size_t n = std::min(options_.write_chunk, message.size() - offset);
    const bool eom = offset + n == message.size();
    const std::uint8_t tag = tags_.next();
    out_buffer_.clear();
    encode_dev_dep_msg_out(tag, message.subspan(offset, n), eom, out_buffer_);
    bulk_out_or_abort(
        tx(), endpoints_.bulk_out, out_buffer_, options_.timeout, [&] { abort_bulk_out(tag); },
        name_ + ": the device did not accept a message within " +
            std::to_string(options_.timeout.count()) + " ms (the transfer was aborted)");
    offset += n;
  } while (offset < message.size());
}

std::vector<std::uint8_t> UsbtmcDevice::read() {
  assembler_.reset();
  int empty_transfers = 0;
  try {
    while (!assembler_.complete()) {
      const std::uint8_t tag = tags_.next();
      const auto request =
          encode_request_dev_dep_msg_in(tag, options_.read_chunk, options_.term_char);
      bulk_out_or_abort(
          tx(), endpoints_.bulk_out, request, options_.timeout, [&] { abort_bulk_out(tag); },
          name_ + ": the device did not accept a read request within " +
              std::to_string(options_.timeout.count()) + " ms");
      const std::size_t before = assembler_.data().size();
      read_transfer(tag, options_.read_chunk);
      // A device that keeps sending empty transfers without EOM would never finish the message.
      if (assembler_.data().size() == before && !assembler_.complete() && ++empty_transfers > 8)
        fail("sent empty reply transfers without ending the message");
    }
  } catch (const DeviceError& e) {
    // A malformed reply leaves the bulk pipes in an unknown state: clear the device so the next
    // exchange starts clean, then report the original problem.
    if (e.kind() == DeviceError::Kind::Protocol) {
      try {
        clear();
      } catch (const DeviceError&) {
      }
    }
    throw;
  }
  return assembler_.take();
}

void UsbtmcDevice::read_transfer(std::uint8_t tag, std::uint32_t requested) {
  const std::size_t capacity = kHeaderSize + requested + padding_for(requested);
  if (in_buffer_.size() < capacity) in_buffer_.resize(capacity);
  std::size_t got = 0;
  while (true) {
    std::size_t n = 0;
    try {
      n = tx().bulk_read(endpoints_.bulk_in, std::span(in_buffer_.data() + got, capacity - got),
                         options_.timeout);
    } catch (const DeviceError& e) {
      if (!is_timeout(e)) throw;
      bool aborted = false;
      try {
        aborted = abort_bulk_in(tag);
        if (!aborted) clear();
      } catch (const DeviceError&) {
      }
      throw DeviceError(DeviceError::Kind::Timeout,
                        name_ + ": no reply within " + std::to_string(options_.timeout.count()) +
                            " ms" + (aborted ? " (the pending read was aborted)" : ""));
    }
    if (n > capacity - got) fail("bulk IN returned more bytes than the buffer holds");
    got += n;
    if (got >= kHeaderSize) {
      const ReplyHeader h =
          decode_reply_header(std::span(in_buffer_.data(), got), tag, requested, name_);
      if (got >= kHeaderSize + h.transfer_size) break;
    }
    // A short packet (or a zero-length one) ends the bulk transfer.
    if (n == 0 || n % endpoints_.max_packet != 0 || got == capacity) break;
  }
  assembler_.add(std::span(in_buffer_.data(), got), tag, requested);
}

std::size_t UsbtmcDevice::control_in(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                                     std::uint16_t index, std::span<std::uint8_t> data) {
  const std::size_t n = tx().control(type, request, value, index, data, options_.timeout);
  if (n > data.size()) fail("control transfer returned more bytes than requested");
  return n;
}

bool UsbtmcDevice::abort_bulk_in(std::uint8_t tag) {
  std::array<std::uint8_t, kInitiateAbortLength> initiate{};
  if (control_in(kRequestTypeEndpoint, kInitiateAbortBulkIn, tag, endpoints_.bulk_in, initiate) <
      initiate.size())
    fail("short INITIATE_ABORT_BULK_IN answer");
  if (initiate[0] != kStatusSuccess) return false;
  std::vector<std::uint8_t> drain(endpoints_.max_packet);
  auto drain_in = [&] {
    // Read and drop what the device still had queued, up to a short packet.
    for (int i = 0; i < 1024; ++i) {
      std::size_t n = 0;
      try {
        n = tx().bulk_read(endpoints_.bulk_in, drain, options_.status_poll_interval * 10);
      } catch (const DeviceError& e) {
        if (!is_timeout(e)) throw;
        return;
      }
      if (n < drain.size()) return;
    }
  };
  drain_in();
  std::array<std::uint8_t, kCheckAbortLength> check{};
  for (int poll = 0; poll < options_.max_status_polls; ++poll) {
    if (control_in(kRequestTypeEndpoint, kCheckAbortBulkInStatus, 0, endpoints_.bulk_in, check) <
        check.size())
      fail("short CHECK_ABORT_BULK_IN_STATUS answer");
    if (check[0] != kStatusPending) return check[0] == kStatusSuccess;
    if (check[1] & 0x01) drain_in();
    std::this_thread::sleep_for(options_.status_poll_interval);
  }
  fail("bulk IN abort still pending after " + std::to_string(options_.max_status_polls) +
       " status checks");
}

bool UsbtmcDevice::abort_bulk_out(std::uint8_t tag) {
  std::array<std::uint8_t, kInitiateAbortLength> initiate{};
  if (control_in(kRequestTypeEndpoint, kInitiateAbortBulkOut, tag, endpoints_.bulk_out, initiate) <
      initiate.size())
    fail("short INITIATE_ABORT_BULK_OUT answer");
  if (initiate[0] != kStatusSuccess) return false;
  std::array<std::uint8_t, kCheckAbortLength> check{};
  for (int poll = 0;; ++poll) {
    if (poll == options_.max_status_polls)
      fail("bulk OUT abort still pending after " + std::to_string(options_.max_status_polls) +
           " status checks");
    if (control_in(kRequestTypeEndpoint, kCheckAbortBulkOutStatus, 0, endpoints_.bulk_out, check) <
        check.size())
      fail("short CHECK_ABORT_BULK_OUT_STATUS answer");
    if (check[0] != kStatusPending) break;
    std::this_thread::sleep_for(options_.status_poll_interval);
  }
  tx().clear_halt(endpoints_.bulk_out);
  return check[0] == kStatusSuccess;
}

void UsbtmcDevice::clear() {
  assembler_.reset();
  const auto interface = static_cast<std::uint16_t>(tx().identity().interface_number);
  std::array<std::uint8_t, kInitiateClearLength> initiate{};
  if (control_in(kRequestTypeInterface, kInitiateClear, 0, interface, initiate) < initiate.size())
    fail("short INITIATE_CLEAR answer");
  if (initiate[0] != kStatusSuccess)
    fail("INITIATE_CLEAR refused with status " + std::to_string(initiate[0]));
  std::array<std::uint8_t, kCheckClearLength> check{};
  std::vector<std::uint8_t> drain(endpoints_.max_packet);
  for (int poll = 0;; ++poll) {
    if (poll == options_.max_status_polls)
      fail("device clear still pending after " + std::to_string(options_.max_status_polls) +
           " status checks");
    if (control_in(kRequestTypeInterface, kCheckClearStatus, 0, interface, check) < check.size())
      fail("short CHECK_CLEAR_STATUS answer");
    if (check[0] != kStatusPending) break;
    if (check[1] & 0x01) {
      try {
        tx().bulk_read(endpoints_.bulk_in, drain, options_.status_poll_interval * 10);
      } catch (const DeviceError& e) {
        if (!is_timeout(e)) throw;
      }
    }
    std::this_thread::sleep_for(options_.status_poll_interval);
  }
  if (check[0] != kStatusSuccess)
    fail("device clear failed with status " + std::to_string(check[0]));
  tx().clear_halt(endpoints_.bulk_out);
}

Capabilities UsbtmcDevice::capabilities() {
  std::array<std::uint8_t, kCapabilitiesLength> reply{};
  const auto interface = static_cast<std::uint16_t>(tx().identity().interface_number);
  const std::size_t n = control_in(kRequestTypeInterface, kGetCapabilities, 0, interface, reply);
  return parse_capabilities(std::span(reply.data(), n), name_);
}

}  // namespace gonio::drivers
