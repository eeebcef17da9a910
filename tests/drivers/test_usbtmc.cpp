// USBTMC framing: header bytes checked by hand, reply validation (MsgID, bTag, TransferSize
// against the request and the bytes received), multi-transfer assembly with its bound,
// GET_CAPABILITIES, and UsbtmcDevice against the simulated meter on the in-process bus (several
// transfers per reply, recovery after a timeout, malformed frames, a disconnect).
#include <gtest/gtest.h>

#include <deque>

#include "gonio/drivers/usbtmc.hpp"
#include "gonio/drivers/usbtmc_device.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "test_pm100_rig.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace usbtmc;
using Bytes = std::vector<std::uint8_t>;

Bytes bytes_of(std::string_view s) {
  return Bytes(s.begin(), s.end());
}

template <class F>
std::string protocol_error_of(F&& f) {
  try {
    f();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Protocol) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no DeviceError thrown";
  return {};
}

TEST(UsbtmcCodec, TagsRotateThroughOneTo255SkippingZero) {
  TagCounter tags(254);
  EXPECT_EQ(tags.next(), 254);
  EXPECT_EQ(tags.next(), 255);
  EXPECT_EQ(tags.next(), 1);
  EXPECT_EQ(tags.next(), 2);
  TagCounter fresh;
  int seen_zero = 0;
  for (int i = 0; i < 1000; ++i) seen_zero += fresh.next() == 0;
  EXPECT_EQ(seen_zero, 0);
  EXPECT_EQ(TagCounter(0).next(), 1);
}

TEST(UsbtmcCodec, DevDepMsgOutBytesArePaddedToFour) {
  const Bytes out = encode_dev_dep_msg_out(5, bytes_of("*IDN?\n"), true);
  const Bytes expected = {1, 5, 0xFA, 0,   6,   0,   0,   0,    1, 0,
                          0, 0, '*',  'I', 'D', 'N', '?', '\n', 0, 0};
  EXPECT_EQ(out, expected);
  // Not the last part of a message: EOM clear; 8 bytes need no padding.
  const Bytes part = encode_dev_dep_msg_out(0x80, bytes_of("MEAS:POW"), false);
  ASSERT_EQ(part.size(), 20u);
  EXPECT_EQ(part[2], 0x7F);
  EXPECT_EQ(part[4], 8);
  EXPECT_EQ(part[8], 0);
  // Large TransferSize is little-endian.
  const Bytes big = encode_dev_dep_msg_out(1, Bytes(0x10203), true);
  EXPECT_EQ(big[4], 0x03);
  EXPECT_EQ(big[5], 0x02);
  EXPECT_EQ(big[6], 0x01);
  EXPECT_EQ(big[7], 0x00);
  EXPECT_EQ(big.size() % 4, 0u);
}

TEST(UsbtmcCodec, RequestDevDepMsgInBytes) {
  const auto r = encode_request_dev_dep_msg_in(7, 4096);
  EXPECT_EQ(Bytes(r.begin(), r.end()), (Bytes{2, 7, 0xF8, 0, 0x00, 0x10, 0, 0, 0, 0, 0, 0}));
  const auto t = encode_request_dev_dep_msg_in(200, 0x01020304, std::uint8_t{'\n'});
  EXPECT_EQ(Bytes(t.begin(), t.end()),
            (Bytes{2, 200, 55, 0, 0x04, 0x03, 0x02, 0x01, 0x02, '\n', 0, 0}));
}

Bytes reply_bytes(std::uint8_t tag, std::string_view data, bool eom) {
  Bytes out;
  encode_dev_dep_msg_in(tag, bytes_of(data), eom, out);
  return out;
}

TEST(UsbtmcCodec, ValidReplyDecodes) {
  const Bytes r = reply_bytes(9, "1.5E-03\n", true);
  EXPECT_EQ(r.size(), 20u);
  ReplyHeader h;
  const auto data = decode_reply(r, 9, 100, "meter", &h);
  EXPECT_EQ(std::string(data.begin(), data.end()), "1.5E-03\n");
  EXPECT_TRUE(h.eom());
  EXPECT_EQ(h.transfer_size, 8u);
  // Padding may be missing (a device that does not pad).
  const Bytes unpadded(r.begin(), r.begin() + 12 + 8);
  EXPECT_NO_THROW(decode_reply(unpadded, 9, 100, "meter"));
  const Bytes odd = reply_bytes(9, "abc", false);
  EXPECT_EQ(odd.size(), 16u);
  EXPECT_EQ(decode_reply(odd, 9, 3, "meter").size(), 3u);
}

