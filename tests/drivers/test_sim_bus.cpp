// The in-process simulated bus: opening by VID/PID/serial, transfers reaching the model, timeouts
// on the virtual clock, busy devices, unplug / replug and model-side disconnects.
#include <gtest/gtest.h>

#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"
#include "loopback_model.hpp"

namespace gonio {
namespace {

using namespace gonio::drivers;
using namespace gonio::sim;

using namespace std::chrono_literals;
using test::LoopbackModel;

DeviceError::Kind kind_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const DeviceError& e) {
    return e.kind();
  }
  ADD_FAILURE() << "no DeviceError thrown";
  return DeviceError::Kind::Other;
}

TEST(SimulatedBus, OpensBySerialAndEchoes) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  bus.add(std::make_shared<LoopbackModel>("A1"));
  bus.add(std::make_shared<LoopbackModel>("B2"));
  ASSERT_EQ(bus.list().size(), 2u);
  auto t = bus.open(0x1209, 0x0001, "B2");
  EXPECT_EQ(t->identity().serial, "B2");
  EXPECT_EQ(t->identity().describe(), "1209:0001 B2");
  const std::vector<std::uint8_t> msg{1, 2, 3, 4, 5};
  t->bulk_write(0x02, msg, 100ms);
  std::vector<std::uint8_t> buf(3);
  ASSERT_EQ(t->bulk_read(0x81, buf, 100ms), 3u);
  EXPECT_EQ(buf, (std::vector<std::uint8_t>{1, 2, 3}));
  ASSERT_EQ(t->bulk_read(0x81, buf, 100ms), 2u);
  EXPECT_EQ(buf[0], 4);
  EXPECT_EQ(buf[1], 5);

  std::vector<std::uint8_t> ctl(4);
  ASSERT_EQ(t->control(0xC0, 0x42, 0x1234, 0x0056, ctl, 100ms), 4u);
  EXPECT_EQ(ctl, (std::vector<std::uint8_t>{0x34, 0x12, 0x56, 0x00}));
  EXPECT_EQ(kind_of([&] { t->control(0xC0, 0x99, 0, 0, ctl, 100ms); }),
            DeviceError::Kind::Protocol);
}

TEST(SimulatedBus, EmptyReadTimesOutOnTheVirtualClock) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  bus.add(std::make_shared<LoopbackModel>("A1"));
  auto t = bus.open(0x1209, 0x0001, "");
  std::vector<std::uint8_t> buf(8);
  const auto before = clock->now();
  EXPECT_EQ(kind_of([&] { t->bulk_read(0x81, buf, 250ms); }), DeviceError::Kind::Timeout);
  EXPECT_EQ(clock->now() - before, std::chrono::nanoseconds(250ms));
}

TEST(SimulatedBus, MissingAndBusyDevices) {
  SimulatedBus bus(std::make_shared<VirtualClock>());
  bus.add(std::make_shared<LoopbackModel>("A1"));
  EXPECT_EQ(kind_of([&] { bus.open(0x1209, 0x0001, "ZZ"); }), DeviceError::Kind::NotFound);
  EXPECT_EQ(kind_of([&] { bus.open(0x1209, 0x0002, "A1"); }), DeviceError::Kind::NotFound);
  auto t = bus.open(0x1209, 0x0001, "A1");
  EXPECT_EQ(kind_of([&] { bus.open(0x1209, 0x0001, "A1"); }), DeviceError::Kind::Busy);
  t.reset();
  EXPECT_NO_THROW(bus.open(0x1209, 0x0001, "A1"));
}

TEST(SimulatedBus, UnplugAndReplug) {
  SimulatedBus bus(std::make_shared<VirtualClock>());
  bus.add(std::make_shared<LoopbackModel>("A1"));
  auto t = bus.open(0x1209, 0x0001, "A1");
  bus.unplug("A1");
  EXPECT_TRUE(bus.list().empty());
  const std::vector<std::uint8_t> msg{9};
  EXPECT_EQ(kind_of([&] { t->bulk_write(0x02, msg, 10ms); }), DeviceError::Kind::Disconnected);
  EXPECT_EQ(kind_of([&] { bus.open(0x1209, 0x0001, "A1"); }), DeviceError::Kind::NotFound);
  bus.replug("A1");
  // The old handle stays dead; a fresh open works.
  EXPECT_EQ(kind_of([&] { t->bulk_write(0x02, msg, 10ms); }), DeviceError::Kind::Disconnected);
  auto t2 = bus.open(0x1209, 0x0001, "A1");
  t2->bulk_write(0x02, msg, 10ms);
  std::vector<std::uint8_t> buf(4);
  EXPECT_EQ(t2->bulk_read(0x81, buf, 10ms), 1u);
}

TEST(SimulatedBus, ModelDisconnectInvalidatesHandleButDeviceReenumerates) {
  SimulatedBus bus(std::make_shared<VirtualClock>());
  auto model = std::make_shared<LoopbackModel>("A1");
  model->disconnect_at = 2;
  bus.add(model);
  auto t = bus.open(0x1209, 0x0001, "A1");
  const std::vector<std::uint8_t> msg{7};
  t->bulk_write(0x02, msg, 10ms);
  try {
    t->bulk_write(0x02, msg, 10ms);
    FAIL() << "expected a disconnect";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected);
    EXPECT_NE(std::string(e.what()).find("1209:0001 A1"), std::string::npos) << e.what();
  }
  EXPECT_EQ(kind_of([&] { t->bulk_write(0x02, msg, 10ms); }), DeviceError::Kind::Disconnected);
  EXPECT_EQ(bus.list().size(), 1u);
  auto t2 = bus.open(0x1209, 0x0001, "A1");
  std::vector<std::uint8_t> buf(4);
  EXPECT_EQ(t2->bulk_read(0x81, buf, 10ms), 1u);  // the first byte survived in the model
}

}  // namespace
}  // namespace gonio
