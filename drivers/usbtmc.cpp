// USBTMC bulk headers and class-request payloads as pure functions over bytes. Everything read
// from a device is length-checked before use; failures are DeviceError(Protocol) naming the device.
#include <algorithm>
#include <cstdio>
#include <string>

#include "gonio/drivers/usbtmc.hpp"

namespace gonio::drivers::usbtmc {
namespace {

[[noreturn]] void protocol_error(std::string_view device, const std::string& what) {
  throw DeviceError(DeviceError::Kind::Protocol, std::string(device) + ": " + what);
}

std::uint32_t read_u32(std::span<const std::uint8_t> b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at]) | static_cast<std::uint32_t>(b[at + 1]) << 8 |
         static_cast<std::uint32_t>(b[at + 2]) << 16 | static_cast<std::uint32_t>(b[at + 3]) << 24;
}

void put_u32(std::uint8_t* p, std::uint32_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
  p[2] = static_cast<std::uint8_t>(v >> 16);
  p[3] = static_cast<std::uint8_t>(v >> 24);
}

void put_header(std::uint8_t* h, std::uint8_t msg_id, std::uint8_t tag, std::uint32_t size,
                std::uint8_t attributes, std::uint8_t term_char) {
  h[0] = msg_id;
  h[1] = tag;
  h[2] = static_cast<std::uint8_t>(~tag);
  h[3] = 0;
  put_u32(h + 4, size);
  h[8] = attributes;
  h[9] = term_char;
  h[10] = 0;
  h[11] = 0;
}

void append_transfer(std::uint8_t msg_id, std::uint8_t tag, std::span<const std::uint8_t> data,
                     bool eom, std::vector<std::uint8_t>& out) {
  if (data.size() > 0xFFFFFFFFu) throw Error("USBTMC transfer larger than 4 GiB");
  const std::size_t start = out.size();
  out.resize(start + kHeaderSize + data.size() + padding_for(data.size()), 0);
  put_header(out.data() + start, msg_id, tag, static_cast<std::uint32_t>(data.size()),
             eom ? kAttrEom : 0, 0);
  if (!data.empty()) std::copy(data.begin(), data.end(), out.begin() + start + kHeaderSize);
}

std::string hex2(unsigned v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02x", v & 0xFFu);
  return buf;
}

}  // namespace

void encode_dev_dep_msg_out(std::uint8_t tag, std::span<const std::uint8_t> payload, bool eom,
                            std::vector<std::uint8_t>& out) {
  append_transfer(kDevDepMsgOut, tag, payload, eom, out);
}

std::vector<std::uint8_t> encode_dev_dep_msg_out(std::uint8_t tag,
                                                 std::span<const std::uint8_t> payload, bool eom) {
  std::vector<std::uint8_t> out;
  encode_dev_dep_msg_out(tag, payload, eom, out);
  return out;
}

std::array<std::uint8_t, kHeaderSize> encode_request_dev_dep_msg_in(
    std::uint8_t tag, std::uint32_t max_size, std::optional<std::uint8_t> term_char) {
  std::array<std::uint8_t, kHeaderSize> h{};
  put_header(h.data(), kRequestDevDepMsgIn, tag, max_size, term_char ? kAttrTermChar : 0,
             term_char.value_or(0));
  return h;
}

void encode_dev_dep_msg_in(std::uint8_t tag, std::span<const std::uint8_t> data, bool eom,
                           std::vector<std::uint8_t>& out) {
  append_transfer(kDevDepMsgIn, tag, data, eom, out);
}

BulkOutHeader decode_bulk_out_header(std::span<const std::uint8_t> transfer,
                                     std::string_view device) {
  if (transfer.size() < kHeaderSize)
    protocol_error(device, "bulk OUT transfer of " + std::to_string(transfer.size()) +
                               " bytes is shorter than the 12-byte header");
  BulkOutHeader h;
  h.msg_id = transfer[0];
  h.tag = transfer[1];
  if (h.msg_id != kDevDepMsgOut && h.msg_id != kRequestDevDepMsgIn && h.msg_id != kTrigger)
    protocol_error(device, "unknown bulk OUT MsgID " + std::to_string(h.msg_id));
  if (h.tag == 0) protocol_error(device, "bulk OUT header with bTag 0");
  if (transfer[2] != static_cast<std::uint8_t>(~h.tag))
    protocol_error(device, "bulk OUT header bTagInverse " + hex2(transfer[2]) +
                               " does not match bTag " + hex2(h.tag));
  if (transfer[3] != 0) protocol_error(device, "bulk OUT header reserved byte 3 is not zero");
  h.transfer_size = read_u32(transfer, 4);
  h.attributes = transfer[8];
  h.term_char = transfer[9];
  if (h.msg_id == kDevDepMsgOut) {
    const std::size_t available = transfer.size() - kHeaderSize;
    if (h.transfer_size > available)
      protocol_error(device, "DEV_DEP_MSG_OUT TransferSize " + std::to_string(h.transfer_size) +
                                 " exceeds the " + std::to_string(available) + " bytes received");
    if (available - h.transfer_size > 3)
      protocol_error(device, "DEV_DEP_MSG_OUT carries " +
                                 std::to_string(available - h.transfer_size) +
                                 " bytes after its data (at most 3 padding bytes allowed)");
  }
  return h;
}

std::span<const std::uint8_t> dev_dep_msg_out_payload(std::span<const std::uint8_t> transfer,
                                                      const BulkOutHeader& header) {
  return transfer.subspan(kHeaderSize, header.transfer_size);
}

