// ASTM E1392-style text files: reading the Cornell / ALTA layout, writing and reading back
// exactly, and hostile input refused with the file, line and reason.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "gonio/core/error.hpp"
#include "gonio/store/astm.hpp"
#include "gonio/store/io.hpp"
#include "store_test_util.hpp"

using namespace gonio;
using namespace gonio::store;

namespace {
AstmContents parse(const std::string& s) {
  return parse_astm({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "t.astm");
}

std::string error_of(const std::string& s) {
  try {
    parse(s);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Astm, ReadsTheCornellLayout) {
  const auto c = parse(
      "LAB_NAME Cornell Light Measurement Laboratory\n"
      "SAMPLE_NAME \"blue paint\"\n"
      "NUM_POINTS 2\n"
      "VARS theta_i,phi_i,theta_s,phi_s,R,G,B\n"
      "0.1,0,0.2,3.14159,0.5,0.25,0.125\n"
      "0.3, -1.5, 0.4, -0.5, 1e-2, 2e-2, 3e-2\n");
  ASSERT_EQ(c.samples.size(), 2u);
  EXPECT_EQ(c.samples.channels(), rgb_channels());
  EXPECT_EQ(c.header["LAB_NAME"], "Cornell Light Measurement Laboratory");
  EXPECT_EQ(c.header["SAMPLE_NAME"], "blue paint");
  EXPECT_DOUBLE_EQ(c.samples.theta_o()[0], 0.2);
  EXPECT_DOUBLE_EQ(c.samples.value(2)[0], 0.125);
  // Negative azimuths wrap by 2 pi.
  EXPECT_NEAR(c.samples.phi_i()[1], 2 * kPi - 1.5, 1e-15);
  EXPECT_NEAR(c.samples.phi_o()[1], 2 * kPi - 0.5, 1e-15);
  EXPECT_DOUBLE_EQ(c.samples.value(1)[1], 2e-2);
}

TEST(Astm, ThreeAnglesAndSpectralColumns) {
  const auto c = parse("VARS theta_i,theta_s,phi_s,450nm,550nm\n0.5,0.5,3.0,0.1,0.2\n");
  ASSERT_EQ(c.samples.size(), 1u);
  ASSERT_EQ(c.samples.channel_count(), 2u);
  EXPECT_EQ(c.samples.channels()[1].name, "550nm");
  ASSERT_TRUE(c.samples.channels()[1].wavelength_nm);
  EXPECT_DOUBLE_EQ(*c.samples.channels()[1].wavelength_nm, 550.0);
  EXPECT_DOUBLE_EQ(c.samples.phi_i()[0], 0.0);
  EXPECT_DOUBLE_EQ(c.samples.phi_o()[0], 3.0);
}

TEST(Astm, WritesAndReadsBackExactly) {
  SampleSet s(rgb_channels(), false);
  for (int k = 0; k < 50; ++k) {
    const double v[3] = {0.1 * k + 1.0 / 3.0, std::sqrt(2.0) * k, 1e-300 * k};
    s.push_back({0.01 * k, 0.1 * k, 1.5 - 0.02 * k, 6.2 - 0.1 * k}, v);
  }
  nlohmann::json header = {{"SAMPLE_NAME", "test sample"}, {"bad key", "dropped"}};
  const std::string text = format_astm(s, header);
  EXPECT_NE(text.find("NUM_POINTS 50\n"), std::string::npos);
  EXPECT_NE(text.find("VARS theta_i,phi_i,theta_s,phi_s,R,G,B\n"), std::string::npos);
  EXPECT_EQ(text.find("bad key"), std::string::npos);
  const auto back = parse(text);
  ASSERT_EQ(back.samples.size(), s.size());
  EXPECT_EQ(back.header["SAMPLE_NAME"], "test sample");
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(back.samples.theta_i()[i], s.theta_i()[i]);
    EXPECT_EQ(back.samples.phi_i()[i], s.phi_i()[i]);
    EXPECT_EQ(back.samples.theta_o()[i], s.theta_o()[i]);
    EXPECT_EQ(back.samples.phi_o()[i], s.phi_o()[i]);
    for (int c = 0; c < 3; ++c) EXPECT_EQ(back.samples.value(c)[i], s.value(c)[i]);
  }
}

TEST(Astm, IsASampleFormatWithItsExtension) {
  const auto dir = test::temp_dir("astm");
  const auto path = dir / "m.astm";
  SampleSet s(rgb_channels(), false);
  const double v[3] = {0.5, 0.25, 0.125};
  s.push_back({0.2, 0.0, 0.3, kPi}, v);
  write_samples(path, s);
  EXPECT_EQ(detect_format(path), SampleFormat::Astm);
  const SampleSet back = read_samples(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back.value(2)[0], 0.125);
  std::filesystem::remove_all(dir);
}

TEST(Astm, DetectionLooksForAKeyedHeaderAndVars) {
  const auto head = [](const std::string& s) {
    return std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(s.data()), s.size());
  };
  EXPECT_TRUE(looks_like_astm(head("SAMPLE_NAME x\nVARS theta_i,phi_i,theta_s,phi_s,Y\n")));
  EXPECT_FALSE(looks_like_astm(head("theta_i,phi_i,theta_o,phi_o,R\n1,2,3,4,5\n")));
  EXPECT_FALSE(looks_like_astm(head("SAMPLE_NAME x\n0.1,0.2\n")));
}

TEST(Astm, HostileInputIsRefusedNamingFileLineAndReason) {
  const std::string vars = "VARS theta_i,phi_i,theta_s,phi_s,Y\n";
  EXPECT_NE(error_of("SAMPLE_NAME x\n").find("t.astm: ASTM header has no VARS line"),
            std::string::npos);
  EXPECT_NE(error_of(vars + "0.1,0,0.2\n").find("t.astm:2: 3 columns, VARS names 5"),
            std::string::npos);
  EXPECT_NE(error_of(vars + "0.1,0,0.2,0,abc\n").find("t.astm:2: column Y is not a number"),
            std::string::npos);
  EXPECT_NE(error_of(vars + "0.1,0,0.2,0,nan\n").find("not a finite number"), std::string::npos);
  EXPECT_NE(error_of(vars + "0.1,0,0.2,0,inf\n").find("not a finite number"), std::string::npos);
  EXPECT_NE(error_of(vars + "1.7,0,0.2,0,1\n").find("theta_i = 1.7"), std::string::npos);
  EXPECT_NE(error_of(vars + "0.1,0,0.2,100,1\n").find("phi_s = 100"), std::string::npos);
  EXPECT_NE(error_of("NUM_POINTS 3\n" + vars + "0.1,0,0.2,0,1\n").find("NUM_POINTS says 3"),
            std::string::npos);
  EXPECT_NE(error_of("NUM_POINTS 1\n" + vars + "0.1,0,0.2,0,1\n0.1,0,0.2,0,1\n")
                .find("t.astm:4: more rows than NUM_POINTS 1"),
            std::string::npos);
  EXPECT_NE(error_of("NUM_POINTS 1e300\n" + vars).find("NUM_POINTS must be a whole number"),
            std::string::npos);
  EXPECT_NE(error_of("VARS a,b,c,d,e\n").find("VARS must start with theta_i"), std::string::npos);
  EXPECT_NE(error_of("VARS theta_i,phi_i,theta_s,phi_s\n").find("no value column"),
            std::string::npos);
  EXPECT_NE(error_of("VARS theta_i,phi_i,theta_s,phi_s,Y,Y\n").find("twice"), std::string::npos);
  EXPECT_NE(error_of("0.1,0,0.2,0,1\n").find("t.astm:1: expected a KEY value"), std::string::npos);
  EXPECT_NE(error_of(std::string("VARS theta_i\0", 13)).find("NUL"), std::string::npos);
}
