// Image encoders and meshes: PNG decoded independently with zlib (chunk CRCs, inflate, pixels),
// base64 against known vectors, sRGB transfer values, the box's per-face normals and winding,
// OBJ round trips and OBJ errors.
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <fstream>

#include "gonio/core/error.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"

using namespace gonio;
using namespace gonio::output;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  auto d = fs::temp_directory_path() / ("gonio_image_tests_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::uint32_t be32(const std::vector<std::uint8_t>& b, std::size_t o) {
  return (std::uint32_t{b[o]} << 24) | (std::uint32_t{b[o + 1]} << 16) |
         (std::uint32_t{b[o + 2]} << 8) | b[o + 3];
}

}  // namespace

TEST(Png, DecodesWithZlibToTheSamePixels) {
  Image img(5, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) img.at(x, y) = {x / 4.0f, y / 2.0f, 0.5f};
  const auto png = encode_png(img);
  ASSERT_EQ(std::vector<std::uint8_t>(png.begin(), png.begin() + 8),
            (std::vector<std::uint8_t>{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'}));
  std::size_t o = 8;
  std::vector<std::uint8_t> idat;
  int w = 0, h = 0;
  bool end = false;
  while (o + 12 <= png.size()) {
    const std::uint32_t len = be32(png, o);
    const std::string type(png.begin() + static_cast<long>(o) + 4,
                           png.begin() + static_cast<long>(o) + 8);
    const uLong crc = crc32(0, png.data() + o + 4, len + 4);
    EXPECT_EQ(crc, be32(png, o + 8 + len)) << type;
    if (type == "IHDR") {
      w = static_cast<int>(be32(png, o + 8));
      h = static_cast<int>(be32(png, o + 12));
      EXPECT_EQ(png[o + 16], 8);  // bit depth
      EXPECT_EQ(png[o + 17], 2);  // RGB
    } else if (type == "IDAT") {
      idat.insert(idat.end(), png.begin() + static_cast<long>(o) + 8,
                  png.begin() + static_cast<long>(o + 8 + len));
    } else if (type == "IEND") {
      end = true;
    }
    o += 12 + len;
  }
  EXPECT_TRUE(end);
  ASSERT_EQ(w, 5);
  ASSERT_EQ(h, 3);
  std::vector<std::uint8_t> raw(3 * (1 + 5 * 3));
  uLongf n = raw.size();
  ASSERT_EQ(uncompress(raw.data(), &n, idat.data(), idat.size()), Z_OK);
  ASSERT_EQ(n, raw.size());
  for (int y = 0; y < 3; ++y) {
    EXPECT_EQ(raw[static_cast<std::size_t>(y * 16)], 0);  // filter None
    for (int x = 0; x < 5; ++x) {
      const std::size_t p = static_cast<std::size_t>(y * 16 + 1 + 3 * x);
      EXPECT_EQ(raw[p], linear_to_srgb8(x / 4.0f));
      EXPECT_EQ(raw[p + 1], linear_to_srgb8(y / 2.0f));
    }
  }
}

TEST(Png, SrgbTransferValues) {
  EXPECT_EQ(linear_to_srgb8(0.0f), 0);
  EXPECT_EQ(linear_to_srgb8(1.0f), 255);
  EXPECT_EQ(linear_to_srgb8(2.0f), 255);
  EXPECT_EQ(linear_to_srgb8(-1.0f), 0);
  EXPECT_EQ(linear_to_srgb8(std::nanf("")), 0);
  // 0.5 linear is 0.7354 in sRGB: 187.5 -> 188.
  EXPECT_EQ(linear_to_srgb8(0.5f), 188);
  EXPECT_EQ(linear_to_srgb8(0.25f, 2.0f), 188);
  // Linear segment: 0.002 * 12.92 * 255 = 6.59 -> 7.
  EXPECT_EQ(linear_to_srgb8(0.002f), 7);
}

TEST(Base64, KnownVectorsAndRoundTrip) {
  auto enc = [](std::string s) {
    return base64_encode(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  };
  EXPECT_EQ(enc(""), "");
  EXPECT_EQ(enc("f"), "Zg==");
  EXPECT_EQ(enc("fo"), "Zm8=");
  EXPECT_EQ(enc("foo"), "Zm9v");
  EXPECT_EQ(enc("foobar"), "Zm9vYmFy");
  std::vector<std::uint8_t> bytes(1000);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::uint8_t>(i * 37 + 11);
  EXPECT_EQ(base64_decode(base64_encode(bytes)), bytes);
  EXPECT_EQ(data_uri("image/png", {1, 2, 3}), "data:image/png;base64,AQID");
}

TEST(Mesh, BoxHasPerFaceNormalsAndOutwardWinding) {
  const Mesh b = make_box(0.5);
  ASSERT_EQ(b.vertex_count(), 24u);
  ASSERT_EQ(b.triangles.size(), 12u);
  for (const auto& t : b.triangles) {
    const Vec3 n =
        (b.positions[static_cast<std::size_t>(t[1])] - b.positions[static_cast<std::size_t>(t[0])])
            .cross(b.positions[static_cast<std::size_t>(t[2])] -
                   b.positions[static_cast<std::size_t>(t[0])])
            .normalized();
    for (int i : t) EXPECT_NEAR((n - b.normals[static_cast<std::size_t>(i)]).norm(), 0.0, 1e-12);
    // Outward: the normal points away from the centre.
    EXPECT_GT(n.dot(b.positions[static_cast<std::size_t>(t[0])]), 0);
  }
  // Each corner position appears three times with three different normals.
  int same = 0;
  for (std::size_t i = 0; i < 24; ++i)
    if ((b.positions[i] - Vec3(0.5, 0.5, 0.5)).norm() < 1e-12) ++same;
  EXPECT_EQ(same, 3);
}

TEST(Mesh, SphereNormalsAreRadialAndWindingOutward) {
  const Mesh s = make_uv_sphere(8, 12);
  s.validate();
  for (std::size_t i = 0; i < s.vertex_count(); ++i) {
    EXPECT_NEAR(s.positions[i].norm(), 1.0, 1e-12);
    EXPECT_NEAR((s.normals[i] - s.positions[i]).norm(), 0.0, 1e-12);
  }
  for (const auto& t : s.triangles) {
    const Vec3& a = s.positions[static_cast<std::size_t>(t[0])];
    const Vec3 n = (s.positions[static_cast<std::size_t>(t[1])] - a)
                       .cross(s.positions[static_cast<std::size_t>(t[2])] - a);
    EXPECT_GT(n.dot(a + s.positions[static_cast<std::size_t>(t[1])] +
                    s.positions[static_cast<std::size_t>(t[2])]),
              0);
  }
}

TEST(Obj, RoundTripAndErrors) {
  const auto dir = temp_dir();
  const Mesh b = make_box();
  write_obj(dir / "b.obj", b, {"b.mtl", "m", "a box"});
  const Mesh r = read_obj(dir / "b.obj");
  ASSERT_EQ(r.vertex_count(), 24u);
  ASSERT_EQ(r.triangles.size(), 12u);
  for (std::size_t i = 0; i < 24; ++i) {
    EXPECT_NEAR((r.positions[i] - b.positions[i]).norm(), 0, 1e-8);
    EXPECT_NEAR((r.normals[i] - b.normals[i]).norm(), 0, 1e-8);
  }
  // No normals in the file: smooth normals from the faces; a quad is split in two.
  std::ofstream(dir / "q.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  const Mesh q = read_obj(dir / "q.obj");
  EXPECT_EQ(q.triangles.size(), 2u);
  EXPECT_NEAR(q.normals[0].z(), 1.0, 1e-12);
  auto bad = [&](const std::string& text, const std::string& what) {
    std::ofstream(dir / "bad.obj") << text;
    try {
      read_obj(dir / "bad.obj");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  bad("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "bad.obj:3: index 3 is out of range");
  bad("v 0 0 nan\n", "bad.obj:1");
  bad("v 0 0\n", "needs three numbers");
  bad("# nothing\n", "no faces");
  bad("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "at least three");
  EXPECT_THROW(read_obj(dir / "missing.obj"), Error);
}
