// The Thorlabs APT protocol as pure functions over bytes: frame encoding, a streaming frame
// splitter for the byte stream that comes out of the FTDI chip, and encoders / decoders for the
// payload of every message gonio uses. Nothing here touches a device: decoders validate every
// length before reading and throw apt::FormatError (a gonio::Error) on malformed input; the
// stage turns that into a DeviceError naming the device.
//
// Frames: a 6-byte little-endian header. Header-only form: id u16, param1, param2, dest, source.
// With data: id u16, data length u16, dest | 0x80, source, then the data (at most 255 bytes).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/error.hpp"

namespace gonio::drivers::apt {

inline constexpr std::uint8_t kHost = 0x01, kRack = 0x11, kFirstBay = 0x21, kUsbUnit = 0x50;
inline constexpr std::uint8_t kDataFlag = 0x80;
inline constexpr std::size_t kHeaderSize = 6;
inline constexpr std::size_t kMaxData = 255;

enum Id : std::uint16_t {
  kHwDisconnect = 0x0002,
  kHwReqInfo = 0x0005,
  kHwGetInfo = 0x0006,
  kHwStartUpdateMsgs = 0x0011,
  kHwStopUpdateMsgs = 0x0012,
  kHwResponse = 0x0080,
  kHwRichResponse = 0x0081,
  kModSetChanEnableState = 0x0210,
  kModReqChanEnableState = 0x0211,
  kModGetChanEnableState = 0x0212,
  kModIdentify = 0x0223,
  kMotSetPosCounter = 0x0410,
  kMotReqPosCounter = 0x0411,
  kMotGetPosCounter = 0x0412,
  kMotSetVelParams = 0x0413,
  kMotReqVelParams = 0x0414,
  kMotGetVelParams = 0x0415,
  kMotReqStatusBits = 0x0429,
  kMotGetStatusBits = 0x042A,
  kMotSetHomeParams = 0x0440,
  kMotReqHomeParams = 0x0441,
  kMotGetHomeParams = 0x0442,
  kMotMoveHome = 0x0443,
  kMotMoveHomed = 0x0444,
  kMotMoveRelative = 0x0448,
  kMotMoveAbsolute = 0x0453,
  kMotMoveCompleted = 0x0464,
  kMotMoveStop = 0x0465,
  kMotMoveStopped = 0x0466,
  kMotReqStatusUpdate = 0x0480,
  kMotGetStatusUpdate = 0x0481,
  kMotReqDcStatusUpdate = 0x0490,
  kMotGetDcStatusUpdate = 0x0491,
  kMotAckDcStatusUpdate = 0x0492,
};

// Status bits (the last 4 data bytes of 0x0464, 0x0466, 0x0481, 0x0491, 0x042A).
namespace bits {
inline constexpr std::uint32_t kCwHardLimit = 0x1, kCcwHardLimit = 0x2, kCwSoftLimit = 0x4,
                               kCcwSoftLimit = 0x8, kMovingForward = 0x10, kMovingReverse = 0x20,
                               kJoggingForward = 0x40, kJoggingReverse = 0x80, kConnected = 0x100,
                               kHoming = 0x200, kHomed = 0x400, kTracking = 0x1000,
                               kSettled = 0x2000, kPositionError = 0x4000,
                               kInstrumentError = 0x8000, kInterlock = 0x10000,
                               kCurrentLimit = 0x01000000, kPowerOk = 0x10000000,
                               kActive = 0x20000000, kError = 0x40000000, kEnabled = 0x80000000;
}  // namespace bits

// What the protocol allows for one message ID.
struct MessageSpec {
  std::uint16_t id;
  const char* name;
  bool header_only_allowed;
  std::uint16_t min_data;  // 0 with header_only_allowed and max_data 0: header only
  std::uint16_t max_data;
};
// nullptr for an ID gonio does not know.
const MessageSpec* find_message(std::uint16_t id);
std::string message_name(std::uint16_t id);  // "MOT_MOVE_COMPLETED" or "0x1234"

class FormatError : public Error {
 public:
  using Error::Error;
};

struct Frame {
  std::uint16_t id = 0;
  std::uint8_t param1 = 0, param2 = 0;  // header-only form
  std::uint8_t dest = 0, source = 0;    // dest without the data flag
  bool has_data = false;
  std::uint16_t length = 0;
  std::array<std::uint8_t, kMaxData> data{};
  std::span<const std::uint8_t> payload() const { return {data.data(), length}; }
};

Frame header_frame(std::uint16_t id, std::uint8_t param1, std::uint8_t param2,
                   std::uint8_t dest = kUsbUnit, std::uint8_t source = kHost);
// Throws FormatError when data is longer than 255 bytes.
Frame data_frame(std::uint16_t id, std::span<const std::uint8_t> data, std::uint8_t dest = kUsbUnit,
                 std::uint8_t source = kHost);
// Appends the wire bytes of a frame.
void append_frame(const Frame& frame, std::vector<std::uint8_t>& out);
std::vector<std::uint8_t> encode_frame(const Frame& frame);
// Exactly one complete frame (header and data), validated against the message table when the
// ID is known. Throws FormatError.
Frame decode_frame(std::span<const std::uint8_t> bytes);
// Checks a frame's form and data length against the message table (unknown IDs pass).
void validate(const Frame& frame);

// ---- payloads -------------------------------------------------------------------------------

struct HwInfo {
  std::int32_t serial = 0;
  std::string model;  // up to 8 characters
  std::uint16_t type = 0;
  std::uint8_t firmware_minor = 0, firmware_interim = 0, firmware_major = 0;
  std::string notes;  // up to 48 characters
  std::uint16_t hw_version = 0, mod_state = 0, channels = 1;
  std::string firmware() const;  // "major.interim.minor"
};
inline constexpr std::size_t kHwInfoSize = 84;
std::vector<std::uint8_t> encode_hw_info(const HwInfo& info);
HwInfo decode_hw_info(std::span<const std::uint8_t> data);

struct RichResponse {
  std::uint16_t message = 0, code = 0;
  std::string notes;  // up to 64 characters
};
inline constexpr std::size_t kRichResponseSize = 68;
std::vector<std::uint8_t> encode_rich_response(const RichResponse& r);
RichResponse decode_rich_response(std::span<const std::uint8_t> data);

// MOT_SET/GET_POSCOUNTER, MOT_MOVE_RELATIVE (distance) and MOT_MOVE_ABSOLUTE (position).
struct ChannelValue {
  std::uint16_t channel = 1;
  std::int32_t value = 0;
};
std::vector<std::uint8_t> encode_channel_value(const ChannelValue& v);
ChannelValue decode_channel_value(std::span<const std::uint8_t> data);

struct VelParams {
  std::uint16_t channel = 1;
  std::int32_t min_velocity = 0, acceleration = 0, max_velocity = 0;
};
inline constexpr std::size_t kVelParamsSize = 14;
std::vector<std::uint8_t> encode_vel_params(const VelParams& v);
VelParams decode_vel_params(std::span<const std::uint8_t> data);

struct HomeParams {
  std::uint16_t channel = 1, direction = 2, limit_switch = 1;
  std::int32_t velocity = 0, offset = 0;
};
inline constexpr std::size_t kHomeParamsSize = 14;
std::vector<std::uint8_t> encode_home_params(const HomeParams& h);
HomeParams decode_home_params(std::span<const std::uint8_t> data);

// A status block: MOT_GET_STATUSUPDATE (encoder @6), MOT_GET_DCSTATUSUPDATE (velocity @6),
// MOT_MOVE_COMPLETED / MOVE_STOPPED (14 bytes, laid out like the status update), and
// MOT_GET_STATUSBITS (channel and bits only). Bits are always the last 4 data bytes.
struct Status {
  std::uint16_t channel = 1;
  std::int32_t position = 0;
  std::int32_t encoder = 0;    // equal to position when the message has no encoder field
  std::uint16_t velocity = 0;  // DC status only
  std::uint32_t bits = 0;
  bool has_position = false;
};
inline constexpr std::size_t kStatusSize = 14;
std::vector<std::uint8_t> encode_status_update(const Status& s);     // 0x0481, 0x0464, 0x0466
std::vector<std::uint8_t> encode_dc_status_update(const Status& s);  // 0x0491
std::vector<std::uint8_t> encode_status_bits(const Status& s);       // 0x042A
// Decodes the status carried by a frame of any of the IDs above; throws FormatError otherwise.
Status decode_status(std::uint16_t id, std::span<const std::uint8_t> data);
bool carries_status(std::uint16_t id);

// ---- the byte stream ------------------------------------------------------------------------

// Cuts a byte stream into frames. Unknown IDs are skipped (by their header's length) and logged,
// never fatal; a known ID with the wrong form or length is consumed and reported as Malformed.
// It never reads past the bytes it was given.
class FrameSplitter {
 public:
  enum class Result { Frame, NeedMore, Malformed };

  void feed(std::span<const std::uint8_t> bytes);
  // The next complete frame; on Malformed `error` says what was wrong.
  Result next(Frame& frame, std::string& error);
  std::size_t buffered() const { return buffer_.size() - start_; }
  void clear();
  std::size_t unknown_skipped() const { return unknown_skipped_; }
  // Called with a line for each skipped unknown message.
  void set_log(std::function<void(const std::string&)> log) { log_ = std::move(log); }

 private:
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  std::size_t unknown_skipped_ = 0;
  std::function<void(const std::string&)> log_;
};

}  // namespace gonio::drivers::apt
