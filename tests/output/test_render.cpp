// Renderer tests: hand-computed pixel values, the three shading modes' defining properties, box
// per-face normals, soft shadows from area lights, side-by-side layout and the EXR output.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <set>

#include "gonio/core/error.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/merl_export.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/render.hpp"
#include "gonio/store/material_file.hpp"

using namespace gonio::store;

using namespace gonio;
using namespace gonio::output;

namespace {

PhongBrdf phong(double kd, double ks, double ns) {
  PhongModel m(PhongVariant::Classic, 3, true);
  m.kd = {kd, kd, kd};
  m.ks = {ks, ks, ks};
  m.ns = {ns};
  return PhongBrdf(m, rgb_channels());
}

RenderOptions head_on(int size) {
  RenderOptions o;
  o.width = o.height = size;
  DirectionalLight d;
  d.towards = Vec3::UnitZ();  // from the camera side
  d.intensity = 1.0;
  o.lights = {d};
  o.ambient = 0;
  o.shadows = false;
  return o;
}

std::filesystem::path temp_dir() {
  auto d =
      std::filesystem::temp_directory_path() / ("gonio_output_tests_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace

TEST(Render, LambertianCentrePixelMatchesHandValue) {
  // A Lambertian sphere (kd 0.5) lit from the camera: at the centre N = L = V, so the value is
  // kd * cos_i * intensity = 0.5; at a pixel whose normal is 60 degrees off, 0.25.
  const PhongBrdf b = phong(0.5, 0.0, 1.0);
  RenderOptions o = head_on(201);
  const Image img = render_image(make_uv_sphere(64, 128), b, o);
  EXPECT_NEAR(img.at(100, 100).r, 0.5, 0.005);
  EXPECT_NEAR(img.at(100, 100).g, 0.5, 0.005);
  EXPECT_EQ(img.alpha(0, 0), 0.0f);  // background
  // Find the row-100 pixel whose value is closest to 0.25 and check that its normal (from the
  // camera geometry) is near 60 degrees: x offset on screen ~ sin(60) of the sphere's radius.
  int edge_l = 0, edge_r = 200;
  while (img.alpha(edge_l, 100) == 0) ++edge_l;
  while (img.alpha(edge_r, 100) == 0) --edge_r;
  const double radius_px = 0.5 * (edge_r - edge_l + 1);
  int best = 100;
  for (int x = 100; x <= edge_r; ++x)
    if (std::abs(img.at(x, 100).r - 0.25) < std::abs(img.at(best, 100).r - 0.25)) best = x;
  // Perspective: the camera sits at d = 1 / sin(fill * fov / 2) (RenderOptions); the point with
  // normal (sin 60, 0, cos 60) is seen at atan(sin 60 / (d - cos 60)) off axis, the silhouette
  // at asin(1 / d).
  const double d = 1.0 / std::sin(deg_to_rad(o.fov_deg / 2) * o.fill);
  const double expected =
      std::tan(std::atan(std::sin(deg_to_rad(60)) / (d - 0.5))) / std::tan(std::asin(1.0 / d));
  EXPECT_NEAR((best + 0.5 - 100.5) / radius_px, expected, 0.02);
}

TEST(Render, AmbientTermIsAlbedoTimesAmbient) {
  // No lights, ambient 0.2: a Lambertian of albedo 0.5 reflects 0.2 * 0.5 everywhere.
  const PhongBrdf b = phong(0.5, 0.0, 1.0);
  RenderOptions o = head_on(64);
  o.lights.clear();
  o.ambient = 0.2;
  const Image img = render_image(make_uv_sphere(), b, o);
  EXPECT_NEAR(img.at(32, 32).r, 0.1, 0.002);
  EXPECT_NEAR(img.at(32, 20).r, 0.1, 0.002);
}

TEST(Render, PhongShadingFindsHighlightsInsideTrianglesGouraudCannot) {
  // A coarse sphere and a sharp highlight: the mirror point lies inside a big triangle, so
  // Gouraud (colours from the vertices) misses most of the peak while Phong shading (normals
  // interpolated, lit per pixel) reaches it.
  const PhongBrdf b = phong(0.2, 0.8, 400.0);
  RenderOptions o = head_on(128);
  const Mesh coarse = make_uv_sphere(7, 9);
  RenderStats sp, sg, sf;
  o.shading = Shading::Phong;
  const Image ip = render_image(coarse, b, o, &sp);
  o.shading = Shading::Gouraud;
  const Image ig = render_image(coarse, b, o, &sg);
  o.shading = Shading::Flat;
  const Image iflat = render_image(coarse, b, o, &sf);
  float max_p = 0, max_g = 0;
  std::set<std::tuple<float, float, float>> flat_colours;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      max_p = std::max(max_p, ip.at(x, y).r);
      max_g = std::max(max_g, ig.at(x, y).r);
      if (iflat.alpha(x, y) > 0)
        flat_colours.insert({iflat.at(x, y).r, iflat.at(x, y).g, iflat.at(x, y).b});
    }
  // Peak of Phong shading: kd + ks = 1.0 at the mirror point.
  EXPECT_GT(max_p, 0.9f);
  EXPECT_LT(max_g, 0.6f * max_p);
  // Who was illuminated where: per pixel, per vertex, per face.
  EXPECT_GT(sp.pixels_shaded, 1000u);
  EXPECT_EQ(sg.pixels_shaded, 0u);
  EXPECT_GT(sg.vertices_shaded, 0u);
  EXPECT_LE(sg.vertices_shaded, coarse.vertex_count());
  EXPECT_EQ(sf.pixels_shaded, 0u);
  EXPECT_EQ(sf.faces_shaded, sf.triangles_drawn);
  // Flat: one colour per face.
  EXPECT_LE(flat_colours.size(), sf.faces_shaded);
  EXPECT_GT(flat_colours.size(), 5u);
}

TEST(Render, BoxFacesHaveDiscontinuousColours) {
  // Per-face normals: a Lambertian box turned 30 degrees about the vertical, lit from the
  // camera: the two visible side faces have cos 30 and cos 60 of... (front face normals at yaw
  // +/-30 and -60 degrees): each face is uniform and the faces differ.
  const PhongBrdf b = phong(0.8, 0.0, 1.0);
  RenderOptions o = head_on(200);
  o.yaw_deg = 30;
  for (Shading s : {Shading::Flat, Shading::Gouraud, Shading::Phong}) {
    o.shading = s;
    const Image img = render_image(make_box(), b, o);
    // Seen from above, the front face spans x' in [-0.21, 0.79] of the unit bounding sphere,
    // the left face [-0.79, -0.21]: sample well inside each.
    const float left = img.at(55, 100).r, right = img.at(130, 100).r;
    // The visible faces have normals at -30 and +60 degrees from the view axis (yaw 30): lit
    // from the camera direction, their cosines are cos 30 = 0.866 and cos 60 = 0.5; a
    // perspective camera sees them at slightly different angles, hence the tolerance.
    EXPECT_NEAR(std::max(left, right), 0.8 * std::cos(deg_to_rad(30)), 0.02) << to_string(s);
    EXPECT_NEAR(std::min(left, right), 0.8 * std::cos(deg_to_rad(60)), 0.02) << to_string(s);
  }
}

TEST(Render, AreaLightCastsSoftShadowsPointLightHardOnes) {
  // Visibility = shadowed / unshadowed value per floor pixel: a point light's is 0 or 1, an area
  // light (a set of point lights with shadow rays) gives a penumbra of fractional values.
  const PhongBrdf b = phong(0.6, 0.0, 1.0);
  RenderOptions o;
  o.width = o.height = 96;
  o.floor = true;
  o.ambient = 0;
  auto fractional_pixels = [&](const Light& light, int& shadowed) {
    o.lights = {light};
    o.shadows = true;
    const Image with = render_image(make_uv_sphere(24, 48), b, o);
    o.shadows = false;
    const Image without = render_image(make_uv_sphere(24, 48), b, o);
    int mid = 0;
    shadowed = 0;
    for (int y = 0; y < 96; ++y)
      for (int x = 0; x < 96; ++x) {
        if (!(without.at(x, y).r > 1e-4f)) continue;
        const float v = with.at(x, y).r / without.at(x, y).r;
        if (v > 0.05f && v < 0.95f) ++mid;
        if (v < 0.05f) ++shadowed;
      }
    return mid;
  };
  int hard_shadow = 0, soft_shadow = 0;
  const int hard = fractional_pixels(parse_light("point:0,5,0.5,25"), hard_shadow);
  const int soft = fractional_pixels(parse_light("area:0,5,0.5,3,6,25"), soft_shadow);
  EXPECT_EQ(hard, 0);
  EXPECT_GT(hard_shadow, 100);  // the sphere does cast a shadow on the floor
  EXPECT_GT(soft, 100);
  EXPECT_LT(soft_shadow, hard_shadow);  // the umbra shrinks
}

TEST(Render, AnyBrdfAndSideBySide) {
  GgxModel g;
  g.kd = {0.3, 0.2, 0.1};
  g.ks = {1, 1, 1};
  g.f0 = {0.04, 0.04, 0.04};
  g.alpha = {0.2};
  const auto ggx = std::make_shared<GgxBrdf>(g, rgb_channels());
  const auto ph = std::make_shared<PhongBrdf>(phong(0.3, 0.2, 50));
  RenderOptions o;
  o.width = o.height = 48;
  const Image pair = render_side_by_side(make_uv_sphere(), {ph, ggx}, o);
  ASSERT_EQ(pair.width(), 96);
  const Image right = render_image(make_uv_sphere(), *ggx, o);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 48; ++x) EXPECT_EQ(pair.at(48 + x, y).g, right.at(x, y).g);
  // The GGX material is redder than green, as its kd.
  EXPECT_GT(right.at(24, 30).r, right.at(24, 30).g);
}

TEST(Render, WritesExrAndPng) {
  const PhongBrdf b = phong(0.5, 0.3, 30);
  RenderOptions o;
  o.width = 40;
  o.height = 30;
  const Image img = render_image(make_uv_sphere(), b, o);
  const auto dir = temp_dir();
  write_image(dir / "r.exr", img);
  write_image(dir / "r.png", img);
  const Image back = read_exr(dir / "r.exr");
  ASSERT_EQ(back.width(), 40);
  ASSERT_EQ(back.height(), 30);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) {
      EXPECT_NEAR(back.at(x, y).r, img.at(x, y).r, 1e-3 * (1 + img.at(x, y).r));
      EXPECT_EQ(back.alpha(x, y), img.alpha(x, y));
    }
  EXPECT_GT(std::filesystem::file_size(dir / "r.png"), 100u);
  EXPECT_THROW(write_image(dir / "r.bmp", img), gonio::InvalidOption);
}