TEST(UsbtmcCodec, MalformedRepliesAreRejectedNamingTheDevice) {
  const Bytes good = reply_bytes(9, "12345678", true);
  auto mutate = [&](std::size_t at, std::uint8_t v) {
    Bytes b = good;
    b[at] = v;
    return b;
  };
  EXPECT_NE(protocol_error_of([&] {
              decode_reply(mutate(0, 1), 9, 100, "PM100 X");
            }).find("PM100 X: reply MsgID 1"),
            std::string::npos);
  EXPECT_NE(protocol_error_of([&] { decode_reply(good, 10, 100, "m"); }).find("bTag 9"),
            std::string::npos);
  EXPECT_NE(protocol_error_of([&] { decode_reply(mutate(2, 0), 9, 100, "m"); }).find("bTagInverse"),
            std::string::npos);
  // TransferSize larger than requested.
  EXPECT_NE(protocol_error_of([&] { decode_reply(good, 9, 7, "m"); }).find("larger than the 7"),
            std::string::npos);
  // TransferSize larger than the bytes received (truncated), checked before any copy.
  const Bytes cut(good.begin(), good.begin() + 15);
  EXPECT_NE(protocol_error_of([&] { decode_reply(cut, 9, 100, "m"); }).find("truncated"),
            std::string::npos);
  Bytes huge = good;
  huge[4] = huge[5] = huge[6] = huge[7] = 0xFF;
  protocol_error_of([&] { decode_reply(huge, 9, 0xFFFFFFFF, "m"); });
  // Shorter than a header, and more trailing bytes than padding.
  protocol_error_of([&] { decode_reply(Bytes{2, 9, 0xF6}, 9, 100, "m"); });
  Bytes trailing = good;
  trailing.insert(trailing.end(), 4, 0);
  protocol_error_of([&] { decode_reply(trailing, 9, 100, "m"); });
  protocol_error_of([&] { decode_reply_header({}, 1, 1, "m"); });
}

TEST(UsbtmcCodec, AssemblerJoinsTransfersUntilEomWithinItsBound) {
  ReplyAssembler a(16, "meter");
  EXPECT_FALSE(a.add(reply_bytes(1, "hello ", false), 1, 6));
  EXPECT_FALSE(a.complete());
  EXPECT_TRUE(a.add(reply_bytes(2, "world\n", true), 2, 6));
  EXPECT_EQ(std::string(a.data().begin(), a.data().end()), "hello world\n");
  protocol_error_of([&] { a.add(reply_bytes(3, "x", true), 3, 6); });  // after EOM
  ReplyAssembler bounded(10, "meter");
  bounded.add(reply_bytes(1, "123456", false), 1, 6);
  EXPECT_NE(protocol_error_of([&] {
              bounded.add(reply_bytes(2, "78901", true), 2, 6);
            }).find("10-byte limit"),
            std::string::npos);
}

TEST(UsbtmcCodec, DeviceSideChecksBulkOutHeaders) {
  const Bytes msg = encode_dev_dep_msg_out(3, bytes_of("*CLS\n"), true);
  const auto h = decode_bulk_out_header(msg, "sim");
  EXPECT_EQ(h.msg_id, kDevDepMsgOut);
  EXPECT_EQ(h.tag, 3);
  EXPECT_TRUE(h.eom());
  const auto payload = dev_dep_msg_out_payload(msg, h);
  EXPECT_EQ(std::string(payload.begin(), payload.end()), "*CLS\n");
  Bytes bad = msg;
  bad[2] = 0;
  protocol_error_of([&] { decode_bulk_out_header(bad, "sim"); });
  bad = msg;
  bad[1] = 0;
  bad[2] = 0xFF;
  protocol_error_of([&] { decode_bulk_out_header(bad, "sim"); });  // bTag 0
  bad = msg;
  bad[4] = 200;  // TransferSize beyond the bytes sent
  protocol_error_of([&] { decode_bulk_out_header(bad, "sim"); });
  bad = msg;
  bad[0] = 77;
  protocol_error_of([&] { decode_bulk_out_header(bad, "sim"); });
  protocol_error_of([&] { decode_bulk_out_header(Bytes(11), "sim"); });
  const auto req = encode_request_dev_dep_msg_in(4, 64, std::uint8_t{'\n'});
  const auto rh = decode_bulk_out_header(req, "sim");
  EXPECT_EQ(rh.msg_id, kRequestDevDepMsgIn);
  EXPECT_EQ(rh.transfer_size, 64u);
  EXPECT_TRUE(rh.term_char_enabled());
  EXPECT_EQ(rh.term_char, '\n');
}