ReplyHeader decode_reply_header(std::span<const std::uint8_t> transfer, std::uint8_t expected_tag,
                                std::uint32_t requested, std::string_view device) {
  if (transfer.size() < kHeaderSize)
    protocol_error(device, "reply of " + std::to_string(transfer.size()) +
                               " bytes is shorter than the 12-byte USBTMC header");
  if (transfer[0] != kDevDepMsgIn)
    protocol_error(device,
                   "reply MsgID " + std::to_string(transfer[0]) + " is not DEV_DEP_MSG_IN (2)");
  if (transfer[1] != expected_tag)
    protocol_error(device, "reply bTag " + std::to_string(transfer[1]) +
                               " does not match request bTag " + std::to_string(expected_tag));
  if (transfer[2] != static_cast<std::uint8_t>(~expected_tag))
    protocol_error(device, "reply bTagInverse " + hex2(transfer[2]) + " does not match bTag " +
                               hex2(expected_tag));
  ReplyHeader h;
  h.tag = transfer[1];
  h.transfer_size = read_u32(transfer, 4);
  h.attributes = transfer[8];
  if (h.transfer_size > requested)
    protocol_error(device, "reply TransferSize " + std::to_string(h.transfer_size) +
                               " is larger than the " + std::to_string(requested) +
                               " bytes requested");
  return h;
}

std::span<const std::uint8_t> decode_reply(std::span<const std::uint8_t> transfer,
                                           std::uint8_t expected_tag, std::uint32_t requested,
                                           std::string_view device, ReplyHeader* header) {
  const ReplyHeader h = decode_reply_header(transfer, expected_tag, requested, device);
  const std::size_t available = transfer.size() - kHeaderSize;
  if (h.transfer_size > available)
    protocol_error(device, "reply TransferSize " + std::to_string(h.transfer_size) +
                               " is larger than the " + std::to_string(available) +
                               " data bytes received (truncated reply)");
  if (available - h.transfer_size > 3)
    protocol_error(device, "reply carries " + std::to_string(available - h.transfer_size) +
                               " bytes after its data (at most 3 padding bytes allowed)");
  if (header) *header = h;
  return transfer.subspan(kHeaderSize, h.transfer_size);
}

bool ReplyAssembler::add(std::span<const std::uint8_t> transfer, std::uint8_t expected_tag,
                         std::uint32_t requested) {
  if (complete_) protocol_error(device_, "reply transfer after the end of the message");
  ReplyHeader h;
  const auto data = decode_reply(transfer, expected_tag, requested, device_, &h);
  if (data.size() > max_total_ - data_.size())
    protocol_error(device_,
                   "reply message exceeds the " + std::to_string(max_total_) + "-byte limit");
  data_.insert(data_.end(), data.begin(), data.end());
  complete_ = h.eom();
  return complete_;
}

Capabilities parse_capabilities(std::span<const std::uint8_t> reply, std::string_view device) {
  if (reply.size() < kCapabilitiesLength)
    protocol_error(device, "GET_CAPABILITIES answer of " + std::to_string(reply.size()) +
                               " bytes (expected 24)");
  if (reply[0] != kStatusSuccess)
    protocol_error(device, "GET_CAPABILITIES failed with status " + hex2(reply[0]));
  Capabilities c;
  c.bcd_usbtmc = static_cast<std::uint16_t>(reply[2] | reply[3] << 8);
  c.listen_only = (reply[4] & 0x01) != 0;
  c.talk_only = (reply[4] & 0x02) != 0;
  c.indicator_pulse = (reply[4] & 0x04) != 0;
  c.term_char = (reply[5] & 0x01) != 0;
  c.bcd_usb488 = static_cast<std::uint16_t>(reply[12] | reply[13] << 8);
  c.usb488_trigger = (reply[14] & 0x01) != 0;
  c.usb488_ren_control = (reply[14] & 0x02) != 0;
  c.usb488_interface = (reply[14] & 0x04) != 0;
  c.dt1 = (reply[15] & 0x01) != 0;
  c.rl1 = (reply[15] & 0x02) != 0;
  c.sr1 = (reply[15] & 0x04) != 0;
  c.scpi = (reply[15] & 0x08) != 0;
  return c;
}

std::array<std::uint8_t, kCapabilitiesLength> encode_capabilities(const Capabilities& c) {
  std::array<std::uint8_t, kCapabilitiesLength> r{};
  r[0] = kStatusSuccess;
  r[2] = static_cast<std::uint8_t>(c.bcd_usbtmc);
  r[3] = static_cast<std::uint8_t>(c.bcd_usbtmc >> 8);
  r[4] = static_cast<std::uint8_t>((c.listen_only ? 0x01 : 0) | (c.talk_only ? 0x02 : 0) |
                                   (c.indicator_pulse ? 0x04 : 0));
  r[5] = c.term_char ? 0x01 : 0;
  r[12] = static_cast<std::uint8_t>(c.bcd_usb488);
  r[13] = static_cast<std::uint8_t>(c.bcd_usb488 >> 8);
  r[14] =
      static_cast<std::uint8_t>((c.usb488_trigger ? 0x01 : 0) | (c.usb488_ren_control ? 0x02 : 0) |
                                (c.usb488_interface ? 0x04 : 0));
  r[15] = static_cast<std::uint8_t>((c.dt1 ? 0x01 : 0) | (c.rl1 ? 0x02 : 0) | (c.sr1 ? 0x04 : 0) |
                                    (c.scpi ? 0x08 : 0));
  return r;
}

std::string device_label(const UsbIdentity& id, std::string_view kind) {
  char ids[16];
  std::snprintf(ids, sizeof ids, "%04x:%04x", id.vid, id.pid);
  std::string s(kind);
  s += ' ';
  s += ids;
  if (!id.serial.empty()) s += " serial " + id.serial;
  return s;
}

}  // namespace gonio::drivers::usbtmc
