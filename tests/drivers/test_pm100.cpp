// The PM100 radiometer against the simulated meter on the in-process bus: opening by serial,
// identity, wavelength, averaging, range and auto range, saturation, dark zero with either
// reading of "done", multi-channel suffixes, READ? mode, timeout retry, reopen after a disconnect.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "gonio/drivers/pm100.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "sensor_command.hpp"
#include "test_pm100_rig.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

// P_i * f_r * cos(theta_o) * Omega_d with the rig's defaults (1 mW, 1e-3 sr) for a Lambertian
// albedo, worked out independently of the bench code.
double lambert_power(double albedo, double theta_o_deg) {
  return 1e-3 * albedo / kPi * std::cos(theta_o_deg * kPi / 180.0) * 1e-3;
}

struct Pm100OnSim : ::testing::Test {
  test::MeterRig rig;
  SimulatedBus bus{rig.clock};
  std::unique_ptr<Pm100Radiometer> meter;

  explicit Pm100OnSim(Pm100SimConfig config = test::meter_config("P0000001"),
                      pm100::Options options = {})
      : rig(config) {
    bus.add(rig.meter);
    meter = Pm100Radiometer::open(bus, config.identity.serial, options, rig.clock);
  }
};

TEST(Pm100Open, FindsTheMeterBySerialAndNamesMissingOnes) {
  test::MeterRig a(test::meter_config("P0000001"));
  auto config_b = test::meter_config("P0000002");
  config_b.identity.pid = pm100::kPidPm100D;
  config_b.identity.product = "PM100D";
  test::MeterRig b(config_b, {}, nullptr);
  SimulatedBus bus(a.clock);
  bus.add(a.meter);
  bus.add(b.meter);
  auto m = Pm100Radiometer::open(bus, "P0000002");
  EXPECT_EQ(m->serial(), "P0000002");
  EXPECT_NE(m->name().find("PM100D power meter 1313:8078 serial P0000002"), std::string::npos)
      << m->name();
  const auto info = m->info();
  EXPECT_EQ(info.model, "PM100D");
  EXPECT_EQ(info.serial, "P0000002");
  try {
    Pm100Radiometer::open(bus, "P9999999");
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
    EXPECT_NE(std::string(e.what()).find("serial P9999999"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("found: P0000001, P0000002"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Pm100Radiometer::open(bus, ""), DeviceError);  // ambiguous
  SimulatedBus empty(a.clock);
  EXPECT_THROW(Pm100Radiometer::open(empty, "P0000001"), DeviceError);
}

TEST_F(Pm100OnSim, Identity) {
  const auto info = meter->info();
  EXPECT_EQ(info.manufacturer, "Thorlabs");
  EXPECT_EQ(info.model, "PM100USB");
  EXPECT_EQ(info.serial, "P0000001");
  EXPECT_EQ(info.firmware, "1.7.0");
  EXPECT_EQ(info.sensor, "S120C,00000001,01-Jan-2026,1,18,289");
  EXPECT_EQ(info.channels, 1);
}

TEST_F(Pm100OnSim, ReadingFollowsTheRadiometricEquation) {
  // Default wavelength 635 nm: the R channel (630 nm, albedo 0.8); theta_o = 40 degrees.
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-9 * lambert_power(0.8, 40));
  rig.set_geometry(10, 0, 60, 90);
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 60), 1e-9 * lambert_power(0.8, 60));
  // Source at grazing incidence below the horizon: nothing reflected.
  rig.set_geometry(95, 0, 30, 0);
  EXPECT_EQ(meter->read_power(0), 0.0);
  rig.set_geometry(30, 0, 40, 180);
  meter->set_wavelength(0, 465);
  EXPECT_EQ(rig.meter->wavelength(0), 465.0);
  EXPECT_EQ(meter->wavelength(0), 465.0);
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.2, 40), 1e-9 * lambert_power(0.2, 40));
  EXPECT_THROW(meter->set_wavelength(0, std::nan("")), Error);
  EXPECT_THROW(meter->set_wavelength(0, 2000), DeviceError);  // the meter refuses it
  EXPECT_THROW(meter->read_power(1), Error);                  // no such channel
}

TEST_F(Pm100OnSim, AveragingAndRanges) {
  meter->set_averaging(0, 8);
  EXPECT_EQ(rig.meter->averaging(0), 8);
  EXPECT_THROW(meter->set_averaging(0, 0), Error);
  // Auto range picks the smallest decade holding 1.95e-7 W.
  EXPECT_TRUE(rig.meter->auto_range(0));
  EXPECT_DOUBLE_EQ(meter->range(0), 1e-6);
  meter->set_range(0, 5e-4);
  EXPECT_FALSE(rig.meter->auto_range(0));
  EXPECT_DOUBLE_EQ(meter->range(0), 1e-3);
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-9);
  // A range too small for the signal saturates.
  meter->set_range(0, 1e-8);
  try {
    meter->read_power(0);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::OverRange);
    EXPECT_NE(std::string(e.what()).find("saturated"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("serial P0000001"), std::string::npos);
  }
  meter->set_auto_range(0, true);
  EXPECT_TRUE(rig.meter->auto_range(0));
  EXPECT_GT(meter->read_power(0), 0.0);
  Pm100SimFaults f;
  f.saturate = true;
  rig.meter->set_faults(f);
  EXPECT_THROW(meter->read_power(0), DeviceError);
}

class Pm100Zero : public ::testing::TestWithParam<int> {};

