// Rig files: the default simulated rig, JSON round trips, the shipped rigs/sim-rig.json, and
// clear errors for bad files (unknown keys among them).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "gonio/acquisition/rig.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

fs::path temp_file(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("gonio_test_rig_" + name);
  std::ofstream(p) << text;
  return p;
}

std::string error_of(const nlohmann::json& j) {
  try {
    rig_from_json(j, "bad.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Rig, DefaultIsValidAndHasTheSimulatedHardware) {
  const Rig rig = default_sim_rig();
  EXPECT_NO_THROW(validate_rig(rig, "<default rig>"));
  ASSERT_EQ(rig.axes.size(), 4u);
  EXPECT_EQ(rig.axis(Axis::Omega).serial, "55000001");
  EXPECT_EQ(rig.axis(Axis::Delta).serial, "55000004");
  EXPECT_NEAR(rig.axis(Axis::Tau).counts_per_degree, 136533.333333, 1e-5);
  EXPECT_FALSE(rig.radiometer.serial.empty());
}

TEST(Rig, SolidAngleOfTheAperture) {
  DetectorConfig d;
  d.aperture_radius_mm = 3;
  d.distance_mm = 4;
  // 2 pi (1 - 4 / 5) by hand.
  EXPECT_NEAR(d.solid_angle_sr(), 2 * kPi * 0.2, 1e-14);
  // Far away it tends to the projected area over the squared distance.
  d.aperture_radius_mm = 2.5;
  d.distance_mm = 250;
  EXPECT_NEAR(d.solid_angle_sr() / (kPi * 2.5 * 2.5 / (250.0 * 250.0)), 1.0, 1e-4);
}

TEST(Rig, JsonRoundTrip) {
  Rig rig = default_sim_rig();
  rig.name = "lab";
  rig.axes[1].max_velocity_deg_s = 7.5;
  rig.axes[3].min_deg = -150;
  rig.radiometer.channels = {{"R", 630.0}, {"G", std::nullopt}};
  rig.isotropic_only = true;
  // Every per-axis field, the detector and the source survive with their values.
  rig.axes[0].serial = "27001234";
  rig.axes[0].stage_model = "PRM1-Z8";
  rig.axes[0].counts_per_degree = 1919.6418578623391;
  rig.axes[2].home_offset_deg = -12.25;
  rig.axes[2].acceleration_deg_s2 = 3.5;
  rig.axes[3].settle_s = 0.4;
  rig.detector.aperture_radius_mm = 1.5;
  rig.detector.distance_mm = 310;
  rig.source.min_detector_separation_deg = 7;
  rig.source.beam_power_w = 2e-3;
  const fs::path p = fs::temp_directory_path() / "gonio_test_rig_roundtrip.json";
  write_rig(p, rig);
  const Rig back = read_rig(p);
  EXPECT_EQ(to_json(back), to_json(rig));
  EXPECT_EQ(back.radiometer.channels, rig.radiometer.channels);
  EXPECT_EQ(back.axis(Axis::Tau).max_velocity_deg_s, 7.5);
  EXPECT_EQ(back.axis(Axis::Omega).serial, "27001234");
  EXPECT_EQ(back.axis(Axis::Omega).stage_model, "PRM1-Z8");
  EXPECT_EQ(back.axis(Axis::Omega).counts_per_degree, 1919.6418578623391);
  EXPECT_EQ(back.axis(Axis::Phi).home_offset_deg, -12.25);
  EXPECT_EQ(back.axis(Axis::Phi).acceleration_deg_s2, 3.5);
  EXPECT_EQ(back.axis(Axis::Delta).settle_s, 0.4);
  EXPECT_EQ(back.axis(Axis::Delta).min_deg, -150);
  EXPECT_EQ(back.detector.aperture_radius_mm, 1.5);
  EXPECT_EQ(back.detector.distance_mm, 310);
  EXPECT_EQ(back.source.min_detector_separation_deg, 7);
  EXPECT_EQ(back.source.beam_power_w, 2e-3);
  EXPECT_TRUE(back.isotropic_only);
  fs::remove(p);
}

TEST(Rig, AxesMayComeInAnyOrder) {
  nlohmann::json j = to_json(default_sim_rig());
  std::swap(j["axes"][0], j["axes"][3]);
  const Rig rig = rig_from_json(j, "swapped.json");
  EXPECT_EQ(rig.axis(Axis::Omega).serial, "55000001");
  EXPECT_EQ(rig.axis(Axis::Delta).serial, "55000004");
}

TEST(Rig, ShippedSimRigMatchesTheEmbeddedDefault) {
  const Rig shipped = read_rig(fs::path(GONIO_SOURCE_DIR) / "rigs" / "sim-rig.json");
  EXPECT_EQ(to_json(shipped), to_json(default_sim_rig()));
}

TEST(Rig, ErrorsNameTheFileAndTheProblem) {
  const nlohmann::json good = to_json(default_sim_rig());
  auto with = [&](auto edit) {
    nlohmann::json j = good;
    edit(j);
    return error_of(j);
  };
  std::string e = with([](nlohmann::json& j) { j["axes"].erase(2); });
  EXPECT_NE(e.find("bad.json"), std::string::npos) << e;
  EXPECT_NE(e.find("4"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][1]["axis"] = "omega"; });
  EXPECT_NE(e.find("twice"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][1]["serial"] = "55000001"; });
  EXPECT_NE(e.find("more than one axis"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][0]["serial"] = "5500"; });
  EXPECT_NE(e.find("8-digit"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][2]["max_velocity_deg_s"] = -1; });
  EXPECT_NE(e.find("max_velocity_deg_s"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][2]["min_deg"] = 200; });
  EXPECT_NE(e.find("min_deg"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][0]["settle_s"] = "slow"; });
  EXPECT_NE(e.find("must be a number"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["axes"][0]["velocity"] = 3; });
  EXPECT_NE(e.find("unknown key \"velocity\""), std::string::npos) << e;
  // A misspelt key is refused by name, wherever it is, rather than read as a default.
  e = with([](nlohmann::json& j) { j["omegaa"] = 1; });
  EXPECT_NE(e.find("rig file bad.json: unknown key \"omegaa\" in the rig"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["detector"]["distance"] = 200; });
  EXPECT_NE(e.find("unknown key \"distance\" in detector"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["radiometer"]["channels"][0]["wavelength"] = 550; });
  EXPECT_NE(e.find("unknown key \"wavelength\" in radiometer channels[0]"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["detector"]["aperture_radius_mm"] = 0; });
  EXPECT_NE(e.find("aperture"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j.erase("detector"); });
  EXPECT_NE(e.find("detector"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["radiometer"]["channels"] = nlohmann::json::array(); });
  EXPECT_NE(e.find("channel"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["radiometer"]["averaging"] = 0; });
  EXPECT_NE(e.find("averaging"), std::string::npos) << e;
  e = with([](nlohmann::json& j) { j["source"]["min_detector_separation_deg"] = 120; });
  EXPECT_NE(e.find("min_detector_separation_deg"), std::string::npos) << e;
  EXPECT_NE(error_of(nlohmann::json::array()).find("object"), std::string::npos);
}

TEST(Rig, UnreadableAndMalformedFiles) {
  try {
    read_rig("/nonexistent/dir/rig.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/rig.json"), std::string::npos);
  }
  const fs::path p = temp_file("broken.json", "{\"name\": \"x\", ");
  try {
    read_rig(p);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("JSON"), std::string::npos);
  }
  fs::remove(p);
}

}  // namespace
}  // namespace gonio
