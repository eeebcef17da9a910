// MERL binary: exact index and scale handling against hand-computed cells, round trips, and
// malformed files.
#include <gtest/gtest.h>

#include <bit>
#include <cstring>

#include "gonio/core/error.hpp"
#include "gonio/store/merl.hpp"
#include "store_test_util.hpp"

using namespace gonio::store;

using namespace gonio;

namespace {
std::vector<uint8_t> merl_bytes_with(
    const std::vector<std::pair<std::size_t, double>>& planar_values, double fill = 0.5) {
  std::vector<uint8_t> b(kMerlFileSize);
  const int32_t dims[3] = {90, 90, 180};
  std::memcpy(b.data(), dims, 12);  // little-endian host (x86, arm)
  for (std::size_t k = 0; k < 3 * std::size_t{merl::kCells}; ++k)
    std::memcpy(b.data() + 12 + 8 * k, &fill, 8);
  for (auto [k, v] : planar_values) std::memcpy(b.data() + 12 + 8 * k, &v, 8);
  return b;
}
std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Merl, HandComputedCellsAndScales) {
  // Cell (theta_h 3, theta_d 17, phi_d 42): index 42 + 180 * (17 + 90 * 3) = 51702.
  const std::size_t cell = 42 + 180 * (17 + 90 * 3);
  ASSERT_EQ(cell, 51702u);
  const std::size_t n = merl::kCells;
  const auto bytes = merl_bytes_with(
      {{cell, 3.0}, {n + cell, 4.0}, {2 * n + cell, 5.0}, {7, -1.0}, {n + 8, -0.5}});
  const IsotropicTable t = parse_merl(bytes, "hand.binary");
  EXPECT_DOUBLE_EQ(t.values[0][cell], 3.0 / 1500.0);
  EXPECT_DOUBLE_EQ(t.values[1][cell], 4.0 * 1.15 / 1500.0);
  EXPECT_DOUBLE_EQ(t.values[2][cell], 5.0 * 1.66 / 1500.0);
  EXPECT_DOUBLE_EQ(t.values[1][0], 0.5 * 1.15 / 1500.0);
  EXPECT_FALSE(cell_valid(t.values[0][7]));
  EXPECT_TRUE(cell_valid(t.values[1][7]));
  EXPECT_FALSE(cell_valid(t.values[1][8]));
  // The centre of that cell maps back to it through core's index functions and the table's.
  const double th = t.theta_h_centre(3), td = t.theta_d_centre(17), pd = t.phi_d_centre(42);
  EXPECT_NEAR(th, (3.5 * 3.5 / 90) * (kPi / 2) / 90, 1e-15);
  EXPECT_EQ(merl::cell_index(th, td, pd), static_cast<int>(cell));
  EXPECT_EQ(t.cell_of(th, td, pd), cell);
  EXPECT_EQ(t.cell_of(th, td, pd - kPi), cell);  // reciprocity: negative phi_d folds by +pi
  // Writing reproduces the bytes: valid cells exactly, invalid cells as -1.
  const auto out = format_merl(t);
  ASSERT_EQ(out.size(), kMerlFileSize);
  double v;
  std::memcpy(&v, out.data() + 12 + 8 * (2 * n + cell), 8);
  EXPECT_NEAR(v, 5.0, 1e-13);
  std::memcpy(&v, out.data() + 12 + 8 * (n + 8), 8);
  EXPECT_EQ(v, -1.0);
  std::memcpy(&v, out.data() + 12 + 8 * 100, 8);
  EXPECT_NEAR(v, 0.5, 1e-15);
}

TEST(Merl, FileRoundTrip) {
  const auto dir = test::temp_dir("merl");
  IsotropicTable t = test::glossy_table(90, 90, 180);
  write_merl(dir / "a.binary", t);
  EXPECT_EQ(std::filesystem::file_size(dir / "a.binary"), 34992012u);
  const IsotropicTable back = read_merl(dir / "a.binary");
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); i += 97) {
      if (!cell_valid(t.values[c][i])) {
        EXPECT_FALSE(cell_valid(back.values[c][i]));
        continue;
      }
      EXPECT_NEAR(back.values[c][i], t.values[c][i], 1e-15 * t.values[c][i]);
    }
  std::filesystem::remove_all(dir);
}

TEST(Merl, MalformedFiles) {
  auto bytes = merl_bytes_with({});
  int32_t bad[3] = {90, 90, 90};
  auto wrong = bytes;
  std::memcpy(wrong.data(), bad, 12);
  EXPECT_NE(message_of([&] { parse_merl(wrong, "w.binary"); }).find("90 x 90 x 90"),
            std::string::npos);
  std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + 1000);
  const auto m = message_of([&] { parse_merl(cut, "cut.binary"); });
  EXPECT_NE(m.find("cut.binary"), std::string::npos);
  EXPECT_NE(m.find("truncated"), std::string::npos);
  EXPECT_THROW(parse_merl(std::vector<uint8_t>(5), "tiny"), Error);
  const double nan = std::nan("");
  auto with_nan = bytes;
  std::memcpy(with_nan.data() + 12 + 8 * 5, &nan, 8);
  EXPECT_THROW(parse_merl(with_nan, "nan.binary"), Error);
  // A file on disk with an absurd header is refused before reading the body.
  const auto dir = test::temp_dir("merlbad");
  int32_t absurd[3] = {90, 90, 2000000000};
  std::vector<uint8_t> head(12);
  std::memcpy(head.data(), absurd, 12);
  test::write_bytes(dir / "absurd.binary", head);
  EXPECT_NE(message_of([&] { read_merl(dir / "absurd.binary"); }).find("absurd.binary"),
            std::string::npos);
  std::filesystem::remove_all(dir);
  // Non-MERL layouts cannot be written.
  EXPECT_THROW(format_merl(test::glossy_table(9, 9, 18)), Error);
}
