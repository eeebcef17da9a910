// Dispatch: format detection by content, every format's round trip through read/write, and the
// acceptance round trip MERL -> store -> MERL within the declared precision.
#include <gtest/gtest.h>

#include "gonio/core/error.hpp"
#include "gonio/store/codec.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/merl.hpp"
#include "store_test_util.hpp"

using namespace gonio::store;

using namespace gonio;

TEST(Io, DetectsEveryFormatByContent) {
  const auto dir = test::temp_dir("detect");
  const std::string alta = "#DIM 3 1\n#PARAM_IN RUSIN_TH_TD_PD\n0.1 0.2 0.3 1.0\n";
  test::write_bytes(dir / "a.txt", {alta.begin(), alta.end()});
  EXPECT_EQ(detect_format(dir / "a.txt"), SampleFormat::Alta);
  const std::string csv =
      "# allow_negative: true\ntheta_i,phi_i,theta_o,phi_o,R\n10,0,20,180,0.5\n";
  test::write_bytes(dir / "c.dat", {csv.begin(), csv.end()});
  EXPECT_EQ(detect_format(dir / "c.dat"), SampleFormat::Csv);
  write_merl(dir / "m.dat", test::glossy_table(90, 90, 180));
  EXPECT_EQ(detect_format(dir / "m.dat"), SampleFormat::Merl);
  write_samples(dir / "s.exr", read_samples(dir / "c.dat"));
  EXPECT_EQ(detect_format(dir / "s.exr"), SampleFormat::Store);
  test::write_bytes(dir / "junk", {0x00, 0x01, 0xfe, 0x00, 0x00});
  EXPECT_THROW(detect_format(dir / "junk"), Error);
  EXPECT_THROW(detect_format(dir / "missing"), Error);
  EXPECT_THROW(write_samples(dir / "x.png", read_samples(dir / "c.dat")), Error);
  std::filesystem::remove_all(dir);
}

TEST(Io, CsvStoreCsvRoundTrip) {
  const auto dir = test::temp_dir("csvrt");
  SampleSet s(rgb_channels(), true);
  for (int i = 0; i < 20; ++i) {
    const double v[3] = {0.5 + i, 0.25, 0.125}, sg[3] = {0.01, 0.01, 0.01};
    s.push_back({deg_to_rad(i), deg_to_rad(3 * i), deg_to_rad(45), deg_to_rad(180)}, v, sg);
  }
  write_samples(dir / "a.csv", s);
  write_samples(dir / "a.exr", read_samples(dir / "a.csv"));
  const SampleSet b = read_samples(dir / "a.exr");
  ASSERT_EQ(b.size(), 20u);
  for (std::size_t i = 0; i < 20; ++i) {
    EXPECT_NEAR(b.theta_i()[i], s.theta_i()[i], kDefaultAngleStep);
    EXPECT_NEAR(b.value(0)[i], s.value(0)[i], 0.01 / 8);
  }
  std::filesystem::remove_all(dir);
}

TEST(Io, MerlStoreMerlWithinDeclaredPrecision) {
#ifdef GONIO_SANITIZE
  const double noise = 0;  // the full table is needed; keep the rest of the test light
#else
  const double noise = 0.01;
#endif
  const auto dir = test::temp_dir("merlrt");
  IsotropicTable t = test::glossy_table(90, 90, 180, noise);
  t.sigma.clear();  // MERL files carry no sigma
  write_merl(dir / "in.binary", t);
  const IsotropicTable original = read_merl(dir / "in.binary");
  Dataset d = read_dataset(dir / "in.binary");
  ASSERT_EQ(d.format, SampleFormat::Merl);
  WriteOptions o;
  o.precision = 2.5e-4;
  write_dataset(dir / "s.exr", d, o);
  EXPECT_LT(std::filesystem::file_size(dir / "s.exr"), kMerlFileSize / 10);
  write_dataset(dir / "out.binary", read_dataset(dir / "s.exr"));
  const IsotropicTable back = read_merl(dir / "out.binary");
  std::size_t valid = 0;
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = original.values[c][i], b = back.values[c][i];
      ASSERT_EQ(cell_valid(a), cell_valid(b)) << i;
      if (!cell_valid(a)) continue;
      ++valid;
      ASSERT_LE(std::abs(b - a), 2.5e-4 * a * (1 + 1e-9)) << c << " " << i;
    }
  EXPECT_GT(valid, 2000000u);
  // Samples from a MERL table: valid cells at their centres.
  const SampleSet s = read_samples(dir / "in.binary");
  EXPECT_GT(s.size(), valid / 3 / 2);
  EXPECT_LE(s.size(), valid / 3);
  std::filesystem::remove_all(dir);
}

// The table of formats drives detection, the writers and the lists the command line shows.
TEST(Io, TheFormatTableNamesEveryFormatAndItsExtensions) {
  EXPECT_EQ(writable_extensions(), ".exr, .binary or .csv");
  EXPECT_EQ(readable_formats(), "gonio store, MERL binary, ALTA or CSV");
  ASSERT_EQ(sample_formats().size(), 4u);
  for (const SampleFormatInfo& f : sample_formats()) {
    EXPECT_EQ(to_string(f.format), f.name);
    for (std::string_view e : f.extensions) EXPECT_EQ(format_for_extension(e), &f) << e;
  }
  EXPECT_EQ(format_for_extension(".png"), nullptr);
  const auto dir = test::temp_dir("table");
  const std::string json = "  {\"model\": \"phong\"}\n";
  test::write_bytes(dir / "m.json", {json.begin(), json.end()});
  try {
    (void)detect_format(dir / "m.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a JSON document"), std::string::npos) << e.what();
  }
  try {
    write_samples(dir / "x.png", SampleSet(std::vector<Channel>{{"Y", std::nullopt}}, false));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("(use .exr, .binary or .csv)"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove_all(dir);
}
