// CSV sample files: every validation rule, comments and directives, free column order, and
// exact round trips of the writer.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"

namespace gonio {
namespace {

// Expects parse_csv to throw an Error whose message contains every fragment.
void expect_rejected(const std::string& text, std::initializer_list<const char*> fragments,
                     CsvReadOptions opts = {}) {
  try {
    (void)parse_csv(text, "in.csv", opts);
    FAIL() << "accepted:\n" << text;
  } catch (const Error& e) {
    const std::string msg = e.what();
    for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg;
  }
}

const std::string kHeader = "theta_i,phi_i,theta_o,phi_o,R,G\n";

TEST(Csv, ReadsValuesInDegreesToRadians) {
  const SampleSet s = parse_csv(kHeader + "30,0,45,180,0.5,0.25\n10,-90,20,370,1e-3,2\n", "x");
  ASSERT_EQ(s.size(), 2u);
  ASSERT_EQ(s.channel_count(), 2u);
  EXPECT_EQ(s.channels()[0].name, "R");
  EXPECT_DOUBLE_EQ(s.theta_i()[0], kPi / 6);
  EXPECT_DOUBLE_EQ(s.phi_o()[0], kPi);
  EXPECT_DOUBLE_EQ(s.value(1)[0], 0.25);
  // phi normalised on input: -90 -> 270, 370 -> 10.
  EXPECT_NEAR(s.phi_i()[1], deg_to_rad(270), 1e-15);
  EXPECT_NEAR(s.phi_o()[1], deg_to_rad(10), 1e-14);
  EXPECT_FALSE(s.has_sigma());
}

TEST(Csv, ColumnOrderIsFreeNamesDecide) {
  const SampleSet s =
      parse_csv("sigma_G,G,phi_o,theta_o,R,phi_i,theta_i,sigma_R\n0.2,2,180,45,1,0,30,0.1\n", "x");
  ASSERT_EQ(s.size(), 1u);
  ASSERT_TRUE(s.has_sigma());
  EXPECT_EQ(s.channels()[0].name, "G");
  EXPECT_EQ(s.channels()[1].name, "R");
  EXPECT_DOUBLE_EQ(s.value(0)[0], 2);
  EXPECT_DOUBLE_EQ(s.value(1)[0], 1);
  EXPECT_DOUBLE_EQ(s.sigma(0)[0], 0.2);
  EXPECT_DOUBLE_EQ(s.sigma(1)[0], 0.1);
  EXPECT_DOUBLE_EQ(s.theta_i()[0], deg_to_rad(30));
  EXPECT_DOUBLE_EQ(s.theta_o()[0], deg_to_rad(45));
}

TEST(Csv, CommentsBlankLinesCrlfAndBom) {
  const std::string text = "\xEF\xBB\xBF# a comment before the header\r\n" +
                           std::string("theta_i,phi_i,theta_o,phi_o,Y\r\n") +
                           "# between rows, with, commas\r\n10,0,10,180,0.5\r\n\r\n  # indented "
                           "comment\n20,0,20,180, 0.25 \n";
  const SampleSet s = parse_csv(text, "x");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s.value(0)[1], 0.25);
}

TEST(Csv, MissingAngleColumn) {
  expect_rejected("theta_i,phi_i,theta_o,R\n1,2,3,4\n", {"in.csv:1:", "phi_o"});
}

TEST(Csv, NoChannelColumn) {
  expect_rejected("theta_i,phi_i,theta_o,phi_o\n1,2,3,4\n", {"in.csv:1:", "no channel"});
}

TEST(Csv, DuplicateColumn) {
  expect_rejected("theta_i,phi_i,theta_o,phi_o,R,R\n", {"in.csv:1:", "twice"});
}

TEST(Csv, FieldNotANumber) {
  expect_rejected(kHeader + "1,2,3,4,5,6\n1,2,3,4,abc,6\n", {"in.csv:3:", "'abc'", "not a number"});
  expect_rejected(kHeader + "1,2,3,4,5,6x\n", {"in.csv:2:", "not a number"});
  expect_rejected(kHeader + "1,2,3,4,,6\n", {"in.csv:2:", "not a number"});
}

TEST(Csv, NanAndInfinity) {
  expect_rejected(kHeader + "1,2,3,4,nan,6\n", {"in.csv:2:", "NaN or infinite"});
  expect_rejected(kHeader + "1,2,3,4,5,inf\n", {"in.csv:2:", "NaN or infinite"});
  expect_rejected(kHeader + "1,-Infinity,3,4,5,6\n", {"in.csv:2:", "NaN or infinite"});
  expect_rejected(kHeader + "1,2,3,4,5,1e400\n", {"in.csv:2:", "NaN or infinite"});
  // Underflow is not infinity: it reads as a tiny value.
  EXPECT_LT(parse_csv(kHeader + "1,2,3,4,5,1e-400\n", "x").value(1)[0], 1e-300);
}

TEST(Csv, ThetaOutsideRange) {
  expect_rejected(kHeader + "90.5,0,3,4,5,6\n", {"in.csv:2:", "theta_i", "[0, 90]"});
  expect_rejected(kHeader + "10,0,-1,4,5,6\n", {"in.csv:2:", "theta_o", "[0, 90]"});
  // The bounds themselves are valid.
  EXPECT_EQ(parse_csv(kHeader + "90,0,0,4,5,6\n", "x").size(), 1u);
}

TEST(Csv, WrongFieldCount) {
  expect_rejected(kHeader + "1,2,3,4,5\n", {"in.csv:2:", "expected 6 fields", "found 5"});
  expect_rejected(kHeader + "1,2,3,4,5,6,7\n", {"in.csv:2:", "found 7"});
}

TEST(Csv, NegativeSigma) {
  expect_rejected("theta_i,phi_i,theta_o,phi_o,R,sigma_R\n1,2,3,4,5,-0.1\n",
                  {"in.csv:2:", "sigma_R", "negative"});
}

TEST(Csv, SigmaWithoutChannelOrPartialSigma) {
  expect_rejected("theta_i,phi_i,theta_o,phi_o,R,sigma_G\n", {"in.csv:1:", "sigma_G"});
  expect_rejected("theta_i,phi_i,theta_o,phi_o,R,G,sigma_R\n", {"in.csv:1:", "'G'"});
}

TEST(Csv, NegativeValueOnlyWhenAllowed) {
  const std::string body = kHeader + "1,2,3,4,-0.001,6\n";
  expect_rejected(body, {"in.csv:2:", "negative f_r", "allow_negative"});
  const SampleSet a = parse_csv(body, "x", {.allow_negative = true});
  EXPECT_DOUBLE_EQ(a.value(0)[0], -0.001);
  EXPECT_TRUE(a.allow_negative());
  // The file can say so itself, before or after the data.
  EXPECT_EQ(parse_csv("# allow_negative: true\n" + body, "x").size(), 1u);
  EXPECT_EQ(parse_csv(body + "# allow_negative: true\n", "x").size(), 1u);
  expect_rejected("# allow_negative: false\n" + body, {"negative f_r"});
  expect_rejected("# allow_negative: maybe\n" + body, {"in.csv:1:", "true or false"});
}

TEST(Csv, EmptyOrHeaderless) {
  expect_rejected("", {"in.csv", "no header"});
  expect_rejected("# only a comment\n", {"in.csv", "no header"});
  EXPECT_EQ(parse_csv(kHeader, "x").size(), 0u);
}

TEST(Csv, WavelengthDirective) {
  const SampleSet s =
      parse_csv("# wavelengths_nm: R=630, G=532\n" + kHeader + "1,2,3,4,5,6\n", "x");
  EXPECT_EQ(s.channels()[0].wavelength_nm, 630.0);
  EXPECT_EQ(s.channels()[1].wavelength_nm, 532.0);
  expect_rejected("# wavelengths_nm: Q=630\n" + kHeader, {"in.csv:2:", "'Q'"});
}

TEST(Csv, WriterRoundTripsExactly) {
  SampleSet s(rgb_channels(), true);
  const double odd = 0.1 + 0.2;  // needs 17 digits
  for (int k = 0; k < 200; ++k) {
    const DirectionPair d{deg_to_rad(k % 90), deg_to_rad((k * 37) % 360), deg_to_rad((k * 7) % 91),
                          deg_to_rad((k * 13) % 360)};
    const double v[3] = {odd * k, 1e-300 * k, -1.0 / 3.0 * (k % 2)};
    const double sg[3] = {1e-5, 0.0, 1.0 / 7.0};
    s.push_back(d, v, sg);
  }
  const std::string text = format_csv(s);
  EXPECT_EQ(text.rfind("# allow_negative: true\n# wavelengths_nm: R=630, G=532, B=465\n", 0), 0u);
  const SampleSet r = parse_csv(text, "x");
  ASSERT_EQ(r.size(), s.size());
  EXPECT_EQ(r.channels(), s.channels());
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(r.theta_i()[i], s.theta_i()[i]);
    EXPECT_EQ(r.phi_i()[i], s.phi_i()[i]);
    EXPECT_EQ(r.theta_o()[i], s.theta_o()[i]);
    EXPECT_EQ(r.phi_o()[i], s.phi_o()[i]);
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_EQ(r.value(c)[i], s.value(c)[i]);
      EXPECT_EQ(r.sigma(c)[i], s.sigma(c)[i]);
    }
  }
  // Text -> set -> text is stable, and whole-degree angles print short.
  EXPECT_EQ(format_csv(r), text);
  EXPECT_NE(text.find("\n0,0,0,0,"), std::string::npos);
}

TEST(Csv, WriterRefusesUnreadableContent) {
  SampleSet s({{"R", std::nullopt}}, false);
  const double nan = std::nan("");
  s.push_back({0.1, 0, 0.2, 0}, std::span<const double>(&nan, 1));
  EXPECT_THROW(format_csv(s), Error);
  SampleSet bad_name({{"a,b", std::nullopt}}, false);
  EXPECT_THROW(format_csv(bad_name), Error);
}

TEST(Csv, FileReadWriteAndMissingFile) {
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_csv_rw.csv";
  SampleSet s({{"Y", 550.0}}, false);
  const double v = 0.125;
  s.push_back({0.3, 1.0, 0.4, 2.0}, std::span<const double>(&v, 1));
  write_csv(path, s);
  const SampleSet r = read_csv(path);
  EXPECT_EQ(r.value(0)[0], 0.125);
  EXPECT_EQ(r.theta_i()[0], 0.3);
  std::filesystem::remove(path);
  try {
    (void)read_csv(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
  }
}

}  // namespace
}  // namespace gonio
