// The OpenEXR store file: every part round-trips, metadata survives, standard tools open it,
// unknown major versions and damaged files are refused clearly.
#include <gtest/gtest.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIntAttribute.h>
#include <ImfOutputFile.h>

#include <algorithm>
#include <cstdlib>
#include <random>

#include "../test_tools.hpp"
#include "gonio/core/error.hpp"
#include "gonio/store/store.hpp"
#include "store_test_util.hpp"

using namespace gonio::store;

using namespace gonio;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

StoreContents sample_contents() {
  StoreContents sc;
  SampleSet s(rgb_channels(), true);
  for (int i = 0; i < 50; ++i) {
    const double v[3] = {0.1 * i + 0.01, 0.2, 0.3}, sg[3] = {0.01, 0.002, 0.003};
    s.push_back({0.01 * i, 0.1, 0.5, 3.0}, v, sg);
  }
  sc.samples = s;
  sc.isotropic = test::glossy_table(12, 10, 24);
  AnisotropicTable a = AnisotropicTable::make({{"Y", 550.0}}, 3, 4, 5, 6);
  for (std::size_t i = 0; i < a.cells(); ++i) a.values[0][i] = 1.0 + 0.01 * i;
  sc.anisotropic = a;
  sc.metadata["rig"] = {{"name", "bench-1"}, {"encoder_resolution_deg", 0.001}};
  sc.metadata["provenance"] = "synthetic test data";
  sc.metadata["fits"] = nlohmann::json::array({{{"model", "phong"}}});
  return sc;
}
}  // namespace

TEST(StoreFile, AllPartsRoundTrip) {
  const auto dir = test::temp_dir("storefile");
  const auto path = dir / "m.exr";
  const StoreContents sc = sample_contents();
  write_store(path, sc);
  const StoreContents back = read_store(path);
  ASSERT_TRUE(back.samples && back.isotropic && back.anisotropic);
  EXPECT_EQ(back.samples->size(), 50u);
  EXPECT_NEAR(back.samples->value(0)[7], sc.samples->value(0)[7], 0.01 / 8);
  EXPECT_EQ(back.isotropic->n_phi_d, 24);
  for (std::size_t i = 0; i < sc.isotropic->cells(); ++i) {
    const double a = sc.isotropic->values[1][i], b = back.isotropic->values[1][i];
    ASSERT_EQ(cell_valid(a), cell_valid(b));
    if (cell_valid(a)) {
      EXPECT_LE(std::abs(b - a), a * kDefaultPrecision);
    }
  }
  EXPECT_EQ(back.anisotropic->channels[0].wavelength_nm, 550.0);
  EXPECT_EQ(back.metadata["rig"]["name"], "bench-1");
  EXPECT_EQ(back.metadata["provenance"], "synthetic test data");
  EXPECT_EQ(back.metadata["units"], "1/sr");
  const StoreSummary sum = inspect_store(path);
  EXPECT_EQ(sum.version_major, kStoreVersionMajor);
  ASSERT_EQ(sum.parts.size(), 3u);
  EXPECT_EQ(sum.parts[1].kind, "isotropic");
  EXPECT_GT(sum.parts[1].precision["value_max_relative_error"][0].get<double>(), 0.0);
  std::filesystem::remove_all(dir);
}

