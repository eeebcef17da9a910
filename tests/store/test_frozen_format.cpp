// Frozen files of the current store format (1.4) and table codec (5), as the files of earlier
// formats are (format_1_2.exr, format_1_3.exr, codec3_*.bin, codec4_*.bin): a store file and
// table payloads written by this version's encoder, committed under tests/store/data. Each must
// keep reading to its source values within the precision it was written at, and encoding the
// same input again must give the same bytes, so a change to the encoder's output or the layout
// shows up here first (a new format version then freezes new files and keeps these readable).
// GONIO_WRITE_FROZEN_FIXTURES=DIR writes the files into DIR instead of checking them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "gonio/store/codec.hpp"
#include "gonio/store/store.hpp"
#include "store_test_util.hpp"

using namespace gonio::store;

using namespace gonio;
namespace fs = std::filesystem;

namespace {

fs::path data_dir() {
  return fs::path(GONIO_SOURCE_DIR) / "tests" / "store" / "data";
}

// Where to write the fixtures instead of checking them, or empty.
std::string fixture_output_dir() {
  const char* dir = std::getenv("GONIO_WRITE_FROZEN_FIXTURES");
  return dir ? dir : "";
}

// Sigma units throughout: a constant sigma over a wide range of values.
IsotropicTable units_table() {
  IsotropicTable t = test::glossy_table(4, 8, 16, 0.01, 5);
  for (auto& s : t.sigma)
    for (double& v : s)
      if (v > 0) v = 0.1;
  return t;
}

// 24 samples with sigma, on angles and values that are exact in decimal.
SampleSet frozen_samples() {
  SampleSet s(rgb_channels(), true);
  for (int i = 0; i < 24; ++i) {
    const double v[3] = {0.05 * i + 0.01, 0.2 + 0.001 * i, 0.3};
    const double sg[3] = {0.01, 0.002, 0.003};
    s.push_back({0.05 * i, 0.25 * i - 3.0, 0.7, 1.5}, v, sg);
  }
  return s;
}

StoreContents frozen_contents() {
  StoreContents sc;
  sc.samples = frozen_samples();
  sc.isotropic = test::glossy_table(4, 8, 16, 0.01, 3);
  sc.metadata["provenance"] = "frozen fixture of store format 1.4";
  return sc;
}

// Every value of `back` within the precision `t` was written at, the same cells invalid:
// a relative `precision` without sigma, an eighth of sigma and sigma within 1/16 with it.
void expect_table_kept(const IsotropicTable& t, const IsotropicTable& back, double precision) {
  ASSERT_EQ(back.n_theta_h, t.n_theta_h);
  ASSERT_EQ(back.n_theta_d, t.n_theta_d);
  ASSERT_EQ(back.n_phi_d, t.n_phi_d);
  ASSERT_EQ(back.sigma.empty(), t.sigma.empty());
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i], b = back.values[c][i];
      ASSERT_EQ(cell_valid(a), cell_valid(b)) << "cell " << i;
      if (!cell_valid(a)) continue;
      if (t.sigma.empty()) {
        ASSERT_LE(std::abs(b - a), precision * a) << "cell " << i;
      } else {
        ASSERT_LE(std::abs(b - a), 0.125 * t.sigma[c][i]) << "cell " << i;
        ASSERT_NEAR(back.sigma[c][i], t.sigma[c][i], t.sigma[c][i] / 16) << "cell " << i;
      }
    }
}

struct PayloadCase {
  const char* file;
  IsotropicTable table;
};

std::vector<PayloadCase> payload_cases() {
  return {{"codec5_smooth.bin", test::glossy_table(4, 8, 16)},
          {"codec5_sigma_follows.bin", test::glossy_table(4, 8, 16, 0.01, 3)},
          {"codec5_sigma_units.bin", units_table()}};
}

}  // namespace

