// Every message of the APT protocol table gonio implements: its ID, name and form (header only or
// a fixed / minimum data length), checked against the protocol document's table; each one
// encodes and decodes through the frame codec, and a frame of the wrong form or data length is
// rejected naming the message.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "gonio/drivers/apt.hpp"

using namespace gonio::drivers;

namespace gonio::drivers::apt {
namespace {

using Bytes = std::vector<std::uint8_t>;

struct Expected {
  std::uint16_t id;
  const char* name;
  int data;               // -1: header only; otherwise the (minimum) data length
  bool variable = false;  // status blocks: longer blocks are accepted (bits are the last 4)
};

// The protocol document's table (Thorlabs APT Host-Controller Communications Protocol).
const std::vector<Expected>& table() {
  static const std::vector<Expected> t = {
      {0x0002, "HW_DISCONNECT", -1},
      {0x0005, "HW_REQ_INFO", -1},
      {0x0006, "HW_GET_INFO", 84},
      {0x0011, "HW_START_UPDATEMSGS", -1},
      {0x0012, "HW_STOP_UPDATEMSGS", -1},
      {0x0080, "HW_RESPONSE", -1},
      {0x0081, "HW_RICHRESPONSE", 68},
      {0x0223, "MOD_IDENTIFY", -1},
      {0x0210, "MOD_SET_CHANENABLESTATE", -1},
      {0x0211, "MOD_REQ_CHANENABLESTATE", -1},
      {0x0212, "MOD_GET_CHANENABLESTATE", -1},
      {0x0410, "MOT_SET_POSCOUNTER", 6},
      {0x0411, "MOT_REQ_POSCOUNTER", -1},
      {0x0412, "MOT_GET_POSCOUNTER", 6},
      {0x0413, "MOT_SET_VELPARAMS", 14},
      {0x0414, "MOT_REQ_VELPARAMS", -1},
      {0x0415, "MOT_GET_VELPARAMS", 14},
      {0x0440, "MOT_SET_HOMEPARAMS", 14},
      {0x0441, "MOT_REQ_HOMEPARAMS", -1},
      {0x0442, "MOT_GET_HOMEPARAMS", 14},
      {0x0443, "MOT_MOVE_HOME", -1},
      {0x0444, "MOT_MOVE_HOMED", -1},
      {0x0448, "MOT_MOVE_RELATIVE", 6},
      {0x0453, "MOT_MOVE_ABSOLUTE", 6},
      {0x0464, "MOT_MOVE_COMPLETED", 14, true},
      {0x0465, "MOT_MOVE_STOP", -1},
      {0x0466, "MOT_MOVE_STOPPED", 14, true},
      {0x0480, "MOT_REQ_STATUSUPDATE", -1},
      {0x0481, "MOT_GET_STATUSUPDATE", 14, true},
      {0x0490, "MOT_REQ_DCSTATUSUPDATE", -1},
      {0x0491, "MOT_GET_DCSTATUSUPDATE", 14, true},
      {0x0492, "MOT_ACK_DCSTATUSUPDATE", -1},
      {0x0429, "MOT_REQ_STATUSBITS", -1},
      {0x042A, "MOT_GET_STATUSBITS", 6},
  };
  return t;
}

Bytes data_bytes(std::uint16_t id, std::size_t n) {
  Bytes b;
  append_frame(data_frame(id, Bytes(n, 0x5A), kHost, kUsbUnit), b);
  return b;
}

std::string rejection(const Bytes& wire) {
  try {
    decode_frame(wire);
  } catch (const FormatError& e) {
    return e.what();
  }
  return {};
}

TEST(AptMessages, TheCodecKnowsEveryMessageOfTheTable) {
  for (const auto& m : table()) {
    SCOPED_TRACE(m.name);
    const MessageSpec* spec = find_message(m.id);
    ASSERT_NE(spec, nullptr);
    EXPECT_STREQ(spec->name, m.name);
    EXPECT_EQ(message_name(m.id), m.name);
    if (m.data < 0) {
      EXPECT_TRUE(spec->header_only_allowed);
      EXPECT_EQ(spec->max_data, 0);
    } else {
      EXPECT_FALSE(spec->header_only_allowed);
      EXPECT_EQ(static_cast<int>(spec->min_data), m.data);
      EXPECT_EQ(static_cast<int>(spec->max_data), m.variable ? static_cast<int>(kMaxData) : m.data);
    }
  }
  // A GET message's ID is its REQ message's ID + 1.
  for (const auto& [req, get] : std::vector<std::pair<std::uint16_t, std::uint16_t>>{
           {kHwReqInfo, kHwGetInfo},
           {kModReqChanEnableState, kModGetChanEnableState},
           {kMotReqPosCounter, kMotGetPosCounter},
           {kMotReqVelParams, kMotGetVelParams},
           {kMotReqHomeParams, kMotGetHomeParams},
           {kMotReqStatusUpdate, kMotGetStatusUpdate},
           {kMotReqDcStatusUpdate, kMotGetDcStatusUpdate},
           {kMotReqStatusBits, kMotGetStatusBits}})
    EXPECT_EQ(get, req + 1) << message_name(req);
  EXPECT_EQ(find_message(0x0999), nullptr);
}

TEST(AptMessages, EveryMessageRoundTripsInItsForm) {
  for (const auto& m : table()) {
    SCOPED_TRACE(m.name);
    if (m.data < 0) {
      const Bytes wire = encode_frame(header_frame(m.id, 1, 2, kUsbUnit, kHost));
      ASSERT_EQ(wire.size(), kHeaderSize);
      EXPECT_EQ(wire[0] | wire[1] << 8, m.id);
      EXPECT_EQ(wire[4], kUsbUnit);  // no data flag
      const Frame f = decode_frame(wire);
      EXPECT_FALSE(f.has_data);
      EXPECT_EQ(f.param1, 1);
      EXPECT_EQ(f.param2, 2);
      EXPECT_EQ(f.dest, kUsbUnit);
      EXPECT_EQ(f.source, kHost);
    } else {
      const Bytes wire = data_bytes(m.id, static_cast<std::size_t>(m.data));
      ASSERT_EQ(wire.size(), kHeaderSize + static_cast<std::size_t>(m.data));
      EXPECT_EQ(wire[2] | wire[3] << 8, m.data);
      EXPECT_EQ(wire[4], kHost | kDataFlag);
      const Frame f = decode_frame(wire);
      EXPECT_TRUE(f.has_data);
      EXPECT_EQ(f.length, m.data);
      EXPECT_EQ(f.dest, kHost);
      EXPECT_EQ(f.source, kUsbUnit);
      EXPECT_EQ(f.payload()[0], 0x5A);
    }
  }
}

TEST(AptMessages, WrongFormOrDataLengthIsRejectedNamingTheMessage) {
  for (const auto& m : table()) {
    SCOPED_TRACE(m.name);
    if (m.data < 0) {
      // A header-only message that arrives with data.
      const std::string why = rejection(data_bytes(m.id, 4));
      EXPECT_NE(why.find(m.name), std::string::npos) << why;
    } else {
      // The header-only form, one byte short, and (fixed layouts) one byte too many.
      std::string why = rejection(encode_frame(header_frame(m.id, 0, 0, kHost, kUsbUnit)));
      EXPECT_NE(why.find(m.name), std::string::npos) << why;
      why = rejection(data_bytes(m.id, static_cast<std::size_t>(m.data - 1)));
      EXPECT_NE(why.find(m.name), std::string::npos) << why;
      if (m.variable) {
        EXPECT_NO_THROW(decode_frame(data_bytes(m.id, static_cast<std::size_t>(m.data + 6))));
      } else {
        why = rejection(data_bytes(m.id, static_cast<std::size_t>(m.data + 1)));
        EXPECT_NE(why.find(m.name), std::string::npos) << why;
      }
    }
  }
}

TEST(AptMessages, TheSplitterSkipsWrongLengthsAndUnknownMessagesAndCarriesOn) {
  Bytes stream = data_bytes(kMotGetVelParams, 13);  // malformed
  const Bytes unknown = data_bytes(0x0777, 9);      // unknown, skipped
  stream.insert(stream.end(), unknown.begin(), unknown.end());
  const Bytes good = encode_frame(header_frame(kMotMoveHomed, 1, 0, kHost, kUsbUnit));
  stream.insert(stream.end(), good.begin(), good.end());
  FrameSplitter splitter;
  std::vector<std::string> log;
  splitter.set_log([&](const std::string& line) { log.push_back(line); });
  splitter.feed(stream);
  Frame f;
  std::string error;
  ASSERT_EQ(splitter.next(f, error), FrameSplitter::Result::Malformed);
  EXPECT_NE(error.find("MOT_GET_VELPARAMS"), std::string::npos) << error;
  ASSERT_EQ(splitter.next(f, error), FrameSplitter::Result::Frame);
  EXPECT_EQ(f.id, kMotMoveHomed);
  EXPECT_EQ(splitter.next(f, error), FrameSplitter::Result::NeedMore);
  EXPECT_EQ(splitter.unknown_skipped(), 1u);
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("0x0777"), std::string::npos) << log[0];
}

}  // namespace
}  // namespace gonio::drivers::apt