namespace {

// A file written by an earlier store format from `t`: the current reader still reads it, reports
// the version it was written in, and gives back every value (and sigma) within the precision it
// was written at.
void expect_earlier_format_reads(const char* file, int minor, const IsotropicTable& t) {
  SCOPED_TRACE(file);
  const auto path = std::filesystem::path(GONIO_SOURCE_DIR) / "tests" / "store" / "data" / file;
  const StoreSummary summary = inspect_store(path);
  EXPECT_EQ(summary.version_major, 1);
  EXPECT_EQ(summary.version_minor, minor);
  const StoreContents sc = read_store(path);
  ASSERT_TRUE(sc.isotropic.has_value());
  ASSERT_EQ(sc.isotropic->cells(), t.cells());
  ASSERT_EQ(sc.isotropic->sigma.empty(), t.sigma.empty());
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i], b = sc.isotropic->values[c][i];
      ASSERT_EQ(cell_valid(a), cell_valid(b)) << "cell " << i;
      if (!cell_valid(a)) continue;
      if (t.sigma.empty()) {
        EXPECT_NEAR(b, a, a * kDefaultPrecision) << "cell " << i;
      } else {
        EXPECT_LE(std::abs(b - a), t.sigma[c][i] / 8) << "cell " << i;
        EXPECT_NEAR(sc.isotropic->sigma[c][i] / t.sigma[c][i], 1.0, 1.0 / 16) << "cell " << i;
      }
    }
}

}  // namespace

TEST(StoreFile, FormatOnePointTwoFilesStillRead) {
  // Table codec 3, smooth values.
  expect_earlier_format_reads("format_1_2.exr", 2, test::glossy_table(4, 3, 8));
}

TEST(StoreFile, FormatOnePointThreeFilesStillRead) {
  // Table codec 4, sigma following the values.
  expect_earlier_format_reads("format_1_3.exr", 3, test::glossy_table(4, 3, 8, 0.01, 3));
}

TEST(StoreFile, ParsesFromMemoryLikeFromDisk) {
  const auto dir = test::temp_dir("memory");
  const auto path = dir / "m.exr";
  const StoreContents sc = sample_contents();
  write_store(path, sc);
  const auto bytes = test::read_bytes(path);
  const StoreContents a = read_store(path), b = parse_store(bytes, "m.exr");
  ASSERT_TRUE(b.samples && b.isotropic && b.anisotropic);
  EXPECT_EQ(a.isotropic->values, b.isotropic->values);
  EXPECT_EQ(a.anisotropic->values, b.anisotropic->values);
  EXPECT_EQ(a.samples->value(2)[11], b.samples->value(2)[11]);
  EXPECT_EQ(a.metadata, b.metadata);
  std::filesystem::remove_all(dir);
}

