// The APT codec against hand-built bytes: frame headers, payload layouts, length validation,
// and the streaming splitter (split input, unknown messages, malformed and oversized headers).
#include <gtest/gtest.h>

#include "gonio/drivers/apt.hpp"

using namespace gonio::drivers;

namespace gonio::drivers::apt {
namespace {

using Bytes = std::vector<std::uint8_t>;

TEST(AptCodec, HeaderOnlyFrameBytes) {
  const Frame f = header_frame(kMotReqStatusUpdate, 1, 0);
  EXPECT_EQ(encode_frame(f), (Bytes{0x80, 0x04, 0x01, 0x00, 0x50, 0x01}));
  const Frame back = decode_frame(Bytes{0x44, 0x04, 0x01, 0x00, 0x01, 0x50});
  EXPECT_EQ(back.id, kMotMoveHomed);
  EXPECT_FALSE(back.has_data);
  EXPECT_EQ(back.param1, 1);
  EXPECT_EQ(back.dest, kHost);
  EXPECT_EQ(back.source, kUsbUnit);
}

TEST(AptCodec, MoveAbsoluteBytes) {
  // 45 degrees on a K10CR1: 45 * 409600 / 3 = 6144000 = 0x005DC000 counts.
  const Frame f = data_frame(kMotMoveAbsolute, encode_channel_value({1, 6144000}));
  EXPECT_EQ(encode_frame(f),
            (Bytes{0x53, 0x04, 0x06, 0x00, 0xD0, 0x01, 0x01, 0x00, 0x00, 0xC0, 0x5D, 0x00}));
  const auto cv = decode_channel_value(decode_frame(encode_frame(f)).payload());
  EXPECT_EQ(cv.channel, 1);
  EXPECT_EQ(cv.value, 6144000);
  const auto neg = decode_channel_value(Bytes{0x01, 0x00, 0xFF, 0xFF, 0xFF, 0xFF});
  EXPECT_EQ(neg.value, -1);
}

TEST(AptCodec, StatusLayouts) {
  // GET_STATUSUPDATE: channel 1, position -2, encoder 0x01020304, bits 0x80000410.
  const Bytes status{0x01, 0x00, 0xFE, 0xFF, 0xFF, 0xFF, 0x04,
                     0x03, 0x02, 0x01, 0x10, 0x04, 0x00, 0x80};
  const Status s = decode_status(kMotGetStatusUpdate, status);
  EXPECT_EQ(s.position, -2);
  EXPECT_EQ(s.encoder, 0x01020304);
  EXPECT_EQ(s.bits, 0x80000410u);
  EXPECT_EQ(encode_status_update(s), status);
  // DC status: velocity u16 at 6, the bits still the last 4 bytes; no encoder.
  const Status dc = decode_status(kMotGetDcStatusUpdate, status);
  EXPECT_EQ(dc.velocity, 0x0304);
  EXPECT_EQ(dc.encoder, dc.position);
  EXPECT_EQ(dc.bits, 0x80000410u);
  // A longer block from another family: bits are the last 4 of 20 bytes.
  Bytes longer = status;
  const Bytes tail{0, 0, 0x01, 0x00, 0x00, 0x40};
  longer.insert(longer.end(), tail.begin(), tail.end());
  EXPECT_EQ(decode_status(kMotMoveCompleted, longer).bits, 0x40000001u);
  EXPECT_EQ(decode_status(kMotGetStatusBits, Bytes{1, 0, 0x00, 0x04, 0x00, 0x00}).bits, 0x400u);
  EXPECT_THROW(decode_status(kMotGetStatusUpdate, Bytes(10)), FormatError);
  EXPECT_THROW(decode_status(kMotGetStatusBits, Bytes(14)), FormatError);
  EXPECT_THROW(decode_status(kMotMoveHome, Bytes(14)), FormatError);
}

TEST(AptCodec, HwInfoLayout) {
  HwInfo info;
  info.serial = 55000123;
  info.model = "K10CR1";
  info.type = 16;
  info.firmware_minor = 4;
  info.firmware_interim = 1;
  info.firmware_major = 3;
  info.notes = "rotation mount";
  info.hw_version = 2;
  info.mod_state = 0;
  info.channels = 1;
  const Bytes d = encode_hw_info(info);
  ASSERT_EQ(d.size(), 84u);
  EXPECT_EQ(d[0] | d[1] << 8 | d[2] << 16 | d[3] << 24, 55000123);
  EXPECT_EQ(d[4], 'K');
  EXPECT_EQ(d[14], 4);  // minor, interim, major
  EXPECT_EQ(d[16], 3);
  EXPECT_EQ(d[18], 'r');
  EXPECT_EQ(d[82], 1);
  const HwInfo back = decode_hw_info(d);
  EXPECT_EQ(back.model, "K10CR1");
  EXPECT_EQ(back.notes, "rotation mount");
  EXPECT_EQ(back.firmware(), "3.1.4");
  EXPECT_EQ(back.hw_version, 2);
  EXPECT_THROW(decode_hw_info(Bytes(83)), FormatError);
  // Unterminated, non-printable text is bounded and sanitised.
  Bytes junk(84, 0xFF);
  EXPECT_EQ(decode_hw_info(junk).model, "????????");
}

TEST(AptCodec, VelocityHomeAndRichResponse) {
  const VelParams v{1, 0, 15025, 7329109};
  const Bytes vb = encode_vel_params(v);
  ASSERT_EQ(vb.size(), 14u);
  EXPECT_EQ(vb[6] | vb[7] << 8, 15025);  // acceleration @6
  const auto v2 = decode_vel_params(vb);
  EXPECT_EQ(v2.max_velocity, 7329109);
  const HomeParams h{1, 2, 1, 73291, -5};
  const auto h2 = decode_home_params(encode_home_params(h));
  EXPECT_EQ(h2.direction, 2);
  EXPECT_EQ(h2.offset, -5);
  const auto r = decode_rich_response(encode_rich_response({0x0453, 7, "channel disabled"}));
  EXPECT_EQ(r.message, 0x0453);
  EXPECT_EQ(r.notes, "channel disabled");
  EXPECT_THROW(decode_vel_params(Bytes(13)), FormatError);
  EXPECT_THROW(decode_home_params(Bytes(15)), FormatError);
}

TEST(AptCodec, FrameValidation) {
  // GET_STATUSUPDATE with 10 data bytes, header-only GET_INFO, header-only message with data.
  EXPECT_THROW(
      decode_frame(Bytes{0x81, 0x04, 0x0A, 0x00, 0x81, 0x50, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}),
      FormatError);
  EXPECT_THROW(decode_frame(Bytes{0x06, 0x00, 0x00, 0x00, 0x01, 0x50}), FormatError);
  EXPECT_THROW(decode_frame(Bytes{0x44, 0x04, 0x01, 0x00, 0x81, 0x50, 0}), FormatError);
  EXPECT_THROW(decode_frame(Bytes{0x44, 0x04, 0x00}), FormatError);
  EXPECT_THROW(data_frame(kHwGetInfo, Bytes(256)), FormatError);
  // Unknown IDs decode (they are the splitter's business to skip).
  EXPECT_EQ(decode_frame(Bytes{0x34, 0x12, 0, 0, 0x01, 0x50}).id, 0x1234);
  EXPECT_EQ(message_name(kMotMoveCompleted), "MOT_MOVE_COMPLETED");
  EXPECT_EQ(message_name(0x1234), "0x1234");
}

TEST(AptSplitter, ReassemblesFramesFedByteByByte) {
  Bytes stream;
  append_frame(header_frame(kMotMoveHomed, 1, 0, kHost, kUsbUnit), stream);
  append_frame(data_frame(kMotMoveCompleted, encode_status_update({1, 100, 99, 0, 0x400, true}),
                          kHost, kUsbUnit),
               stream);
  FrameSplitter sp;
  std::vector<std::uint16_t> ids;
  Frame f;
  std::string err;
  for (std::uint8_t b : stream) {
    sp.feed(std::span<const std::uint8_t>(&b, 1));
    while (sp.next(f, err) == FrameSplitter::Result::Frame) ids.push_back(f.id);
  }
  EXPECT_EQ(ids, (std::vector<std::uint16_t>{kMotMoveHomed, kMotMoveCompleted}));
  EXPECT_EQ(decode_status(f.id, f.payload()).position, 100);
  EXPECT_EQ(sp.buffered(), 0u);
}

TEST(AptSplitter, SkipsAndLogsUnknownMessages) {
  Bytes stream{0x99, 0x09, 0x03, 0x00, 0x81, 0x50, 7, 7, 7};  // unknown, 3 data bytes
  const Bytes unknown{0x34, 0x12, 0x00, 0x00, 0x01, 0x50};    // unknown, header only
  stream.insert(stream.end(), unknown.begin(), unknown.end());
  append_frame(header_frame(kMotMoveHomed, 1, 0, kHost, kUsbUnit), stream);
  FrameSplitter sp;
  std::vector<std::string> log;
  sp.set_log([&](const std::string& s) { log.push_back(s); });
  sp.feed(stream);
  Frame f;
  std::string err;
  ASSERT_EQ(sp.next(f, err), FrameSplitter::Result::Frame);
  EXPECT_EQ(f.id, kMotMoveHomed);
  EXPECT_EQ(sp.unknown_skipped(), 2u);
  ASSERT_EQ(log.size(), 2u);
  EXPECT_NE(log[0].find("0x0999"), std::string::npos);
  EXPECT_EQ(sp.next(f, err), FrameSplitter::Result::NeedMore);
}

TEST(AptSplitter, MalformedKnownFrameIsReportedThenSkipped) {
  Bytes stream{0x81, 0x04, 0x0A, 0x00, 0x81, 0x50, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  append_frame(header_frame(kMotMoveHomed, 1, 0, kHost, kUsbUnit), stream);
  FrameSplitter sp;
  sp.feed(stream);
  Frame f;
  std::string err;
  ASSERT_EQ(sp.next(f, err), FrameSplitter::Result::Malformed);
  EXPECT_NE(err.find("MOT_GET_STATUSUPDATE"), std::string::npos) << err;
  ASSERT_EQ(sp.next(f, err), FrameSplitter::Result::Frame);
  EXPECT_EQ(f.id, kMotMoveHomed);
}

TEST(AptSplitter, OversizedLengthNeverWaitsForIt) {
  // A header claiming 0xFFFF data bytes: dropped at once, not waited for.
  Bytes stream{0x81, 0x04, 0xFF, 0xFF, 0x81, 0x50};
  append_frame(header_frame(kMotMoveHomed, 1, 0, kHost, kUsbUnit), stream);
  FrameSplitter sp;
  sp.feed(stream);
  Frame f;
  std::string err;
  EXPECT_EQ(sp.next(f, err), FrameSplitter::Result::Malformed);
  ASSERT_EQ(sp.next(f, err), FrameSplitter::Result::Frame);
  EXPECT_EQ(f.id, kMotMoveHomed);
}

}  // namespace
}  // namespace gonio::drivers::apt