TEST(FrozenFormat, TablePayloadsOfCodecFiveDecodeAndEncodeToTheSameBytes) {
  const std::string out = fixture_output_dir();
  for (const PayloadCase& c : payload_cases()) {
    SCOPED_TRACE(c.file);
    const std::vector<uint8_t> encoded = encode_table(c.table, {});
    if (!out.empty()) {
      test::write_bytes(fs::path(out) / c.file, encoded);
      continue;
    }
    const std::vector<uint8_t> frozen = test::read_bytes(data_dir() / c.file);
    ASSERT_GT(frozen.size(), 5u);
    EXPECT_EQ(frozen[4], 5);  // the codec version follows the 4-byte magic
    expect_table_kept(c.table, decode_isotropic_table(frozen, c.file), kDefaultPrecision);
    EXPECT_TRUE(encoded == frozen) << "the encoder no longer writes the frozen bytes ("
                                   << encoded.size() << " B now, " << frozen.size() << " B frozen)";
  }
  if (!out.empty()) GTEST_SKIP() << "fixtures written to " << out;
}

TEST(FrozenFormat, StoreFileOfFormatOnePointFourReadsAndWritesTheSameBytes) {
  const StoreContents source = frozen_contents();
  const std::string out = fixture_output_dir();
  if (!out.empty()) {
    write_store(fs::path(out) / "format_1_4.exr", source);
    GTEST_SKIP() << "fixture written to " << out;
  }
  const fs::path frozen = data_dir() / "format_1_4.exr";
  const StoreSummary summary = inspect_store(frozen);
  EXPECT_EQ(summary.version_major, 1);
  EXPECT_EQ(summary.version_minor, 4);
  ASSERT_EQ(summary.parts.size(), 2u);
  EXPECT_EQ(summary.parts[0].kind, "samples");
  EXPECT_EQ(summary.parts[1].kind, "isotropic");
  EXPECT_EQ(summary.metadata["provenance"], "frozen fixture of store format 1.4");
  EXPECT_EQ(summary.metadata["units"], "1/sr");

  const StoreContents back = read_store(frozen);
  ASSERT_TRUE(back.samples && back.isotropic);
  EXPECT_FALSE(back.anisotropic);
  // Samples: angles on the 1e-6 rad step, values in quarter steps of sigma kept to 1/64.
  const SampleSet& s = *source.samples;
  const SampleSet& b = *back.samples;
  ASSERT_EQ(b.size(), 24u);
  ASSERT_TRUE(b.has_sigma());
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(b.theta_i()[i], s.theta_i()[i], 0.5e-6) << "sample " << i;
    EXPECT_NEAR(b.phi_i()[i], s.phi_i()[i], 0.5e-6) << "sample " << i;
    EXPECT_NEAR(b.theta_o()[i], 0.7, 0.5e-6) << "sample " << i;
    EXPECT_NEAR(b.phi_o()[i], 1.5, 0.5e-6) << "sample " << i;
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_LE(std::abs(b.value(c)[i] - s.value(c)[i]), s.sigma(c)[i] / 8) << "sample " << i;
      EXPECT_NEAR(b.sigma(c)[i], s.sigma(c)[i], s.sigma(c)[i] / 32) << "sample " << i;
    }
  }
  // Hand-checked: sample 10 is (0.5, -0.5, 0.7, 1.5) rad with values (0.51, 0.21, 0.3).
  EXPECT_NEAR(b.theta_i()[10], 0.5, 1e-6);
  EXPECT_NEAR(b.phi_i()[10], -0.5, 1e-6);
  EXPECT_NEAR(b.value(0)[10], 0.51, 0.01 / 8);
  EXPECT_NEAR(b.value(1)[10], 0.21, 0.002 / 8);
  EXPECT_NEAR(b.value(2)[10], 0.3, 0.003 / 8);
  expect_table_kept(*source.isotropic, *back.isotropic, kDefaultPrecision);

  // The same contents written again: the same file, byte for byte.
  const fs::path dir = test::temp_dir("frozen");
  write_store(dir / "again.exr", source);
  const std::vector<uint8_t> again = test::read_bytes(dir / "again.exr");
  const std::vector<uint8_t> committed = test::read_bytes(frozen);
  EXPECT_TRUE(again == committed) << "write_store no longer writes the frozen bytes ("
                                  << again.size() << " B now, " << committed.size() << " B frozen)";
  fs::remove_all(dir);
}
