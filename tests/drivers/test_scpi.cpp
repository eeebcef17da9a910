// SCPI parsing (strict numbers, *IDN?, SYST:ERR? entries) and the SCPI client against the
// simulated meter: queries, the error queue turned into DeviceError naming device and error text,
// long/short mnemonics and the interpreter's own errors.
#include <gtest/gtest.h>

#include <limits>

#include "gonio/drivers/scpi.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "test_pm100_rig.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using scpi::try_parse_number;

TEST(ScpiParse, NumbersInEveryScpiForm) {
  EXPECT_EQ(*try_parse_number("1"), 1.0);
  EXPECT_EQ(*try_parse_number("+3"), 3.0);
  EXPECT_EQ(*try_parse_number("-0.25"), -0.25);
  EXPECT_EQ(*try_parse_number(".5"), 0.5);
  EXPECT_EQ(*try_parse_number("5."), 5.0);
  EXPECT_EQ(*try_parse_number("1.234567890E-06\n"), 1.23456789e-6);
  EXPECT_EQ(*try_parse_number("  -4.5e+2\r\n"), -450.0);
  EXPECT_EQ(*try_parse_number("9.9E37"), 9.9e37);  // over range marker stays a number
}

TEST(ScpiParse, GarbageAndNanAreRejected) {
  for (const char* bad : {"",      " ",   "nan", "NaN",   "inf",     "-INF",     "1e",   "1e+",
                          "+",     "-",   ".",   "e5",    "1.2.3",   "1,2",      "0x10", "1 2",
                          "12abc", "--1", "+-1", "1e400", "9.91E37", "-9.91e37", "\"1\""})
    EXPECT_FALSE(try_parse_number(bad).has_value()) << bad;
  try {
    scpi::parse_number("NAN\n", "PM100 P1");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Protocol);
    EXPECT_NE(std::string(e.what()).find("PM100 P1: expected a number, got \"NAN\""),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(scpi::parse_integer("+7", "m"), 7);
  EXPECT_THROW(scpi::parse_integer("7.5", "m"), DeviceError);
  // A very long answer is rejected without being echoed in full.
  const std::string long_text(5000, '1');
  EXPECT_FALSE(try_parse_number(long_text).has_value());
}

TEST(ScpiParse, FormatNumberRoundTrips) {
  for (const double v : {635.0, 1e-9, 0.1, 123.456e-7, -2.5}) {
    EXPECT_EQ(*try_parse_number(scpi::format_number(v)), v);
  }
  EXPECT_THROW(scpi::format_number(std::numeric_limits<double>::quiet_NaN()), Error);
}

TEST(ScpiParse, IdnHasExactlyFourFields) {
  const auto id = scpi::parse_idn("Thorlabs, PM100USB ,P2000123,1.6.0\n", "m");
  EXPECT_EQ(id.manufacturer, "Thorlabs");
  EXPECT_EQ(id.model, "PM100USB");
  EXPECT_EQ(id.serial, "P2000123");
  EXPECT_EQ(id.firmware, "1.6.0");
  const auto empty_serial = scpi::parse_idn("Thorlabs,PM100D,,2.0", "m");
  EXPECT_EQ(empty_serial.serial, "");
  for (const char* bad : {"", "Thorlabs", "a,b,c", "a,b,c,d,e", ",PM100,1,2", "a,b,c,d\x01"})
    EXPECT_THROW(scpi::parse_idn(bad, "m"), DeviceError) << bad;
}

TEST(ScpiParse, ErrorEntries) {
  const auto none = scpi::parse_error("+0,\"No error\"\n", "m");
  EXPECT_EQ(none.code, 0);
  EXPECT_EQ(none.message, "No error");
  const auto e = scpi::parse_error("-113,\"Undefined header\"", "m");
  EXPECT_EQ(e.code, -113);
  EXPECT_EQ(e.message, "Undefined header");
  EXPECT_EQ(scpi::parse_error("0", "m").code, 0);
  EXPECT_THROW(scpi::parse_error("oops,\"x\"", "m"), DeviceError);
  EXPECT_THROW(scpi::parse_error("", "m"), DeviceError);
}

struct ScpiOnSim : ::testing::Test {
  test::MeterRig rig{test::meter_config("P0000001", 3)};
  SimulatedBus bus{rig.clock};
  std::unique_ptr<UsbtmcDevice> device;
  std::unique_ptr<ScpiClient> scpi;
  void SetUp() override {
    bus.add(rig.meter);
    device = std::make_unique<UsbtmcDevice>(bus.open(0x1313, 0x8072, "P0000001"));
    scpi = std::make_unique<ScpiClient>(*device);
  }
};

TEST_F(ScpiOnSim, QueriesAndCommands) {
  EXPECT_EQ(scpi->query("*IDN?"), "Thorlabs,PM100USB,P0000001,1.7.0");
  scpi->command("SENS2:CORR:WAV 532");
  EXPECT_EQ(rig.meter->wavelength(1), 532.0);
  EXPECT_EQ(rig.meter->wavelength(0), 635.0);
  // Long forms, lower case, leading colon, optional nodes.
  scpi->command(":sense3:correction:wavelength 465.5");
  EXPECT_EQ(rig.meter->wavelength(2), 465.5);
  EXPECT_EQ(scpi->query_number("SENSe3:CORRection:WAVelength?"), 465.5);
  scpi->command("SENS1:AVER:COUN 16");
  EXPECT_EQ(scpi->query_integer("SENS1:AVERage:COUNt?"), 16);
  EXPECT_EQ(rig.meter->averaging(0), 16);
  scpi->command("*CLS");
  EXPECT_TRUE(scpi->drain_errors().empty());
}

TEST_F(ScpiOnSim, DeviceErrorsCarryTheDeviceAndTheScpiText) {
  try {
    scpi->command("SENS:CORR:WAVE 532");
    FAIL();
  } catch (const DeviceError& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.kind(), DeviceError::Kind::Protocol);
    EXPECT_NE(what.find("1313:8072 serial P0000001"), std::string::npos) << what;
    EXPECT_NE(what.find("after 'SENS:CORR:WAVE 532'"), std::string::npos) << what;
    EXPECT_NE(what.find("-113 \"Undefined header\""), std::string::npos) << what;
  }
  // Out of range values, a non-numeric argument and a suffix beyond the channel count.
  for (const char* bad : {"SENS:CORR:WAV 5000", "SENS:CORR:WAV abc", "SENS4:CORR:WAV 500",
                          "SENS:AVER:COUN 0", "SENS:POW:RANG:AUTO MAYBE", "SENS:POW:RANG 100"}) {
    EXPECT_THROW(scpi->command(bad), DeviceError) << bad;
  }
  EXPECT_EQ(rig.meter->wavelength(0), 635.0);
  EXPECT_TRUE(scpi->drain_errors().empty());
}

TEST_F(ScpiOnSim, ErrorQueueIsBoundedAndReportsOverflow) {
  for (int i = 0; i < 15; ++i) scpi->write("BOGUS");
  const auto errors = scpi->drain_errors();
  ASSERT_EQ(errors.size(), 10u);
  EXPECT_EQ(errors.front().code, -113);
  EXPECT_EQ(errors.back().code, -350);
}

TEST_F(ScpiOnSim, GarbageReplyIsAProtocolError) {
  Pm100SimFaults f;
  f.replies = {{rig.meter->stats().requests_in + 1, ReplyFault::Garbage}};
  rig.meter->set_faults(f);
  try {
    scpi->query_number("MEAS:POW?");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("expected a number"), std::string::npos) << e.what();
  }
  EXPECT_GT(scpi->query_number("MEAS:POW?"), 0.0);
}

}  // namespace
}  // namespace gonio
