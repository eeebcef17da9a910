// The power-meter stack on the real libusb backend against the simulated PM100 under umockdev:
// finding the meter by serial, replies in several USBTMC transfers, recovery after a read timeout
// (the URB is cancelled and the transfer aborted), a disconnect and reconnect, and the
// `gonio sensor` logic end to end.
#include <gtest/gtest.h>

#include <sstream>

#include "gonio/drivers/libusb.hpp"
#include "gonio/drivers/pm100.hpp"
#include "sensor_command.hpp"
#include "test_pm100_rig.hpp"
#include "umockdev_harness.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

class UmockdevUsbtmc : public test::UmockdevFixture {
 protected:
  static pm100::Options fast_options() {
    pm100::Options o;
    o.usbtmc.timeout = 150ms;  // the emulated fd busy-polls: keep waits short
    return o;
  }
  static double expected_power() { return 1e-3 * 0.8 / kPi * std::cos(deg_to_rad(40)) * 1e-3; }
};

TEST_F(UmockdevUsbtmc, FindsTheMeterBySerial) {
  test::MeterRig a(test::meter_config("P0000001"));
  auto config_b = test::meter_config("P0000002");
  config_b.identity.pid = pm100::kPidPm101U;
  config_b.identity.product = "PM101U";
  test::MeterRig b(config_b);
  bed().add_device(a.meter);
  bed().add_device(b.meter);
  LibusbBus bus;
  auto meter = Pm100Radiometer::open(bus, "P0000002", fast_options(), b.clock);
  EXPECT_EQ(meter->serial(), "P0000002");
  EXPECT_EQ(meter->device().transport().endpoints().bulk_in, 0x81);
  EXPECT_EQ(meter->device().transport().endpoints().bulk_out, 0x02);
  const auto info = meter->info();
  EXPECT_EQ(info.model, "PM101U");
  EXPECT_EQ(info.serial, "P0000002");
  const auto caps = meter->device().capabilities();
  EXPECT_TRUE(caps.scpi);
  EXPECT_EQ(b.meter->stats().capabilities, 1u);
  EXPECT_EQ(a.meter->stats().messages, 0u);
  try {
    Pm100Radiometer::open(bus, "P0000404", fast_options());
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
    EXPECT_NE(std::string(e.what()).find("P0000404"), std::string::npos);
  }
}

TEST_F(UmockdevUsbtmc, ReadsRepliesInSeveralTransfers) {
  auto config = test::meter_config("P0000001");
  config.max_reply_data = 7;  // the meter splits long answers
  test::MeterRig rig(config);
  bed().add_device(rig.meter);
  LibusbBus bus;
  auto options = fast_options();
  options.usbtmc.read_chunk = 10;  // and the host asks for little at a time
  auto meter = Pm100Radiometer::open(bus, "P0000001", options, rig.clock);
  const auto before = rig.meter->stats().requests_in;
  const auto info = meter->info();
  EXPECT_EQ(info.manufacturer, "Thorlabs");
  EXPECT_EQ(info.firmware, "1.7.0");
  EXPECT_EQ(info.sensor, "S120C,00000001,01-Jan-2026,1,18,289");
  // *IDN? (33 bytes) in 5 transfers, SYST:SENS:IDN? (36 bytes) in 6.
  EXPECT_EQ(rig.meter->stats().requests_in - before, 11u);
  EXPECT_NEAR(meter->read_power(0), expected_power(), 1e-9 * expected_power());
}

TEST_F(UmockdevUsbtmc, RecoversAfterATimeout) {
  test::MeterRig rig(test::meter_config("P0000001"));
  bed().add_device(rig.meter);
  LibusbBus bus;
  auto options = fast_options();
  options.read_retries = 0;
  auto meter = Pm100Radiometer::open(bus, "P0000001", options, rig.clock);
  EXPECT_NEAR(meter->read_power(0), expected_power(), 1e-9 * expected_power());
  Pm100SimFaults f;
  f.replies = {{rig.meter->stats().requests_in + 1, ReplyFault::NoReply}};
  rig.meter->set_faults(f);
  const std::size_t discarded_before = bed().discarded_urbs();
  try {
    meter->read_power(0);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout) << e.what();
    EXPECT_NE(std::string(e.what()).find("serial P0000001"), std::string::npos);
  }
  EXPECT_GT(bed().discarded_urbs(), discarded_before);  // libusb cancelled the read
  EXPECT_EQ(rig.meter->stats().aborts_in, 1u);
  // The meter is usable again and answers the new query, not the stale one.
  meter->set_wavelength(0, 532);
  EXPECT_EQ(meter->wavelength(0), 532.0);
  EXPECT_NEAR(meter->read_power(0), 1e-3 * 0.5 / kPi * std::cos(deg_to_rad(40)) * 1e-3, 1e-16);
}

TEST_F(UmockdevUsbtmc, DisconnectAndReconnect) {
  test::MeterRig rig(test::meter_config("P0000001"));
  bed().add_device(rig.meter);
  LibusbBus bus;
  auto meter = Pm100Radiometer::open(bus, "P0000001", fast_options(), rig.clock);
  meter->set_wavelength(0, 532);
  Pm100SimFaults f;
  f.disconnect_at_transfer = rig.meter->stats().transfers + 2;
  rig.meter->set_faults(f);
  try {
    meter->read_power(0);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected) << e.what();
  }
  EXPECT_TRUE(rig.meter->disconnected());
  rig.meter->reconnect();  // it powers up with default settings
  bed().replug("P0000001");
  meter->reopen();
  EXPECT_EQ(meter->wavelength(0), 635.0);
  EXPECT_NEAR(meter->read_power(0), expected_power(), 1e-9 * expected_power());
}

TEST_F(UmockdevUsbtmc, SensorCommandEndToEnd) {
  auto config = test::meter_config("P0000001");
  config.zero_idle_value = 1;
  config.zero_duration = 0ms;
  test::MeterRig rig(config);
  bed().add_device(rig.meter);
  LibusbBus bus;
  cli::SensorCommandOptions o;
  o.serial = "P0000001";
  o.meter = fast_options();
  o.clock = rig.clock;
  std::ostringstream info;
  cli::run_sensor_command(bus, o, info);
  EXPECT_NE(info.str().find("serial:       P0000001"), std::string::npos) << info.str();
  o.action = cli::SensorAction::Read;
  o.wavelength_nm = 465;
  std::ostringstream read;
  cli::run_sensor_command(bus, o, read);
  char expected[48];
  std::snprintf(expected, sizeof expected, "%.9g W\n",
                1e-3 * 0.2 / kPi * std::cos(deg_to_rad(40)) * 1e-3);
  EXPECT_EQ(read.str(), expected);
  o.action = cli::SensorAction::Zero;
  std::ostringstream zero;
  cli::run_sensor_command(bus, o, zero);
  EXPECT_NE(zero.str().find("done"), std::string::npos);
  EXPECT_GT(rig.meter->zero_offset(0), 0.0);  // zeroed with the source on: it took the signal
  o.serial = "P7777777";
  EXPECT_THROW(cli::run_sensor_command(bus, o, zero), DeviceError);
}

}  // namespace
}  // namespace gonio
