// USBTMC (USB Test & Measurement Class) bulk framing and class requests, as pure functions over
// byte spans: the 12-byte bulk headers the host sends (DEV_DEP_MSG_OUT, REQUEST_DEV_DEP_MSG_IN)
// and the device sends back (DEV_DEP_MSG_IN), with every length field checked against the bytes
// actually present. The simulated meter uses the same functions for the device side;
// usbtmc_device.hpp drives an instrument with them.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/drivers/usb.hpp"

namespace gonio::drivers::usbtmc {

inline constexpr std::size_t kHeaderSize = 12;

// MsgID values of the bulk headers.
inline constexpr std::uint8_t kDevDepMsgOut = 1;
inline constexpr std::uint8_t kRequestDevDepMsgIn = 2;
inline constexpr std::uint8_t kDevDepMsgIn = 2;
inline constexpr std::uint8_t kTrigger = 128;

// Attribute bits.
inline constexpr std::uint8_t kAttrEom = 0x01;       // DEV_DEP_MSG_OUT / DEV_DEP_MSG_IN
inline constexpr std::uint8_t kAttrTermChar = 0x02;  // REQUEST_DEV_DEP_MSG_IN

// Class control requests (bmRequestType 0xA1 interface / 0xA2 endpoint, all device-to-host).
inline constexpr std::uint8_t kRequestTypeInterface = 0xA1;
inline constexpr std::uint8_t kRequestTypeEndpoint = 0xA2;
enum Request : std::uint8_t {
  kInitiateAbortBulkOut = 1,
  kCheckAbortBulkOutStatus = 2,
  kInitiateAbortBulkIn = 3,
  kCheckAbortBulkInStatus = 4,
  kInitiateClear = 5,
  kCheckClearStatus = 6,
  kGetCapabilities = 7,
  kIndicatorPulse = 64,
  kReadStatusByte = 128,
  kRenControl = 160,
  kGoToLocal = 161,
  kLocalLockout = 162,
};

// USBTMC_status values returned in byte 0 of the class requests.
enum Status : std::uint8_t {
  kStatusSuccess = 0x01,
  kStatusPending = 0x02,
  kStatusFailed = 0x80,
  kStatusTransferNotInProgress = 0x81,
  kStatusSplitNotInProgress = 0x82,
  kStatusSplitInProgress = 0x83,
};

// Length of the data stage of each class request.
inline constexpr std::size_t kInitiateAbortLength = 2;
inline constexpr std::size_t kCheckAbortLength = 8;
inline constexpr std::size_t kInitiateClearLength = 1;
inline constexpr std::size_t kCheckClearLength = 2;
inline constexpr std::size_t kCapabilitiesLength = 0x18;

// bTag values: 1..255, wrapping past 0.
class TagCounter {
 public:
  explicit TagCounter(std::uint8_t first = 1) : next_(first == 0 ? 1 : first) {}
  std::uint8_t next() {
    const std::uint8_t tag = next_;
    next_ = next_ == 255 ? 1 : static_cast<std::uint8_t>(next_ + 1);
    return tag;
  }
  std::uint8_t peek() const { return next_; }

