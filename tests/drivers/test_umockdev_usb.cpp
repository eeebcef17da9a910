// The libusb backend against a loopback model under umockdev: enumeration and strings, opening
// by serial, endpoints from the descriptors, control and bulk transfers, timeouts with URB
// cancellation, stalls, unplug and replug.
#include <gtest/gtest.h>

#include "gonio/drivers/libusb.hpp"
#include "loopback_model.hpp"
#include "umockdev_harness.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace std::chrono_literals;
using test::LoopbackModel;

class UmockdevUsb : public test::UmockdevFixture {};

TEST_F(UmockdevUsb, ListsAndOpensBySerial) {
  bed().add_device(std::make_shared<LoopbackModel>("LOOP-1"));
  bed().add_device(std::make_shared<LoopbackModel>("LOOP-2", 512));
  LibusbBus bus;
  const auto devices = bus.list();
  ASSERT_EQ(devices.size(), 2u);
  EXPECT_EQ(devices[0].vid, 0x1209);
  auto t = bus.open(0x1209, 0x0001, "LOOP-2");
  EXPECT_EQ(t->identity().serial, "LOOP-2");
  EXPECT_EQ(t->identity().product, "loopback");
  EXPECT_EQ(t->identity().manufacturer, "gonio");
  EXPECT_EQ(t->identity().bcd_device, 0x0100);
  EXPECT_EQ(t->endpoints().bulk_out, 0x02);
  EXPECT_EQ(t->endpoints().bulk_in, 0x81);
  EXPECT_EQ(t->endpoints().max_packet, 512);
  t.reset();
  try {
    bus.open(0x1209, 0x0001, "NOPE");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
    EXPECT_NE(std::string(e.what()).find("1209:0001 NOPE"), std::string::npos);
  }
}

TEST_F(UmockdevUsb, ControlAndBulkTransfers) {
  auto model = std::make_shared<LoopbackModel>("LOOP-1");
  bed().add_device(model);
  LibusbBus bus;
  auto t = bus.open(0x1209, 0x0001, "LOOP-1");
  std::vector<std::uint8_t> ctl(4);
  ASSERT_EQ(t->control(0xC0, 0x42, 0xBEEF, 0x0102, ctl, 200ms), 4u);
  EXPECT_EQ(ctl, (std::vector<std::uint8_t>{0xEF, 0xBE, 0x02, 0x01}));
  std::vector<std::uint8_t> payload{5, 6, 7};
  EXPECT_EQ(t->control(0x40, 0x43, 0, 0, payload, 200ms), 3u);
  EXPECT_EQ(model->stored, payload);
  try {
    t->control(0xC0, 0x77, 0, 0, ctl, 200ms);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Protocol);
  }
  std::vector<std::uint8_t> msg(100);
  for (std::size_t i = 0; i < msg.size(); ++i) msg[i] = static_cast<std::uint8_t>(i * 3);
  t->bulk_write(0x02, msg, 200ms);
  std::vector<std::uint8_t> buf(64);
  ASSERT_EQ(t->bulk_read(0x81, buf, 200ms), 64u);
  EXPECT_TRUE(std::equal(buf.begin(), buf.end(), msg.begin()));
  ASSERT_EQ(t->bulk_read(0x81, buf, 200ms), 36u);
  EXPECT_EQ(buf[35], msg[99]);
}

TEST_F(UmockdevUsb, ReadTimesOutAndTheUrbIsCancelled) {
  bed().add_device(std::make_shared<LoopbackModel>("LOOP-1"));
  LibusbBus bus;
  auto t = bus.open(0x1209, 0x0001, "LOOP-1");
  std::vector<std::uint8_t> buf(64);
  EXPECT_EQ(bed().discarded_urbs(), 0u);
  try {
    t->bulk_read(0x81, buf, 30ms);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout);
  }
  EXPECT_EQ(bed().discarded_urbs(), 1u);
  // The cancelled read did not swallow later data.
  std::vector<std::uint8_t> msg{42};
  t->bulk_write(0x02, msg, 200ms);
  ASSERT_EQ(t->bulk_read(0x81, buf, 200ms), 1u);
  EXPECT_EQ(buf[0], 42);
}

