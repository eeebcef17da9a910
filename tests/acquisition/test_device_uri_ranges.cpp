// The simulator's URI options are range-checked when the URI is parsed, before anything is
// opened: a value out of range is an InvalidOption naming the option (as the URI writes it,
// "sim:noise") and the range it accepts; the defaults come from the option table.
#include <gtest/gtest.h>

#include <string>

#include "gonio/acquisition/device_uri.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

// The message of the InvalidOption parsing `uri` throws ("" when it throws none).
std::string usage_error(const std::string& uri) {
  try {
    (void)parse_device_uri(uri);
  } catch (const InvalidOption& e) {
    return e.what();
  }
  return "";
}

// The field of the InvalidOption parsing `uri` throws ("" when it throws none).
std::string error_field(const std::string& uri) {
  try {
    (void)parse_device_uri(uri);
  } catch (const InvalidOption& e) {
    return e.field();
  }
  return "";
}

TEST(DeviceUriRanges, ValuesInRangeAreAccepted) {
  for (const char* ok :
       {"sim:noise=0", "sim:noise=1000", "sim:noise=2.5", "sim:seed=0", "sim:seed=9000000000000000",
        "sim:drift=-1e-6", "sim:drift=1e-6", "sim:drift=0", "sim:stray=0", "sim:stray=1",
        "sim:stray=1e-5", "sim:faults=timeout:20+saturate", "sim:faults=none"})
    EXPECT_EQ(usage_error(ok), "") << ok;
  const DeviceUri uri = parse_device_uri("sim:noise=0.5,seed=3,drift=2e-10,stray=0.01");
  EXPECT_DOUBLE_EQ(sim_uri_number(uri, "noise"), 0.5);
  EXPECT_DOUBLE_EQ(sim_uri_number(uri, "seed"), 3);
  EXPECT_DOUBLE_EQ(sim_uri_number(uri, "drift"), 2e-10);
  EXPECT_DOUBLE_EQ(sim_uri_number(uri, "stray"), 0.01);
  // Defaults where the URI is silent.
  const DeviceUri bare = parse_device_uri("sim");
  EXPECT_DOUBLE_EQ(sim_uri_number(bare, "noise"), 1);
  EXPECT_DOUBLE_EQ(sim_uri_number(bare, "stray"), 0);
}

TEST(DeviceUriRanges, OutOfRangeValuesNameTheOptionAndItsRange) {
  struct Case {
    const char* uri;
    const char* option;
    const char* range;
  };
  for (const Case& c :
       {Case{"sim:noise=-1", "noise", "0 to 1000"}, Case{"sim:noise=1e308", "noise", "0 to 1000"},
        Case{"sim:noise=inf", "noise", "0 to 1000"}, Case{"sim:noise=nan", "noise", "0 to 1000"},
        Case{"sim:noise=lots", "noise", "0 to 1000"}, Case{"sim:seed=-3", "seed", "whole number"},
        Case{"sim:seed=1.5", "seed", "whole number"},
        Case{"sim:seed=1e300", "seed", "whole number"},
        Case{"sim:drift=1", "drift", "-1e-6 to 1e-6"},
        Case{"sim:drift=-1e-3", "drift", "-1e-6 to 1e-6"}, Case{"sim:stray=-5", "stray", "0 to 1"},
        Case{"sim:stray=2", "stray", "0 to 1"},
        Case{"sim:material=glossy,stray=1e308", "stray", "0 to 1"}}) {
    const std::string msg = usage_error(c.uri);
    ASSERT_FALSE(msg.empty()) << c.uri;
    EXPECT_NE(msg.find(c.uri), std::string::npos) << msg;
    EXPECT_NE(msg.find(std::string(c.option) + " must be"), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.range), std::string::npos) << msg;
    EXPECT_EQ(error_field(c.uri), "sim:" + std::string(c.option));
  }
}

TEST(DeviceUriRanges, EveryNumericOptionHasADefaultInItsRange) {
  const DeviceUri bare = parse_device_uri("sim");
  for (const auto& o : kSimUriOptions) {
    if (!o.numeric) continue;
    SCOPED_TRACE(std::string(o.name));
    const double v = sim_uri_number(bare, o.name);
    EXPECT_GE(v, o.min);
    EXPECT_LE(v, o.max);
  }
  EXPECT_EQ(sim_uri_text(bare, "material"), "plastic");
  EXPECT_THROW(sim_uri_number(bare, "material"), Error);
}

TEST(DeviceUriRanges, TheUriAsAWholeIsTheDeviceField) {
  for (const char* bad :
       {"serial:x", "sim:colour=red", "sim:seed", "sim:seed=1,seed=2", "usb:material=x"})
    EXPECT_EQ(error_field(bad), "device") << bad;
  EXPECT_NE(usage_error("sim:colour=red").find("known: material, noise, seed"), std::string::npos)
      << usage_error("sim:colour=red");
}

TEST(DeviceUriRanges, FaultListsAreCheckedWithTheUri) {
  const std::string msg = usage_error("sim:faults=explode");
  ASSERT_FALSE(msg.empty());
  EXPECT_NE(msg.find("sim:faults=explode"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown fault 'explode'"), std::string::npos) << msg;
  EXPECT_EQ(error_field("sim:faults=explode"), "sim:faults");
  EXPECT_FALSE(usage_error("sim:faults=timeout:1").empty());
}

}  // namespace
}  // namespace gonio