TEST(Render, ParsesLights) {
  EXPECT_TRUE(std::holds_alternative<PointLight>(parse_light("point:1,2,3")));
  EXPECT_TRUE(std::holds_alternative<DirectionalLight>(parse_light("dir:0,0,1,2")));
  const Light a = parse_light("area:0,4,0,2,3");
  ASSERT_TRUE(std::holds_alternative<AreaLight>(a));
  EXPECT_EQ(std::get<AreaLight>(a).points.size(), 9u);
  // Faces the origin.
  EXPECT_LT(std::get<AreaLight>(a).normal.y(), -0.99);
  EXPECT_THROW(parse_light("spot:1,2,3"), gonio::InvalidOption);
  EXPECT_THROW(parse_light("point:1,x,3"), gonio::InvalidOption);
  EXPECT_THROW(parse_light("point:1,2"), gonio::InvalidOption);
  EXPECT_THROW(parse_shading("smooth"), gonio::InvalidOption);
}

TEST(Render, MeasuredTableByLookupBesideItsFit) {
  // A measured data file (a MERL table of a known material) rendered by table lookup beside the
  // analytic material: the two halves agree to the table's interpolation error, and differ
  // clearly from a different material.
  const auto fit = std::make_shared<PhongBrdf>(phong(0.5, 0.3, 20));
  const auto dir = temp_dir();
  write_merl_table(dir / "measured.binary", *fit);
  const BrdfPtr measured = open_material(dir / "measured.binary");
  EXPECT_EQ(measured->name(), "tabulated");
  RenderOptions o;
  o.width = o.height = 80;
  o.shadows = false;
  const Image pair = render_side_by_side(make_uv_sphere(), {measured, fit}, o);
  ASSERT_EQ(pair.width(), 160);
  const Image other = render_image(make_uv_sphere(), phong(0.35, 0.3, 20), o);
  double diff = 0, diff_other = 0, sum = 0;
  int covered = 0;
  for (int y = 0; y < 80; ++y)
    for (int x = 0; x < 80; ++x) {
      EXPECT_EQ(pair.alpha(x, y), pair.alpha(80 + x, y));
      if (pair.alpha(x, y) == 0) continue;
      ++covered;
      const double a = pair.at(x, y).g, b = pair.at(80 + x, y).g;
      diff += std::abs(a - b);
      diff_other += std::abs(other.at(x, y).g - b);
      sum += b;
    }
  ASSERT_GT(covered, 2000);
  ASSERT_GT(sum, 0);
  EXPECT_LT(diff / sum, 0.03);
  EXPECT_GT(diff_other / sum, 0.05);
}

TEST(Render, ImageDoesNotDependOnTheNumberOfThreads) {
  const PhongBrdf b = phong(0.4, 0.5, 80);
  RenderOptions o;
  o.width = o.height = 150;
  o.floor = true;
  o.lights = {parse_light("area:1,4,2,1.5,3,20"), parse_light("dir:1,0.2,1,0.3")};
  RenderStats s1, s3;
  o.threads = 1;
  const Image one = render_image(make_uv_sphere(16, 32), b, o, &s1);
  o.threads = 3;
  const Image three = render_image(make_uv_sphere(16, 32), b, o, &s3);
  EXPECT_EQ(s1.pixels_shaded, s3.pixels_shaded);
  EXPECT_EQ(s1.shadow_rays, s3.shadow_rays);
  EXPECT_GT(s1.shadow_rays, s1.pixels_shaded);
  for (int y = 0; y < 150; ++y)
    for (int x = 0; x < 150; ++x) {
      ASSERT_EQ(one.at(x, y).r, three.at(x, y).r) << x << "," << y;
      ASSERT_EQ(one.at(x, y).b, three.at(x, y).b) << x << "," << y;
      ASSERT_EQ(one.alpha(x, y), three.alpha(x, y));
    }
}