TEST_F(UmockdevUsb, DisconnectAndReplug) {
  auto model = std::make_shared<LoopbackModel>("LOOP-1");
  bed().add_device(model);
  LibusbBus bus;
  auto t = bus.open(0x1209, 0x0001, "LOOP-1");
  std::vector<std::uint8_t> msg{1};
  t->bulk_write(0x02, msg, 200ms);
  model->disconnect_at = model->transfers + 1;
  try {
    t->bulk_write(0x02, msg, 200ms);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected);
  }
  t.reset();
  bed().replug("LOOP-1");
  auto t2 = bus.open(0x1209, 0x0001, "LOOP-1");
  std::vector<std::uint8_t> buf(8);
  ASSERT_EQ(t2->bulk_read(0x81, buf, 200ms), 1u);
}

TEST_F(UmockdevUsb, UnpluggedDeviceIsNotFound) {
  bed().add_device(std::make_shared<LoopbackModel>("LOOP-1"));
  LibusbBus bus;
  auto t = bus.open(0x1209, 0x0001, "LOOP-1");
  bed().unplug("LOOP-1");
  std::vector<std::uint8_t> msg{1};
  try {
    t->bulk_write(0x02, msg, 200ms);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected);
  }
  t.reset();
  try {
    bus.open(0x1209, 0x0001, "LOOP-1");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
  }
  bed().replug("LOOP-1");
  EXPECT_NO_THROW(bus.open(0x1209, 0x0001, "LOOP-1"));
}

}  // namespace
}  // namespace gonio

namespace gonio {
namespace {

TEST_F(UmockdevUsb, TwoDevicesOpenAtOnce) {
  bed().add_device(std::make_shared<test::LoopbackModel>("LOOP-1"));
  bed().add_device(std::make_shared<test::LoopbackModel>("LOOP-2"));
  LibusbBus bus;
  auto a = bus.open(0x1209, 0x0001, "LOOP-1");
  auto b = bus.open(0x1209, 0x0001, "LOOP-2");
  std::vector<std::uint8_t> one{1}, two{2};
  a->bulk_write(0x02, one, std::chrono::milliseconds(200));
  b->bulk_write(0x02, two, std::chrono::milliseconds(200));
  std::vector<std::uint8_t> buf(8);
  ASSERT_EQ(b->bulk_read(0x81, buf, std::chrono::milliseconds(200)), 1u);
  EXPECT_EQ(buf[0], 2);
  ASSERT_EQ(a->bulk_read(0x81, buf, std::chrono::milliseconds(200)), 1u);
  EXPECT_EQ(buf[0], 1);
}

}  // namespace
}  // namespace gonio

namespace gonio {
namespace {

TEST_F(UmockdevUsb, ADeviceInUseIsBusyUntilReleased) {
  bed().add_device(std::make_shared<test::LoopbackModel>("LOOP-1"));
  LibusbBus bus, other;  // two programs, in effect
  auto held = bus.open(0x1209, 0x0001, "LOOP-1");
  try {
    other.open(0x1209, 0x0001, "LOOP-1");
    FAIL() << "a claimed interface was claimed again";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Busy);
    const std::string what = e.what();
    EXPECT_NE(what.find("1209:0001 LOOP-1"), std::string::npos) << what;
    EXPECT_NE(what.find("claiming interface 0"), std::string::npos) << what;
    EXPECT_NE(what.find("in use by another program or driver"), std::string::npos) << what;
  }
  held.reset();  // releases the interface
  auto t = other.open(0x1209, 0x0001, "LOOP-1");
  std::vector<std::uint8_t> msg{9};
  t->bulk_write(0x02, msg, std::chrono::milliseconds(200));
  std::vector<std::uint8_t> buf(8);
  ASSERT_EQ(t->bulk_read(0x81, buf, std::chrono::milliseconds(200)), 1u);
  EXPECT_EQ(buf[0], 9);
}

}  // namespace
}  // namespace gonio