TEST(UsbtmcCodec, Capabilities) {
  Bytes raw(0x18, 0);
  raw[0] = kStatusSuccess;
  raw[2] = 0x00;
  raw[3] = 0x01;  // bcdUSBTMC 1.00
  raw[4] = 0x04;  // indicator pulse
  raw[5] = 0x01;  // TermChar
  raw[12] = 0x00;
  raw[13] = 0x01;
  raw[14] = 0x07;
  raw[15] = 0x0F;
  const Capabilities c = parse_capabilities(raw, "m");
  EXPECT_EQ(c.bcd_usbtmc, 0x0100);
  EXPECT_TRUE(c.indicator_pulse);
  EXPECT_FALSE(c.talk_only);
  EXPECT_TRUE(c.term_char);
  EXPECT_EQ(c.bcd_usb488, 0x0100);
  EXPECT_TRUE(c.usb488_interface && c.usb488_ren_control && c.usb488_trigger);
  EXPECT_TRUE(c.scpi && c.sr1 && c.rl1 && c.dt1);
  const auto again = encode_capabilities(c);
  EXPECT_EQ(Bytes(again.begin(), again.end()), raw);
  protocol_error_of([&] { parse_capabilities(Bytes(10, 1), "m"); });
  raw[0] = kStatusFailed;
  protocol_error_of([&] { parse_capabilities(raw, "m"); });
}

// A transport replaying scripted bulk IN chunks, recording what was written.
class ScriptedTransport final : public UsbTransport {
 public:
  ScriptedTransport() {
    id_.vid = 0x1313;
    id_.pid = 0x8072;
    id_.serial = "SCRIPT";
  }
  const UsbIdentity& identity() const override { return id_; }
  UsbEndpoints endpoints() const override { return {0x02, 0x81, 0, 64}; }
  std::size_t control(std::uint8_t, std::uint8_t request, std::uint16_t, std::uint16_t,
                      std::span<std::uint8_t> data, std::chrono::milliseconds) override {
    controls.push_back(request);
    std::fill(data.begin(), data.end(), 0);
    if (!data.empty()) data[0] = kStatusSuccess;
    return data.size();
  }
  void bulk_write(std::uint8_t, std::span<const std::uint8_t> data,
                  std::chrono::milliseconds) override {
    written.emplace_back(data.begin(), data.end());
  }
  std::size_t bulk_read(std::uint8_t, std::span<std::uint8_t> buffer,
                        std::chrono::milliseconds) override {
    if (chunks.empty()) throw DeviceError(DeviceError::Kind::Timeout, "scripted: nothing");
    Bytes c = chunks.front();
    chunks.pop_front();
    if (c.size() > buffer.size()) c.resize(buffer.size());
    std::copy(c.begin(), c.end(), buffer.begin());
    return c.size();
  }
  void clear_halt(std::uint8_t endpoint) override { halts.push_back(endpoint); }

  UsbIdentity id_;
  std::deque<Bytes> chunks;
  std::vector<Bytes> written;
  std::vector<std::uint8_t> controls;
  std::vector<std::uint8_t> halts;
};

