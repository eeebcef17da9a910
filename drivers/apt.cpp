// APT frame and payload encoding / decoding, and the streaming frame splitter.
#include <algorithm>
#include <cstdio>

#include "gonio/drivers/apt.hpp"

namespace gonio::drivers::apt {

namespace {

// Form of every message in the protocol table gonio implements.
constexpr MessageSpec kMessages[] = {
    {kHwDisconnect, "HW_DISCONNECT", true, 0, 0},
    {kHwReqInfo, "HW_REQ_INFO", true, 0, 0},
    {kHwGetInfo, "HW_GET_INFO", false, kHwInfoSize, kHwInfoSize},
    {kHwStartUpdateMsgs, "HW_START_UPDATEMSGS", true, 0, 0},
    {kHwStopUpdateMsgs, "HW_STOP_UPDATEMSGS", true, 0, 0},
    {kHwResponse, "HW_RESPONSE", true, 0, 0},
    {kHwRichResponse, "HW_RICHRESPONSE", false, kRichResponseSize, kRichResponseSize},
    {kModSetChanEnableState, "MOD_SET_CHANENABLESTATE", true, 0, 0},
    {kModReqChanEnableState, "MOD_REQ_CHANENABLESTATE", true, 0, 0},
    {kModGetChanEnableState, "MOD_GET_CHANENABLESTATE", true, 0, 0},
    {kModIdentify, "MOD_IDENTIFY", true, 0, 0},
    {kMotSetPosCounter, "MOT_SET_POSCOUNTER", false, 6, 6},
    {kMotReqPosCounter, "MOT_REQ_POSCOUNTER", true, 0, 0},
    {kMotGetPosCounter, "MOT_GET_POSCOUNTER", false, 6, 6},
    {kMotSetVelParams, "MOT_SET_VELPARAMS", false, kVelParamsSize, kVelParamsSize},
    {kMotReqVelParams, "MOT_REQ_VELPARAMS", true, 0, 0},
    {kMotGetVelParams, "MOT_GET_VELPARAMS", false, kVelParamsSize, kVelParamsSize},
    {kMotReqStatusBits, "MOT_REQ_STATUSBITS", true, 0, 0},
    {kMotGetStatusBits, "MOT_GET_STATUSBITS", false, 6, 6},
    {kMotSetHomeParams, "MOT_SET_HOMEPARAMS", false, kHomeParamsSize, kHomeParamsSize},
    {kMotReqHomeParams, "MOT_REQ_HOMEPARAMS", true, 0, 0},
    {kMotGetHomeParams, "MOT_GET_HOMEPARAMS", false, kHomeParamsSize, kHomeParamsSize},
    {kMotMoveHome, "MOT_MOVE_HOME", true, 0, 0},
    {kMotMoveHomed, "MOT_MOVE_HOMED", true, 0, 0},
    {kMotMoveRelative, "MOT_MOVE_RELATIVE", false, 6, 6},
    {kMotMoveAbsolute, "MOT_MOVE_ABSOLUTE", false, 6, 6},
    // Status blocks: controller families differ in length; bits are the last 4 bytes.
    {kMotMoveCompleted, "MOT_MOVE_COMPLETED", false, kStatusSize, kMaxData},
    {kMotMoveStop, "MOT_MOVE_STOP", true, 0, 0},
    {kMotMoveStopped, "MOT_MOVE_STOPPED", false, kStatusSize, kMaxData},
    {kMotReqStatusUpdate, "MOT_REQ_STATUSUPDATE", true, 0, 0},
    {kMotGetStatusUpdate, "MOT_GET_STATUSUPDATE", false, kStatusSize, kMaxData},
    {kMotReqDcStatusUpdate, "MOT_REQ_DCSTATUSUPDATE", true, 0, 0},
    {kMotGetDcStatusUpdate, "MOT_GET_DCSTATUSUPDATE", false, kStatusSize, kMaxData},
    {kMotAckDcStatusUpdate, "MOT_ACK_DCSTATUSUPDATE", true, 0, 0},
};

std::uint16_t get_u16(std::span<const std::uint8_t> d, std::size_t at) {
  return static_cast<std::uint16_t>(d[at] | d[at + 1] << 8);
}
std::uint32_t get_u32(std::span<const std::uint8_t> d, std::size_t at) {
  return static_cast<std::uint32_t>(d[at]) | static_cast<std::uint32_t>(d[at + 1]) << 8 |
         static_cast<std::uint32_t>(d[at + 2]) << 16 | static_cast<std::uint32_t>(d[at + 3]) << 24;
}
std::int32_t get_i32(std::span<const std::uint8_t> d, std::size_t at) {
  return static_cast<std::int32_t>(get_u32(d, at));
}
void put_u16(std::vector<std::uint8_t>& v, std::uint16_t x) {
  v.push_back(static_cast<std::uint8_t>(x));
  v.push_back(static_cast<std::uint8_t>(x >> 8));
}
void put_u32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
}
void put_i32(std::vector<std::uint8_t>& v, std::int32_t x) {
  put_u32(v, static_cast<std::uint32_t>(x));
}
void put_text(std::vector<std::uint8_t>& v, const std::string& s, std::size_t width) {
  for (std::size_t i = 0; i < width; ++i)
    v.push_back(i < s.size() ? static_cast<std::uint8_t>(s[i]) : 0);
}
// Text up to the first NUL, printable ASCII only (anything else becomes '?'), trailing spaces cut.
std::string get_text(std::span<const std::uint8_t> d, std::size_t at, std::size_t width) {
  std::string s;
  for (std::size_t i = 0; i < width; ++i) {
    const std::uint8_t c = d[at + i];
    if (c == 0) break;
    s += (c >= 0x20 && c < 0x7F) ? static_cast<char>(c) : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

void need_exact(std::span<const std::uint8_t> d, std::size_t n, const char* what) {
  if (d.size() != n)
    throw FormatError(std::string(what) + ": expected " + std::to_string(n) + " data bytes, got " +
                      std::to_string(d.size()));
}

}  // namespace

const MessageSpec* find_message(std::uint16_t id) {
  for (const auto& m : kMessages)
    if (m.id == id) return &m;
  return nullptr;
}

std::string message_name(std::uint16_t id) {
  if (const auto* m = find_message(id)) return m->name;
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%04x", id);
  return buf;
}

Frame header_frame(std::uint16_t id, std::uint8_t param1, std::uint8_t param2, std::uint8_t dest,
                   std::uint8_t source) {
  Frame f;
  f.id = id;
  f.param1 = param1;
  f.param2 = param2;
  f.dest = dest;
  f.source = source;
  return f;
}

Frame data_frame(std::uint16_t id, std::span<const std::uint8_t> data, std::uint8_t dest,
                 std::uint8_t source) {
  if (data.size() > kMaxData)
    throw FormatError(message_name(id) + ": " + std::to_string(data.size()) +
                      " data bytes (at most 255)");
  Frame f;
  f.id = id;
  f.dest = dest;
  f.source = source;
  f.has_data = true;
  f.length = static_cast<std::uint16_t>(data.size());
  std::copy(data.begin(), data.end(), f.data.begin());
  return f;
}

void append_frame(const Frame& f, std::vector<std::uint8_t>& out) {
  put_u16(out, f.id);
  if (f.has_data) {
    put_u16(out, f.length);
    out.push_back(static_cast<std::uint8_t>(f.dest | kDataFlag));
    out.push_back(f.source);
    out.insert(out.end(), f.data.begin(), f.data.begin() + f.length);
  } else {
    out.push_back(f.param1);
    out.push_back(f.param2);
    out.push_back(static_cast<std::uint8_t>(f.dest & ~kDataFlag));
    out.push_back(f.source);
  }
}

std::vector<std::uint8_t> encode_frame(const Frame& f) {
  std::vector<std::uint8_t> out;
  out.reserve(kHeaderSize + f.length);
  append_frame(f, out);
  return out;
}

void validate(const Frame& f) {
  const MessageSpec* m = find_message(f.id);
  if (!m) return;
  const bool header_only = m->min_data == 0 && m->max_data == 0;
  if (!f.has_data) {
    if (!m->header_only_allowed)
      throw FormatError(std::string(m->name) + " arrived without its data");
    return;
  }
  if (header_only)
    throw FormatError(std::string(m->name) + " should have no data, got " +
                      std::to_string(f.length) + " bytes");
  if (f.length < m->min_data || f.length > m->max_data)
    throw FormatError(std::string(m->name) + ": data length " + std::to_string(f.length) +
                      (m->min_data == m->max_data
                           ? ", expected " + std::to_string(m->min_data)
                           : ", expected at least " + std::to_string(m->min_data)));
}

Frame decode_frame(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kHeaderSize)
    throw FormatError("APT frame of " + std::to_string(bytes.size()) + " bytes (header is 6)");
  Frame f;
  f.id = get_u16(bytes, 0);
  f.source = bytes[5];
  if (bytes[4] & kDataFlag) {
    const std::uint16_t length = get_u16(bytes, 2);
    if (length > kMaxData)
      throw FormatError(message_name(f.id) + ": data length " + std::to_string(length) +
                        " (at most 255)");
    if (bytes.size() != kHeaderSize + length)
      throw FormatError(message_name(f.id) + ": header says " + std::to_string(length) +
                        " data bytes, frame has " + std::to_string(bytes.size() - kHeaderSize));
    f.has_data = true;
    f.length = length;
    f.dest = static_cast<std::uint8_t>(bytes[4] & ~kDataFlag);
    std::copy(bytes.begin() + kHeaderSize, bytes.end(), f.data.begin());
  } else {
    if (bytes.size() != kHeaderSize)
      throw FormatError(message_name(f.id) + ": header-only frame with " +
                        std::to_string(bytes.size() - kHeaderSize) + " extra bytes");
    f.param1 = bytes[2];
    f.param2 = bytes[3];
    f.dest = bytes[4];
  }
  validate(f);
  return f;
}

// ---- payloads -------------------------------------------------------------------------------

std::string HwInfo::firmware() const {
  return std::to_string(firmware_major) + "." + std::to_string(firmware_interim) + "." +
         std::to_string(firmware_minor);
}

std::vector<std::uint8_t> encode_hw_info(const HwInfo& info) {
  std::vector<std::uint8_t> v;
  v.reserve(kHwInfoSize);
  put_i32(v, info.serial);
  put_text(v, info.model, 8);
  put_u16(v, info.type);
  v.push_back(info.firmware_minor);
  v.push_back(info.firmware_interim);
  v.push_back(info.firmware_major);
  v.push_back(0);
  put_text(v, info.notes, 48);
  v.resize(78, 0);  // the empty block @66
  put_u16(v, info.hw_version);
  put_u16(v, info.mod_state);
  put_u16(v, info.channels);
  return v;
}

HwInfo decode_hw_info(std::span<const std::uint8_t> d) {
  need_exact(d, kHwInfoSize, "HW_GET_INFO");
  HwInfo info;
  info.serial = get_i32(d, 0);
  info.model = get_text(d, 4, 8);
  info.type = get_u16(d, 12);
  info.firmware_minor = d[14];
  info.firmware_interim = d[15];
  info.firmware_major = d[16];
  info.notes = get_text(d, 18, 48);
  info.hw_version = get_u16(d, 78);
  info.mod_state = get_u16(d, 80);
  info.channels = get_u16(d, 82);
  return info;
}

std::vector<std::uint8_t> encode_rich_response(const RichResponse& r) {
  std::vector<std::uint8_t> v;
  put_u16(v, r.message);
  put_u16(v, r.code);
  put_text(v, r.notes, 64);
  return v;
}

RichResponse decode_rich_response(std::span<const std::uint8_t> d) {
  need_exact(d, kRichResponseSize, "HW_RICHRESPONSE");
  RichResponse r;
  r.message = get_u16(d, 0);
  r.code = get_u16(d, 2);
  r.notes = get_text(d, 4, 64);
  return r;
}

std::vector<std::uint8_t> encode_channel_value(const ChannelValue& cv) {
  std::vector<std::uint8_t> v;
  put_u16(v, cv.channel);
  put_i32(v, cv.value);
  return v;
}

ChannelValue decode_channel_value(std::span<const std::uint8_t> d) {
  need_exact(d, 6, "channel / position");
  return ChannelValue{get_u16(d, 0), get_i32(d, 2)};
}

std::vector<std::uint8_t> encode_vel_params(const VelParams& p) {
  std::vector<std::uint8_t> v;
  put_u16(v, p.channel);
  put_i32(v, p.min_velocity);
  put_i32(v, p.acceleration);
  put_i32(v, p.max_velocity);
  return v;
}

VelParams decode_vel_params(std::span<const std::uint8_t> d) {
  need_exact(d, kVelParamsSize, "MOT_GET_VELPARAMS");
  return VelParams{get_u16(d, 0), get_i32(d, 2), get_i32(d, 6), get_i32(d, 10)};
}

std::vector<std::uint8_t> encode_home_params(const HomeParams& h) {
  std::vector<std::uint8_t> v;
  put_u16(v, h.channel);
  put_u16(v, h.direction);
  put_u16(v, h.limit_switch);
  put_i32(v, h.velocity);
  put_i32(v, h.offset);
  return v;
}

HomeParams decode_home_params(std::span<const std::uint8_t> d) {
  need_exact(d, kHomeParamsSize, "MOT_GET_HOMEPARAMS");
  return HomeParams{get_u16(d, 0), get_u16(d, 2), get_u16(d, 4), get_i32(d, 6), get_i32(d, 10)};
}

std::vector<std::uint8_t> encode_status_update(const Status& s) {
  std::vector<std::uint8_t> v;
  put_u16(v, s.channel);
  put_i32(v, s.position);
  put_i32(v, s.encoder);
  put_u32(v, s.bits);
  return v;
}

std::vector<std::uint8_t> encode_dc_status_update(const Status& s) {
  std::vector<std::uint8_t> v;
  put_u16(v, s.channel);
  put_i32(v, s.position);
  put_u16(v, s.velocity);
  put_u16(v, 0);
  put_u32(v, s.bits);
  return v;
}

std::vector<std::uint8_t> encode_status_bits(const Status& s) {
  std::vector<std::uint8_t> v;
  put_u16(v, s.channel);
  put_u32(v, s.bits);
  return v;
}

bool carries_status(std::uint16_t id) {
  return id == kMotGetStatusUpdate || id == kMotGetDcStatusUpdate || id == kMotMoveCompleted ||
         id == kMotMoveStopped || id == kMotGetStatusBits;
}

Status decode_status(std::uint16_t id, std::span<const std::uint8_t> d) {
  Status s;
  if (id == kMotGetStatusBits) {
    need_exact(d, 6, "MOT_GET_STATUSBITS");
    s.channel = get_u16(d, 0);
    s.bits = get_u32(d, 2);
    return s;
  }
  if (!carries_status(id)) throw FormatError(message_name(id) + " carries no status");
  if (d.size() < kStatusSize || d.size() > kMaxData)
    throw FormatError(message_name(id) + ": status block of " + std::to_string(d.size()) +
                      " bytes, expected at least 14");
  s.channel = get_u16(d, 0);
  s.position = get_i32(d, 2);
  s.has_position = true;
  if (id == kMotGetDcStatusUpdate) {
    s.velocity = get_u16(d, 6);
    s.encoder = s.position;
  } else {
    s.encoder = get_i32(d, 6);
  }
  s.bits = get_u32(d, d.size() - 4);
  return s;
}

// ---- splitter -------------------------------------------------------------------------------

void FrameSplitter::feed(std::span<const std::uint8_t> bytes) {
  if (start_ > 0 && start_ == buffer_.size()) {
    buffer_.clear();
    start_ = 0;
  } else if (start_ > 4096) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

void FrameSplitter::clear() {
  buffer_.clear();
  start_ = 0;
}

FrameSplitter::Result FrameSplitter::next(Frame& frame, std::string& error) {
  for (;;) {
    const std::size_t avail = buffer_.size() - start_;
    if (avail < kHeaderSize) return Result::NeedMore;
    const std::span<const std::uint8_t> head(buffer_.data() + start_, kHeaderSize);
    const std::uint16_t id = get_u16(head, 0);
    const bool has_data = (head[4] & kDataFlag) != 0;
    const std::uint16_t declared = has_data ? get_u16(head, 2) : 0;
    const MessageSpec* spec = find_message(id);
    if (has_data && declared > kMaxData) {
      // No APT message is this long: not a header we can trust. Drop it and go on.
      start_ += kHeaderSize;
      error = message_name(id) + ": data length " + std::to_string(declared) + " (at most 255)";
      if (spec) return Result::Malformed;
      ++unknown_skipped_;
      if (log_) log_("skipped unknown APT message " + error);
      continue;
    }
    const std::size_t total = kHeaderSize + declared;
    if (avail < total) return Result::NeedMore;
    const std::span<const std::uint8_t> bytes(buffer_.data() + start_, total);
    start_ += total;
    if (!spec) {
      ++unknown_skipped_;
      if (log_)
        log_("skipped unknown APT message " + message_name(id) + " (" + std::to_string(declared) +
             " data bytes)");
      continue;
    }
    try {
      frame = decode_frame(bytes);
    } catch (const FormatError& e) {
      error = e.what();
      return Result::Malformed;
    }
    if (start_ == buffer_.size()) clear();
    return Result::Frame;
  }
}

}  // namespace gonio::drivers::apt