 private:
  std::uint8_t next_;
};

// Bytes after `n` data bytes needed to reach a multiple of 4.
constexpr std::size_t padding_for(std::size_t n) {
  return (4 - n % 4) % 4;
}

// Host side: one DEV_DEP_MSG_OUT transfer (header, payload, zero padding to a multiple of 4),
// appended to `out`.
void encode_dev_dep_msg_out(std::uint8_t tag, std::span<const std::uint8_t> payload, bool eom,
                            std::vector<std::uint8_t>& out);
std::vector<std::uint8_t> encode_dev_dep_msg_out(std::uint8_t tag,
                                                 std::span<const std::uint8_t> payload, bool eom);

// Host side: REQUEST_DEV_DEP_MSG_IN asking for at most `max_size` bytes.
std::array<std::uint8_t, kHeaderSize> encode_request_dev_dep_msg_in(
    std::uint8_t tag, std::uint32_t max_size, std::optional<std::uint8_t> term_char = {});

// A bulk OUT header as the device sees it.
struct BulkOutHeader {
  std::uint8_t msg_id = 0;
  std::uint8_t tag = 0;
  std::uint32_t transfer_size = 0;
  std::uint8_t attributes = 0;
  std::uint8_t term_char = 0;
  bool eom() const { return (attributes & kAttrEom) != 0; }
  bool term_char_enabled() const { return (attributes & kAttrTermChar) != 0; }
};

// Device side: validates a bulk OUT transfer (header size, known MsgID, bTag / ~bTag, reserved
// bytes, and for DEV_DEP_MSG_OUT a TransferSize that fits in the bytes received). Throws
// DeviceError(Protocol) naming `device`.
BulkOutHeader decode_bulk_out_header(std::span<const std::uint8_t> transfer,
                                     std::string_view device);
// The payload of a validated DEV_DEP_MSG_OUT transfer.
std::span<const std::uint8_t> dev_dep_msg_out_payload(std::span<const std::uint8_t> transfer,
                                                      const BulkOutHeader& header);

// Device side: one DEV_DEP_MSG_IN transfer (header, data, zero padding), appended to `out`.
void encode_dev_dep_msg_in(std::uint8_t tag, std::span<const std::uint8_t> data, bool eom,
                           std::vector<std::uint8_t>& out);

// Header of a DEV_DEP_MSG_IN reply as the host sees it.
struct ReplyHeader {
  std::uint8_t tag = 0;
  std::uint32_t transfer_size = 0;
  std::uint8_t attributes = 0;
  bool eom() const { return (attributes & kAttrEom) != 0; }
};

// Host side: the header of a reply, checked against the request: at least 12 bytes, MsgID 2,
// bTag and ~bTag matching, TransferSize not larger than requested. Does not look at the data.
ReplyHeader decode_reply_header(std::span<const std::uint8_t> transfer, std::uint8_t expected_tag,
                                std::uint32_t requested, std::string_view device);

// Host side: a complete reply transfer: the header checks above plus TransferSize not larger
// than the data bytes received, and at most 3 padding bytes after the data. Returns the data.
std::span<const std::uint8_t> decode_reply(std::span<const std::uint8_t> transfer,
                                           std::uint8_t expected_tag, std::uint32_t requested,
                                           std::string_view device, ReplyHeader* header = nullptr);

// Host side: collects the data of successive reply transfers of one message, bounded in total.
class ReplyAssembler {
 public:
  ReplyAssembler(std::size_t max_total, std::string device)
      : max_total_(max_total), device_(std::move(device)) {}
  // Validates one complete reply transfer (see decode_reply) and appends its data. Returns true
  // once a transfer carried EOM. Throws DeviceError(Protocol) on a bad transfer or when the
  // message would exceed max_total.
  bool add(std::span<const std::uint8_t> transfer, std::uint8_t expected_tag,
           std::uint32_t requested);
  bool complete() const { return complete_; }
  const std::vector<std::uint8_t>& data() const { return data_; }
  std::vector<std::uint8_t> take() { return std::move(data_); }
  void reset() {
    data_.clear();
    complete_ = false;
  }

 private:
  std::size_t max_total_;
  std::string device_;
  std::vector<std::uint8_t> data_;
  bool complete_ = false;
};

// GET_CAPABILITIES reply.
struct Capabilities {
  std::uint16_t bcd_usbtmc = 0;
  bool indicator_pulse = false;  // interface capabilities bit 2
  bool talk_only = false;        // bit 1
  bool listen_only = false;      // bit 0
  bool term_char = false;        // device capabilities bit 0
  // USB488 subclass (zero for a plain USBTMC device).
  std::uint16_t bcd_usb488 = 0;
  bool usb488_trigger = false;                 // byte 14 bit 0
  bool usb488_ren_control = false;             // byte 14 bit 1
  bool usb488_interface = false;               // byte 14 bit 2 (IEEE 488.2)
  bool scpi = false;                           // byte 15 bit 3
  bool sr1 = false, rl1 = false, dt1 = false;  // byte 15 bits 2, 1, 0
};
// Parses the 0x18-byte GET_CAPABILITIES answer (status byte first). Throws DeviceError
// (Protocol) when it is short or the status is not success.
Capabilities parse_capabilities(std::span<const std::uint8_t> reply, std::string_view device);
// Device side: the answer a device with these capabilities gives.
std::array<std::uint8_t, kCapabilitiesLength> encode_capabilities(const Capabilities& caps);

// A human-readable label for messages: "USBTMC device 1313:8072 serial P2000123".
std::string device_label(const UsbIdentity& id, std::string_view kind = "USBTMC device");

}  // namespace gonio::drivers::usbtmc