TEST(UsbtmcDevice, ReadsATransferDeliveredInSeveralPackets) {
  auto t = std::make_unique<ScriptedTransport>();
  auto* raw = t.get();
  UsbtmcDevice dev(std::move(t));
  // The next two tags the device will use: the reply of 100 data bytes comes in 64-byte packets.
  const std::uint8_t tag = dev.next_tag();
  const std::string text(100, 'x');
  const Bytes whole = reply_bytes(tag, text, true);
  raw->chunks.emplace_back(whole.begin(), whole.begin() + 64);
  raw->chunks.emplace_back(whole.begin() + 64, whole.end());
  EXPECT_EQ(dev.read_message(), text);
  ASSERT_EQ(raw->written.size(), 1u);
  EXPECT_EQ(raw->written[0][0], kRequestDevDepMsgIn);
  EXPECT_EQ(raw->written[0][1], tag);
}

TEST(UsbtmcDevice, ShortPacketBeforeTheAnnouncedSizeIsATruncatedReply) {
  auto t = std::make_unique<ScriptedTransport>();
  auto* raw = t.get();
  UsbtmcDevice dev(std::move(t), {}, "meter M");
  const Bytes whole = reply_bytes(dev.next_tag(), std::string(40, 'y'), true);
  raw->chunks.emplace_back(whole.begin(), whole.begin() + 30);  // a short packet: transfer ends
  const std::string what = protocol_error_of([&] { dev.read(); });
  EXPECT_NE(what.find("meter M"), std::string::npos);
  EXPECT_NE(what.find("truncated"), std::string::npos);
  // The device was cleared afterwards (INITIATE_CLEAR, CHECK_CLEAR_STATUS, clear halt OUT).
  EXPECT_EQ(raw->controls, (std::vector<std::uint8_t>{kInitiateClear, kCheckClearStatus}));
  EXPECT_EQ(raw->halts, (std::vector<std::uint8_t>{0x02}));
}

TEST(UsbtmcDevice, LongMessagesAreSplitIntoTransfersWithEomOnTheLast) {
  auto t = std::make_unique<ScriptedTransport>();
  auto* raw = t.get();
  UsbtmcOptions o;
  o.write_chunk = 4;
  UsbtmcDevice dev(std::move(t), o);
  dev.write_message("ABCDEFGHIJ");
  ASSERT_EQ(raw->written.size(), 3u);
  EXPECT_EQ(raw->written[0][8], 0);
  EXPECT_EQ(raw->written[1][8], 0);
  EXPECT_EQ(raw->written[2][8], kAttrEom);
  EXPECT_EQ(raw->written[2][4], 2);  // "IJ"
  EXPECT_NE(raw->written[0][1], raw->written[1][1]);
}

// The simulated meter on the in-process bus.
struct SimMeter {
  test::MeterRig rig;
  SimulatedBus bus{rig.clock};
  explicit SimMeter(Pm100SimConfig config = test::meter_config("P0000001")) : rig(config) {
    bus.add(rig.meter);
  }
  std::unique_ptr<UsbtmcDevice> open(UsbtmcOptions o = {}) {
    return std::make_unique<UsbtmcDevice>(bus.open(0x1313, 0x8072, "P0000001"), o);
  }
};

std::string query(UsbtmcDevice& dev, std::string_view q) {
  dev.write_message(q);
  return dev.read_message();
}

TEST(UsbtmcDevice, QueriesTheSimulatedMeter) {
  SimMeter sim;
  auto dev = sim.open();
  EXPECT_EQ(query(*dev, "*IDN?\n"), "Thorlabs,PM100USB,P0000001,1.7.0\n");
  const auto caps = dev->capabilities();
  EXPECT_TRUE(caps.scpi);
  EXPECT_TRUE(caps.usb488_interface);
  EXPECT_EQ(caps.bcd_usbtmc, 0x0100);
  EXPECT_EQ(sim.rig.meter->stats().capabilities, 1u);
}

TEST(UsbtmcDevice, AssemblesRepliesSpreadOverSeveralTransfers) {
  // Small TransferSize from the host: one REQUEST_DEV_DEP_MSG_IN per 5 bytes.
  SimMeter sim;
  UsbtmcOptions o;
  o.read_chunk = 5;
  auto dev = sim.open(o);
  const auto before = sim.rig.meter->stats().requests_in;
  const std::string idn = query(*dev, "*IDN?\n");
  EXPECT_EQ(idn, "Thorlabs,PM100USB,P0000001,1.7.0\n");
  EXPECT_EQ(sim.rig.meter->stats().requests_in - before, (idn.size() + 4) / 5);
  // The meter's own split (at most 3 data bytes per transfer) with a large host request.
  auto config = test::meter_config("P0000001");
  config.max_reply_data = 3;
  SimMeter split(config);
  auto dev2 = split.open();
  EXPECT_EQ(query(*dev2, "*IDN?\n"), idn);
  EXPECT_EQ(split.rig.meter->stats().requests_in, (idn.size() + 2) / 3);
}