TEST(StoreFile, StandardToolsOpenIt) {
  ASSERT_TRUE(test::have_command("exrheader")) << test::missing_tool_message("exrheader");
  const auto dir = test::temp_dir("exrtool");
  write_store(dir / "m.exr", sample_contents());
  std::string cmd = "exrheader ";
  cmd += (dir / "m.exr").string();
  cmd += " > ";
  cmd += (dir / "h.txt").string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const auto text = test::read_bytes(dir / "h.txt");
  const std::string s(text.begin(), text.end());
  EXPECT_NE(s.find("gonio.version_major"), std::string::npos);
  EXPECT_NE(s.find("isotropic"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(StoreFile, RefusesUnknownMajorVersionAndForeignExr) {
  const auto dir = test::temp_dir("version");
  for (int major : {2, -1}) {
    Imf::Header h(1, 1);
    h.channels().insert("Y", Imf::Channel(Imf::FLOAT));
    if (major > 0) h.insert("gonio.version_major", Imf::IntAttribute(major));
    std::string name = std::to_string(major);
    name += ".exr";
    const auto p = dir / name;
    {
      Imf::OutputFile f(p.c_str(), h);
      float y = 0;
      Imf::FrameBuffer fb;
      fb.insert("Y",
                Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(&y), sizeof(float), sizeof(float)));
      f.setFrameBuffer(fb);
      f.writePixels(1);
    }
    const std::string e = error_of([&] { read_store(p); });
    EXPECT_NE(e.find(p.string()), std::string::npos);
    EXPECT_NE(e.find(major > 0 ? "version 2.0 is not supported" : "not a gonio store"),
              std::string::npos)
        << e;
  }
  std::filesystem::remove_all(dir);
}

TEST(StoreFile, DamagedFilesGiveErrors) {
  const auto dir = test::temp_dir("damaged");
  const auto path = dir / "m.exr";
  write_store(path, sample_contents());
  const auto good = test::read_bytes(path);
  for (std::size_t n :
       {std::size_t{0}, std::size_t{3}, std::size_t{100}, good.size() / 2, good.size() - 5}) {
    test::write_bytes(dir / "cut.exr",
                      {good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n)});
    const std::string e = error_of([&] { read_store(dir / "cut.exr"); });
    EXPECT_NE(e.find("cut.exr"), std::string::npos) << n;
    const std::string m = error_of([&] { parse_store({good.data(), n}, "cut-in-memory.exr"); });
    EXPECT_NE(m.find("cut-in-memory.exr"), std::string::npos) << n;
  }
  std::mt19937 rng(3);
  for (int k = 0; k < 40; ++k) {
    auto bad = good;
    for (int j = 0; j < 4; ++j) bad[rng() % bad.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
    test::write_bytes(dir / "flip.exr", bad);
    try {
      (void)read_store(dir / "flip.exr");
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("flip.exr"), std::string::npos);
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(StoreFile, AbsurdHeaderAttributeSizeIsRefusedBeforeAllocating) {
  const auto dir = test::temp_dir("absurd");
  write_store(dir / "m.exr", sample_contents());
  auto bytes = test::read_bytes(dir / "m.exr");
  const std::string key = std::string("gonio.summary") + '\0' + "string" + '\0';
  const auto it = std::search(bytes.begin(), bytes.end(), key.begin(), key.end());
  ASSERT_NE(it, bytes.end());
  const auto at = static_cast<std::size_t>(it - bytes.begin()) + key.size();
  for (int k = 0; k < 4; ++k) bytes[at + k] = k == 3 ? 0x7f : 0xff;  // 2^31 - 1 bytes
  test::write_bytes(dir / "absurd.exr", bytes);
  const std::string e = error_of([&] { read_store(dir / "absurd.exr"); });
  EXPECT_NE(e.find("absurd.exr"), std::string::npos) << e;
  EXPECT_NE(e.find("gonio.summary"), std::string::npos) << e;
  EXPECT_NE(e.find("more than the file holds"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { inspect_store(dir / "absurd.exr"); }).find("absurd.exr"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(StoreFile, AbsurdDataWindowAndChunkCountAreRefused) {
  const auto dir = test::temp_dir("window");
  write_store(dir / "m.exr", sample_contents());
  const auto good = test::read_bytes(dir / "m.exr");
  auto value_of = [&](const std::string& name, const std::string& type) {
    const std::string key = name + '\0' + type + '\0';
    const auto it = std::search(good.begin(), good.end(), key.begin(), key.end());
    EXPECT_NE(it, good.end()) << name;
    return static_cast<std::size_t>(it - good.begin()) + key.size() + 4;  // past the size
  };
  auto forged = good;
  const std::size_t window = value_of("dataWindow", "box2i");
  for (int k = 0; k < 4; ++k) forged[window + 12 + k] = k == 3 ? 0x40 : 0;  // ymax = 2^30
  test::write_bytes(dir / "window.exr", forged);
  std::string e = error_of([&] { read_store(dir / "window.exr"); });
  EXPECT_NE(e.find("window.exr"), std::string::npos) << e;
  EXPECT_NE(e.find("data window"), std::string::npos) << e;
  forged = good;
  const std::size_t chunks = value_of("chunkCount", "int");
  for (int k = 0; k < 4; ++k) forged[chunks + k] = k == 3 ? 0x20 : 0;
  test::write_bytes(dir / "chunks.exr", forged);
  e = error_of([&] { read_store(dir / "chunks.exr"); });
  EXPECT_NE(e.find("chunks.exr"), std::string::npos) << e;
  EXPECT_NE(e.find("chunk count"), std::string::npos) << e;
  std::filesystem::remove_all(dir);
}