TEST_P(Pm100Zero, WaitsForEitherReadingOfDone) {
  auto config = test::meter_config("P0000001");
  config.zero_idle_value = GetParam();
  config.zero_duration = 300ms;
  config.dark_offset_w = 2e-8;
  OpticalBenchConfig optics;
  optics.ambient_w = 1e-8;
  test::MeterRig rig(config, optics);
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  auto meter = Pm100Radiometer::open(bus, "P0000001", {}, rig.clock);
  const double signal = lambert_power(0.8, 40);
  EXPECT_NEAR(meter->read_power(0), signal + 3e-8, 1e-15);
  rig.bench->set_shutter_open(false);
  EXPECT_NEAR(meter->read_power(0), 3e-8, 1e-16);
  const auto t0 = rig.clock->now();
  meter->zero(0);
  // The zero took the meter's 300 ms of (virtual) time: the driver waited for it.
  EXPECT_GE(rig.clock->now() - t0, 300ms);
  EXPECT_LT(rig.clock->now() - t0, 400ms);
  EXPECT_NEAR(rig.meter->zero_offset(0), 3e-8, 1e-20);
  EXPECT_NEAR(meter->read_power(0), 0.0, 1e-18);
  rig.bench->set_shutter_open(true);
  EXPECT_NEAR(meter->read_power(0), signal, 1e-9 * signal);
}

INSTANTIATE_TEST_SUITE_P(IdleValues, Pm100Zero, ::testing::Values(0, 1));

TEST(Pm100Zero, TimesOutWhenTheMeterNeverFinishes) {
  auto config = test::meter_config("P0000001");
  config.zero_duration = std::chrono::hours(1);
  test::MeterRig rig(config);
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  pm100::Options o;
  o.zero_timeout = 500ms;
  auto meter = Pm100Radiometer::open(bus, "P0000001", o, rig.clock);
  try {
    meter->zero(0);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout);
    EXPECT_NE(std::string(e.what()).find("dark zero"), std::string::npos);
  }
}

TEST(Pm100MultiChannel, ChannelsAreAddressedBySuffix) {
  test::MeterRig rig(test::meter_config("P0000003", 3));
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  pm100::Options o;
  o.channels = 3;
  auto meter = Pm100Radiometer::open(bus, "P0000003", o, rig.clock);
  EXPECT_EQ(meter->channel_count(), 3);
  const double nm[3] = {630, 532, 465};
  const double albedo[3] = {0.8, 0.5, 0.2};
  for (int c = 0; c < 3; ++c) meter->set_wavelength(c, nm[c]);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(rig.meter->wavelength(c), nm[c]);
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(meter->read_power(c), lambert_power(albedo[c], 40), 1e-16) << c;
  meter->set_range(2, 1e-5);
  EXPECT_FALSE(rig.meter->auto_range(2));
  EXPECT_TRUE(rig.meter->auto_range(0));
  EXPECT_THROW(meter->read_power(3), Error);
}

TEST(Pm100ReadMode, ConfigureOnceThenRead) {
  test::MeterRig rig(test::meter_config("P0000001"));
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  pm100::Options o;
  o.read_command = pm100::ReadCommand::Read;
  o.check_errors_after_read = true;
  auto meter = Pm100Radiometer::open(bus, "P0000001", o, rig.clock);
  const auto before = rig.meter->stats().messages;
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-16);
  // CONF:POW, SYST:ERR?, READ?, SYST:ERR?
  EXPECT_EQ(rig.meter->stats().messages - before, 4u);
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-16);
  EXPECT_EQ(rig.meter->stats().messages - before, 6u);
}

TEST_F(Pm100OnSim, RetriesAReadingAfterATimeout) {
  Pm100SimFaults f;
  f.replies = {{rig.meter->stats().requests_in + 1, ReplyFault::NoReply}};
  rig.meter->set_faults(f);
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-16);
  EXPECT_EQ(rig.meter->stats().aborts_in, 1u);
}

TEST_F(Pm100OnSim, ReopensAfterADisconnect) {
  EXPECT_GT(meter->read_power(0), 0.0);
  Pm100SimFaults f;
  f.disconnect_at_transfer = rig.meter->stats().transfers + 2;
  rig.meter->set_faults(f);
  try {
    meter->read_power(0);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected);
  }
  rig.meter->reconnect();
  meter->reopen();
  EXPECT_NEAR(meter->read_power(0), lambert_power(0.8, 40), 1e-16);
}

TEST(Pm100SensorCommand, InfoReadZeroAndMissingMeter) {
  test::MeterRig rig(test::meter_config("P0000001"));
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  cli::SensorCommandOptions o;
  o.serial = "P0000001";
  o.clock = rig.clock;
  std::ostringstream info;
  cli::run_sensor_command(bus, o, info);
  EXPECT_NE(info.str().find("model:        PM100USB"), std::string::npos) << info.str();
  EXPECT_NE(info.str().find("wavelength: 635 nm"), std::string::npos) << info.str();
  o.action = cli::SensorAction::Read;
  o.count = 2;
  o.json = true;
  std::ostringstream read;
  cli::run_sensor_command(bus, o, read);
  const auto j = nlohmann::json::parse(read.str());
  ASSERT_EQ(j["readings"].size(), 2u);
  EXPECT_NEAR(j["readings"][0].get<double>(), lambert_power(0.8, 40), 1e-16);
  o.action = cli::SensorAction::Zero;
  o.json = false;
  rig.bench->set_shutter_open(false);
  std::ostringstream zero;
  cli::run_sensor_command(bus, o, zero);
  EXPECT_NE(zero.str().find("dark zero of channel 1 done"), std::string::npos);
  o.serial = "NOPE";
  std::ostringstream none;
  try {
    cli::run_sensor_command(bus, o, none);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
    EXPECT_NE(std::string(e.what()).find("no PM100-class power meter with serial NOPE"),
              std::string::npos);
  }
  EXPECT_TRUE(none.str().empty());
}

}  // namespace
}  // namespace gonio