TEST(UsbtmcDevice, BoundsTheTotalReplySize) {
  auto config = test::meter_config("P0000001");
  config.max_reply_data = 4;
  SimMeter sim(config);
  UsbtmcOptions o;
  o.max_reply = 10;
  auto dev = sim.open(o);
  dev->write_message("*IDN?\n");
  protocol_error_of([&] { dev->read(); });
  // The clear after the error leaves the meter usable.
  o.max_reply = 1000;
  dev.reset();
  auto dev2 = sim.open(o);
  EXPECT_EQ(query(*dev2, "*OPC?\n"), "1\n");
}

TEST(UsbtmcDevice, RecoversAfterATimeoutByAbortingTheRead) {
  auto config = test::meter_config("P0000001");
  config.faults.replies = {{2, ReplyFault::NoReply}};
  SimMeter sim(config);
  UsbtmcOptions o;
  o.timeout = std::chrono::milliseconds(100);
  auto dev = sim.open(o);
  EXPECT_EQ(query(*dev, "*OPC?\n"), "1\n");
  const auto t0 = sim.rig.clock->now();
  dev->write_message("*IDN?\n");
  try {
    dev->read();
    FAIL() << "expected a timeout";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout);
    EXPECT_NE(std::string(e.what()).find("1313:8072 serial P0000001"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("aborted"), std::string::npos);
  }
  EXPECT_GE(sim.rig.clock->now() - t0, std::chrono::milliseconds(100));
  EXPECT_EQ(sim.rig.meter->stats().aborts_in, 1u);
  // The abort discarded the stale answer: the next query gets its own reply.
  EXPECT_EQ(query(*dev, "SENS:CORR:WAV?\n"), "6.350000000E+02\n");
}

TEST(UsbtmcDevice, ExplicitClearAndAbortWithoutTransfer) {
  SimMeter sim;
  auto dev = sim.open();
  dev->write_message("*IDN?\n");  // answer queued, never read
  dev->clear();
  EXPECT_EQ(sim.rig.meter->stats().clears, 1u);
  EXPECT_EQ(query(*dev, "*OPC?\n"), "1\n");  // no stale *IDN? answer
  EXPECT_FALSE(dev->abort_bulk_in(42));      // nothing in progress
}

TEST(UsbtmcDevice, CorruptedFramesAreProtocolErrorsAndTheNextQueryWorks) {
  for (const ReplyFault fault : {ReplyFault::WrongTag, ReplyFault::WrongMsgId,
                                 ReplyFault::OversizeTransfer, ReplyFault::Truncated}) {
    auto config = test::meter_config("P0000001");
    config.faults.replies = {{1, fault}};
    SimMeter sim(config);
    auto dev = sim.open();
    dev->write_message("*IDN?\n");
    const std::string what = protocol_error_of([&] { dev->read(); });
    EXPECT_NE(what.find("serial P0000001"), std::string::npos) << what;
    EXPECT_EQ(query(*dev, "*OPC?\n"), "1\n") << static_cast<int>(fault);
  }
}

TEST(UsbtmcDevice, DisconnectIsReportedAsSuch) {
  auto config = test::meter_config("P0000001");
  config.faults.disconnect_at_transfer = 4;  // a query is 3 transfers: OUT, REQUEST, IN
  SimMeter sim(config);
  auto dev = sim.open();
  EXPECT_EQ(query(*dev, "*OPC?\n"), "1\n");
  try {
    query(*dev, "*OPC?\n");
    FAIL() << "expected a disconnect";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected) << e.what();
  }
  EXPECT_TRUE(sim.rig.meter->disconnected());
  sim.rig.meter->reconnect();
  dev->replace_transport(sim.bus.open(0x1313, 0x8072, "P0000001"));
  EXPECT_EQ(query(*dev, "*OPC?\n"), "1\n");
}

}  // namespace
}  // namespace gonio
