// The CPU preview renderer: a z-buffered triangle rasteriser over a mesh with per-vertex normals,
// shaded with any Brdf under point, directional and area lights (core/lights.hpp) plus an ambient
// term, in one of the three shading modes of the seed (ch. 8.4):
//   flat:    one normal per face (the geometric normal), illuminated once at the face centroid;
//   gouraud: illuminated at the vertices with their normals, colours interpolated;
//   phong:   normals (and positions) interpolated, illuminated at every pixel.
// Shadow rays (against a BVH of the scene's triangles) make area lights cast soft shadows.
//
// Pixel values are linear radiance for unit-intensity lights in the cosine-weighted units of
// conventions.md: a light of intensity s contributes s * pi * f_r(wi, wo) * cos(theta_i), so a
// white Lambertian surface facing a unit directional light has value 1. The ambient term is
// ambient * rho(wo), rho the directional albedo of the material (core/albedo.hpp), i.e. the light
// reflected from a uniform unit environment: the seed's ka I_a for any material.
//
// The shading modes and the kinds of light are one table each (shadings(), light_kinds()), from
// which their names and messages are derived.
#pragma once

#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/lights.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"

namespace gonio::output {

enum class Shading { Flat, Gouraud, Phong };
struct ShadingInfo {
  Shading shading;
  std::string_view name;         // as parse_shading takes it and to_string gives it
  std::string_view description;  // one line
};
// The shading modes, in the order of the enumeration.
std::span<const ShadingInfo> shadings();
// "flat", "gouraud", "phong"; InvalidOption on field "shading" otherwise, listing the names.
Shading parse_shading(std::string_view s);
std::string to_string(Shading s);

// A kind of light as parse_light reads it: "KIND:V1,V2,...".
struct LightKindInfo {
  std::string_view name;         // KIND
  std::string_view syntax;       // the whole text with its values, e.g. "point:X,Y,Z[,I]"
  std::string_view description;  // one line
  std::size_t min_values, max_values;
  // The light of values (their count checked); `text` is the whole text, for messages.
  Light (*make)(const std::vector<double>& values, const std::string& text);
};
std::span<const LightKindInfo> light_kinds();

// Parses a light: "point:X,Y,Z[,I]", "dir:X,Y,Z[,I]" (direction towards the light),
// "area:X,Y,Z,SIZE[,N[,I]]" (a SIZE x SIZE square facing the origin sampled by N x N points,
// default 4). Points and area lights fall off with the inverse square of the distance.
// InvalidOption on field "lights" for malformed text.
Light parse_light(std::string_view text);

// The lights used when none are given: a key point light above-left-front and a weak fill
// directional light from the right.
std::vector<Light> default_lights();

struct RenderOptions {
  int width = 512, height = 512;  // pixels, 1 to kMaxRenderSize
  Shading shading = Shading::Phong;
  std::vector<Light> lights = default_lights();  // intensities finite and >= 0
  double ambient = 0.05;      // intensity of the uniform ambient light, finite and >= 0
  bool shadows = true;        // cast shadow rays
  bool floor = false;         // a grey Lambertian floor under the object (to catch shadows)
  double floor_albedo = 0.5;  // in [0, 1]
  // Object orientation (degrees, each within +-1e6): rotation about the vertical axis, then
  // about the horizontal.
  double yaw_deg = 0, pitch_deg = 0;
  double fov_deg = 30;  // vertical field of view, in (1, 170) degrees
  Rgb background = {0.0f, 0.0f, 0.0f};
  // The mesh is scaled to a unit bounding sphere at the origin; the camera looks at the origin
  // from +z at the distance d = 1 / sin(fill * fov / 2), where the sphere spans `fill` of the
  // frame height (raised 18 degrees when there is a floor); in (0, 1].
  double fill = 0.85;
  // Threads shading pixels in Phong mode: 0 = one per hardware thread (at most 8; images under
  // 128 x 128 use one). The image does not depend on the number. >= 0.
  int threads = 0;

  // Throws InvalidOption naming the first field out of its domain.
  void validate() const;
};

// The largest image width and height render_image draws.
inline constexpr int kMaxRenderSize = 8192;

struct RenderStats {
  std::size_t triangles_drawn = 0;
  std::size_t pixels_shaded = 0;    // illumination evaluations at pixels
  std::size_t vertices_shaded = 0;  // illumination evaluations at vertices (Gouraud)
  std::size_t faces_shaded = 0;     // illumination evaluations at faces (flat)
  std::size_t shadow_rays = 0;
  double seconds = 0;
};

// Renders `mesh` with `brdf` (options validated first). The mesh is centred on its bounding sphere;
// colours use the material's R, G, B channels (one channel renders grey).
Image render_image(const Mesh& mesh, const Brdf& brdf, const RenderOptions& opts = {},
                   RenderStats* stats = nullptr);

// Renders the same scene with each material and places the images side by side, left to right;
// InvalidOption on "brdfs" when there is none.
Image render_side_by_side(const Mesh& mesh, const std::vector<BrdfPtr>& brdfs,
                          const RenderOptions& opts = {});

}  // namespace gonio::output
