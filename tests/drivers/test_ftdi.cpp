// FTDI: the baud divisor against hand-computed values, status-byte stripping, and the APT port
// set-up as recorded by the simulated chip.
#include <gtest/gtest.h>

#include "gonio/drivers/ftdi.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

struct BaudCase {
  int baud;
  std::uint16_t value, index;
  int actual;
};

// d = round(24e6 / baud) eighths; value = (d >> 3) | frac[d & 7] << 14, frac = 0,3,2,4,1,5,6,7.
TEST(FtdiBaud, MatchesTheHandComputedTable) {
  const BaudCase table[] = {
      {115200, 0x001A, 0, 115385},    // d = 208: 26, frac 0
      {9600, 0x4138, 0, 9600},        // d = 2500: 312, 2500 & 7 = 4 -> frac 1
      {19200, 0x809C, 0, 19200},      // d = 1250: 156, & 7 = 2 -> frac 2
      {38400, 0xC04E, 0, 38400},      // d = 625: 78, & 7 = 1 -> frac 3
      {57600, 0xC034, 0, 57554},      // d = 417: 52, & 7 = 1 -> frac 3
      {230400, 0x000D, 0, 230769},    // d = 104: 13
      {460800, 0x4006, 0, 461538},    // d = 52: 6, & 7 = 4 -> frac 1
      {921600, 0x8003, 0, 923077},    // d = 26: 3, & 7 = 2 -> frac 2
      {1043478, 0xC002, 1, 1043478},  // d = 23: 2, & 7 = 7 -> frac 7: bit 16 goes to wIndex
      {300, 0x2710, 0, 300},          // d = 80000: 10000
      {3000000, 0x0000, 0, 3000000},  // special code 0
      {2000000, 0x0001, 0, 2000000},  // special code 1
  };
  for (const auto& c : table) {
    const auto s = ftdi::baud_setting(c.baud);
    EXPECT_EQ(s.value, c.value) << c.baud;
    EXPECT_EQ(s.index, c.index) << c.baud;
    EXPECT_EQ(s.actual_baud, c.actual) << c.baud;
  }
  EXPECT_THROW(ftdi::baud_setting(0), Error);
  EXPECT_THROW(ftdi::baud_setting(100), Error);
  EXPECT_THROW(ftdi::baud_setting(3000001), Error);
}

TEST(FtdiStatus, StripsTwoBytesFromEveryPacket) {
  // Two full 8-byte packets and a short one: 6 + 6 + 1 data bytes.
  const std::vector<std::uint8_t> transfer{0x11, 0x60, 1, 2,  3,  4,  5,    6,    0x11, 0x60,
                                           7,    8,    9, 10, 11, 12, 0x31, 0x61, 13};
  std::vector<std::uint8_t> out;
  std::uint8_t modem = 0, line = 0;
  EXPECT_EQ(ftdi::strip_status(transfer, 8, out, &modem, &line), 3u);
  EXPECT_EQ(out, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13}));
  EXPECT_EQ(modem, 0x31);
  EXPECT_EQ(line, 0x61);
  out.clear();
  const std::vector<std::uint8_t> idle{0x01, 0x60};
  EXPECT_EQ(ftdi::strip_status(idle, 64, out), 1u);
  EXPECT_TRUE(out.empty());
  const std::vector<std::uint8_t> bad{0x01, 0x60, 5, 6, 7, 8, 9, 10, 0x01};  // 1-byte last packet
  EXPECT_THROW(ftdi::strip_status(bad, 8, out), Error);
  EXPECT_THROW(ftdi::strip_status(idle, 1, out), Error);
}

TEST(FtdiPort, AptSetUpSendsTheDocumentedRequests) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
  bus.add(sim);
  ftdi::FtdiPort port(bus.open(0x0403, 0xfaf0, "55000001"), clock);
  EXPECT_FALSE(sim->port_ready());
  const auto t0 = clock->now();
  port.configure_for_apt();
  EXPECT_EQ(clock->now() - t0, std::chrono::nanoseconds(100ms));  // the two 50 ms waits
  EXPECT_TRUE(sim->port_ready());
  EXPECT_EQ(sim->latency_ms(), 2);
  const auto reqs = sim->ftdi_requests();
  struct R {
    std::uint8_t request;
    std::uint16_t value, index;
  };
  const R expected[] = {{3, 0x001A, 0}, {4, 0x0008, 1}, {0, 1, 1},      {0, 2, 1},
                        {0, 0, 1},      {2, 0, 0x0101}, {1, 0x0202, 1}, {9, 2, 1}};
  ASSERT_EQ(reqs.size(), std::size(expected));
  for (std::size_t i = 0; i < reqs.size(); ++i) {
    EXPECT_EQ(reqs[i].request_type, 0x40) << i;
    EXPECT_EQ(reqs[i].request, expected[i].request) << i;
    EXPECT_EQ(reqs[i].value, expected[i].value) << i;
    EXPECT_EQ(reqs[i].index, expected[i].index) << i;
  }
}

TEST(FtdiPort, IdleReadTimesOutOnTheClock) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  bus.add(std::make_shared<SimAptController>(SimAptConfig{}, clock));
  ftdi::FtdiPort port(bus.open(0x0403, 0xfaf0, ""), clock);
  port.configure_for_apt();
  std::vector<std::uint8_t> out;
  const auto t0 = clock->now();
  try {
    port.read_some(out, 20ms);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout);
    EXPECT_NE(std::string(e.what()).find("0403:faf0 55000001"), std::string::npos) << e.what();
  }
  EXPECT_GE(clock->now() - t0, std::chrono::nanoseconds(20ms));
  EXPECT_LE(clock->now() - t0, std::chrono::nanoseconds(24ms));
  EXPECT_EQ(port.modem_status() & 0x0F, ftdi::kIdleModemStatus);
  EXPECT_EQ(port.line_status(), ftdi::kIdleLineStatus);
}

}  // namespace
}  // namespace gonio
