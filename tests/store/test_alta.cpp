// ALTA data files: every supported parametrization, vertical segments, the binary variant,
// malformed headers, and rows at or below the horizon (kept on it, or skipped and reported).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "gonio/core/error.hpp"
#include "gonio/store/alta.hpp"

using namespace gonio::store;

using namespace gonio;

namespace {
SampleSet parse(const std::string& s) {
  return parse_alta({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "t.alta");
}
}  // namespace

TEST(Alta, RusinkiewiczThreeAnglesWithIntervals) {
  const auto s = parse(
      "#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n#PARAM_OUT INV_STERADIAN\n#VS 2\n#ALTA END HEADER\n"
      "# a comment\n0.1 0.3 1.2  0.5 0.4 0.7\n0.0 0.5 0.0 2.0 1.9 2.1\n");
  ASSERT_EQ(s.size(), 2u);
  ASSERT_TRUE(s.has_sigma());
  EXPECT_DOUBLE_EQ(s.value(0)[0], 0.5);
  EXPECT_NEAR(s.sigma(0)[0], 0.15, 1e-12);
  const HalfDiff hd = to_half_diff(s.direction(0).wi(), s.direction(0).wo());
  EXPECT_NEAR(hd.theta_h, 0.1, 1e-9);
  EXPECT_NEAR(hd.theta_d, 0.3, 1e-9);
  EXPECT_NEAR(hd.phi_d, 1.2, 1e-9);
  // theta_h = 0, theta_d = 0.5, phi_d = 0: wi at theta 0.5 in the x-z plane, wo its mirror.
  EXPECT_NEAR(s.theta_i()[1], 0.5, 1e-12);
  EXPECT_NEAR(s.theta_o()[1], 0.5, 1e-12);
}

TEST(Alta, OtherParametrizations) {
  {
    const auto s = parse(
        "#DIM 4 3\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n#PARAM_OUT RGB_COLOR\n"
        "0.2 0.5 0.7 3.0 0.1 0.2 0.3\n");
    ASSERT_EQ(s.size(), 1u);
    EXPECT_EQ(s.channel_count(), 3u);
    EXPECT_NEAR(s.theta_i()[0], 0.2, 1e-12);
    EXPECT_NEAR(s.phi_i()[0], 0.5, 1e-12);
    EXPECT_NEAR(s.phi_o()[0], 3.0, 1e-12);
    EXPECT_DOUBLE_EQ(s.value(2)[0], 0.3);
  }
  {
    // theta_l = 0.4, theta_v = 0.6 at dphi = 0.5: inputs 0.4, 0.6 cos 0.5, 0.6 sin 0.5.
    const std::string row = "0.4 " + std::to_string(0.6 * std::cos(0.5)) + " " +
                            std::to_string(0.6 * std::sin(0.5)) + " 2.0\n";
    const auto s = parse(
        "#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n#PARAM_OUT "
        "INV_STERADIAN_COSINE_FACTOR\n" +
        row);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_NEAR(s.theta_o()[0], 0.6, 1e-6);
    EXPECT_NEAR(s.phi_o()[0] - s.phi_i()[0], 0.5, 1e-6);
    EXPECT_NEAR(s.value(0)[0], 2.0 / std::cos(0.4), 1e-9);  // cosine factor removed
  }
  {
    const auto s = parse(
        "#DIM 6 1\n#PARAM_IN CARTESIAN\n#VS 1\n0 0 2  1 0 1  0.25 0.01\n"
        "0 0 -1 0 0 1 0.3 0.01\n");
    ASSERT_EQ(s.size(), 1u);  // the second row is below the horizon
    EXPECT_NEAR(s.theta_i()[0], 0.0, 1e-12);
    EXPECT_NEAR(s.theta_o()[0], kPi / 4, 1e-12);
    EXPECT_DOUBLE_EQ(s.sigma(0)[0], 0.01);
  }
  {
    const auto s = parse("#DIM 4 1\n#PARAM_IN RUSIN_TH_PH_TD_PD\n0.2 1.0 0.3 0.4 1.5\n");
    const HalfDiff hd = to_half_diff(s.direction(0).wi(), s.direction(0).wo());
    EXPECT_NEAR(hd.phi_h, 1.0, 1e-9);
    EXPECT_NEAR(hd.theta_d, 0.3, 1e-9);
  }
}

TEST(Alta, BinaryVariant) {
  std::string s =
      "#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n#FORMAT binary\n#VERSION 0\n"
      "#PRECISION ieee754-double\n#SAMPLE_COUNT 2\n#ENDIAN little\n#BEGIN_STREAM\n";
  const double rows[8] = {0.1, 0.2, 0.3, 1.5, 0.2, 0.3, 0.4, 2.5};
  s.append(reinterpret_cast<const char*>(rows), sizeof rows);
  s += "\n#END_STREAM\n";
  const auto set = parse(s);
  ASSERT_EQ(set.size(), 2u);
  EXPECT_DOUBLE_EQ(set.value(0)[1], 2.5);
  // A sample count beyond the data is refused.
  std::string forged = s;
  forged.replace(forged.find("#SAMPLE_COUNT 2"), 15, "#SAMPLE_COUNT 9");
  EXPECT_THROW(parse(forged), Error);
}

TEST(Alta, MalformedFiles) {
  EXPECT_THROW(parse("#DIM 3 1\n#PARAM_IN NOPE\n0 0 0 1\n"), Error);
  EXPECT_THROW(parse("#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 0 1\n"), Error);
  EXPECT_THROW(parse("#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 0 x 1\n"), Error);
  EXPECT_THROW(parse("#DIM 4 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 0 0 0 1\n"), Error);
  EXPECT_THROW(parse("#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 0 nan 1\n"), Error);
  try {
    parse("#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 0 0 1\n0 0 1\n");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.alta:4"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(looks_like_alta(std::vector<uint8_t>{'#', 'D', 'I', 'M', ' ', '3'}));
  EXPECT_FALSE(looks_like_alta(std::vector<uint8_t>{'t', 'h', 'e'}));
}

TEST(Alta, VerticalSegmentsZeroOneTwoAndXyz) {
  {
    const auto s = parse(
        "#DIM 3 3\n#PARAM_IN RUSIN_TH_TD_PD\n#PARAM_OUT XYZ_COLOR\n#VS 0\n"
        "0.1 0.2 0.3  0.4 0.5 0.6\n");
    ASSERT_EQ(s.size(), 1u);
    EXPECT_FALSE(s.has_sigma());
    ASSERT_EQ(s.channel_count(), 3u);
    EXPECT_EQ(s.channels()[0].name, "X");
    EXPECT_EQ(s.channels()[2].name, "Z");
    EXPECT_DOUBLE_EQ(s.value(1)[0], 0.5);
  }
  {
    // One entry per output: none, a radius, min and max.
    const auto s = parse(
        "#DIM 3 3\n#PARAM_IN RUSIN_TH_TD_PD\n#PARAM_OUT RGB_COLOR\n#VS 0 1 2\n"
        "0.1 0.2 0.3  0.4  0.5 0.05  0.6 0.5 0.9\n");
    ASSERT_EQ(s.size(), 1u);
    ASSERT_TRUE(s.has_sigma());
    EXPECT_DOUBLE_EQ(s.value(0)[0], 0.4);
    EXPECT_DOUBLE_EQ(s.sigma(0)[0], 0.0);
    EXPECT_DOUBLE_EQ(s.value(1)[0], 0.5);
    EXPECT_DOUBLE_EQ(s.sigma(1)[0], 0.05);
    EXPECT_DOUBLE_EQ(s.value(2)[0], 0.6);
    EXPECT_NEAR(s.sigma(2)[0], 0.2, 1e-12);
  }
  EXPECT_THROW(parse("#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n#VS 3\n0 0 0 1 1 1 1\n"), Error);
  EXPECT_THROW(parse("#DIM 3 2\n#PARAM_IN RUSIN_TH_TD_PD\n#PARAM_OUT XYZ_COLOR\n0 0 0 1 1\n"),
               Error);
}

namespace {
// Expects parse to throw an Error naming `where` and containing `what`.
void expect_refused(const std::string& text, const char* where, const char* what) {
  try {
    parse(text);
    FAIL() << "accepted:\n" << text;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(where), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}
}  // namespace

TEST(Alta, RowsOutsideTheirRangesAreRefusedWithTheLine) {
  const std::string rusin = "#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n#PARAM_OUT INV_STERADIAN\n";
  expect_refused(rusin + "0.1 0.2 0.3 1\n5 0.2 0.3 1\n", "t.alta:5", "theta_h");
  expect_refused(rusin + "-0.3 0.2 0.3 1\n", "t.alta:4", "outside [0, pi/2]");
  expect_refused(rusin + "0.1 0.2 9 1\n", "t.alta:4", "phi_d");
  expect_refused("#DIM 4 1\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n0.2 0 1.7 3 1\n", "t.alta:3",
                 "theta_v");
  expect_refused("#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0.2 1.5 1.5 1\n", "t.alta:3",
                 "theta_v");
  // A value that the cosine factor makes infinite.
  expect_refused(
      "#DIM 6 1\n#PARAM_IN CARTESIAN\n#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n1 0 1e-300 0 0 1 "
      "1e10\n",
      "t.alta:4", "not a finite number");
  // Confidence radii and intervals the wrong way round.
  expect_refused(rusin + "#VS 1\n0.1 0.2 0.3 1 -0.1\n", "t.alta:5", "negative");
  expect_refused(rusin + "#VS 2\n0.1 0.2 0.3 1 1.2 0.8\n", "t.alta:5", "ends below its start");
  // Hexadecimal is not a decimal number.
  expect_refused(rusin + "0.1 0.2 0.3 0x10\n", "t.alta:4", "field 4 is not a number");
}

TEST(Alta, OnlyAnEndHeaderLineEndsTheHeader) {
  // A comment that mentions the words leaves the header open: the #PARAM_OUT after it counts.
  const SampleSet s = parse(
      "#DIM 3 1\n# this comment says END HEADER but is not the end\n#PARAM_IN RUSIN_TH_TD_PD\n"
      "#PARAM_OUT INV_STERADIAN_COSINE_FACTOR\n#ALTA END HEADER\n0.1 0.2 0.3 +0.5\n");
  ASSERT_EQ(s.size(), 1u);
  const Vec3 wi = s.direction(0).wi();
  EXPECT_NEAR(s.value(0)[0], 0.5 / wi.z(), 1e-12);
}

TEST(Alta, DetectionNeedsTheDimLineOrALongHeader) {
  const auto bytes = [](const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); };
  // A CSV whose comment starts like an ALTA keyword is still a CSV.
  EXPECT_FALSE(
      looks_like_alta(bytes("#FORMAT of this file: CSV\ntheta_i,phi_i,theta_o,phi_o,Y\n")));
  EXPECT_FALSE(looks_like_alta(bytes("#DIMENSIONS noted\ntheta_i,phi_i,theta_o,phi_o,Y\n")));
  EXPECT_TRUE(
      looks_like_alta(bytes("# measured in 2026\n#FORMAT ALTA\n#DIM 3 1\n0.1 0.2 0.3 1\n")));
  // A head that ends inside a header of comments and keywords, before its #DIM line.
  EXPECT_TRUE(looks_like_alta(
      bytes("#ALTA HEADER BEGIN\n#PARAM_IN RUSIN_TH_TD_PD\n# " + std::string(100, 'c'))));
}

namespace {
std::string exact(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}
SampleSet parse_reported(const std::string& s, AltaReadReport& report) {
  return parse_alta({reinterpret_cast<const uint8_t*>(s.data()), s.size()}, "t.alta", &report);
}
}  // namespace

// Rows at the horizon, and just past it by rounding (theta_v from its projections rounds to a
// little over pi/2), are kept on it; rows below the horizon are skipped, counted and named;
// rows further past than the tolerance are refused with their line.
TEST(Alta, RowsAtAndJustPastTheHorizonAreKeptAndSkippedRowsAreReported) {
  const double h = kPi / 2;
  {
    // theta_l = 0.3; theta_v = pi/2 exactly, 1e-9 past it and 5e-7 past it, at dphi = 0, 0.7, pi/4.
    std::string text = "#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n";
    text += "0.3 " + exact(h) + " 0 1.5\n";
    text += "0.3 " + exact((h + 1e-9) * std::cos(0.7)) + " " + exact((h + 1e-9) * std::sin(0.7)) +
            " 1.5\n";
    text += "0.3 " + exact((h + 5e-7) * std::sqrt(0.5)) + " " + exact((h + 5e-7) * std::sqrt(0.5)) +
            " 1.5\n";
    text += "0.3 0.4 0.2 1.5\n";
    AltaReadReport report;
    const SampleSet s = parse_reported(text, report);
    ASSERT_EQ(s.size(), 4u);
    EXPECT_EQ(report.rows, 4u);
    EXPECT_EQ(report.below_horizon, 0u);
    EXPECT_GE(report.clamped, 2u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_NEAR(s.theta_o()[i], h, 1e-12) << "row " << i;
      EXPECT_LE(s.theta_o()[i], h) << "row " << i;
      EXPECT_GE(s.direction(i).wo().z(), 0.0) << "row " << i;
    }
    EXPECT_NEAR(s.phi_o()[1] - s.phi_i()[1], 0.7, 1e-9);
    EXPECT_NEAR(s.phi_o()[2] - s.phi_i()[2], kPi / 4, 1e-9);
    const auto notes = report.notes();
    ASSERT_EQ(notes.size(), 1u);
    EXPECT_NE(notes[0].find("t.alta: "), std::string::npos) << notes[0];
    EXPECT_NE(notes[0].find("past the horizon"), std::string::npos) << notes[0];
  }
  {
    // Both polar angles at and just past pi/2 in spherical coordinates.
    const std::string text = "#DIM 4 1\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n" + exact(h) + " 0 " +
                             exact(h + 3e-7) + " 3 0.5\n0.2 0 1.5707964 1 0.5\n";
    AltaReadReport report;
    const SampleSet s = parse_reported(text, report);
    ASSERT_EQ(s.size(), 2u);
    EXPECT_NEAR(s.theta_i()[0], h, 1e-12);
    EXPECT_NEAR(s.theta_o()[0], h, 1e-12);
    EXPECT_NEAR(s.theta_o()[1], h, 1e-12);
    EXPECT_EQ(report.clamped, 2u);
  }
  {
    // Rusinkiewicz: theta_h = 0, theta_d just past pi/2 puts both directions on the horizon.
    const std::string text =
        "#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0 " + exact(h + 2e-7) + " 0.5 0.25\n0.1 0.2 0.3 1\n";
    AltaReadReport report;
    const SampleSet s = parse_reported(text, report);
    ASSERT_EQ(s.size(), 2u);
    EXPECT_NEAR(s.theta_i()[0], h, 1e-9);
    EXPECT_NEAR(s.theta_o()[0], h, 1e-9);
  }
  {
    // Cartesian: a light direction exactly on the horizon is kept; one below it is skipped and
    // named.
    const std::string text =
        "#DIM 6 1\n#PARAM_IN CARTESIAN\n1 0 0  0 0 1  0.25\n0 0.6 -0.8  0 0 1  0.3\n"
        "0 0 1  0 1 -1e-9  0.2\n0 0 1  0 0 1  0.1\n0 0 1  1 0 -0.5  0.1\n";
    AltaReadReport report;
    const SampleSet s = parse_reported(text, report);
    ASSERT_EQ(s.size(), 3u);
    EXPECT_NEAR(s.theta_i()[0], h, 1e-12);
    EXPECT_NEAR(s.theta_o()[1], h, 1e-12);
    EXPECT_EQ(report.rows, 5u);
    EXPECT_EQ(report.clamped, 2u);
    EXPECT_EQ(report.below_horizon, 2u);
    EXPECT_EQ(report.first_below_horizon, "t.alta:4");
    const auto notes = report.notes();
    ASSERT_EQ(notes.size(), 2u);
    EXPECT_NE(notes[0].find("2 rows of 5 skipped"), std::string::npos) << notes[0];
    EXPECT_NE(notes[0].find("below the horizon"), std::string::npos) << notes[0];
    EXPECT_NE(notes[0].find("t.alta:4"), std::string::npos) << notes[0];
  }
  // Further past than the tolerance: refused, naming the line.
  expect_refused("#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0.3 0.1 0.1 1\n0.3 1.5708 0 1\n",
                 "t.alta:4", "theta_v");
  expect_refused("#DIM 4 1\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n0.2 0 1.5708 3 1\n", "t.alta:3",
                 "theta_v");
}
