// The preview renderer: rasterise to a visibility buffer (triangle id and perspective-correct
// barycentrics per pixel, z-buffered), then shade once per pixel, vertex or face according to
// the shading mode; the tables of shading modes and light kinds, and the options' checks.
#include "gonio/output/render.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <sstream>
#include <thread>

#include "bvh.hpp"
#include "gonio/core/albedo.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/memory.hpp"
#include "gonio/output/export.hpp"
#include "option_text.hpp"

namespace gonio::output {

namespace {

// The shading modes, in the order of Shading. How to add one: an enumerator in Shading, a row
// here and its case in render_image's shade_row; names and messages follow from the row.
constexpr ShadingInfo kShadings[] = {
    {Shading::Flat, "flat", "one normal per face, illuminated at the face centroid"},
    {Shading::Gouraud, "gouraud", "illuminated at the vertices, colours interpolated"},
    {Shading::Phong, "phong", "normals interpolated, illuminated at every pixel"},
};

constexpr bool shadings_follow_enumeration() {
  for (std::size_t i = 0; i < std::size(kShadings); ++i)
    if (kShadings[i].shading != static_cast<Shading>(i)) return false;
  return true;
}
static_assert(shadings_follow_enumeration(), "one row per Shading, in enumeration order");

// A light gives light: a negative intensity is a typing error, not a light.
void check_intensity(double intensity, const std::string& text) {
  if (!(intensity >= 0))
    throw InvalidOption("lights", "'" + text + "': the intensity must be >= 0");
}

Light make_point_light(const std::vector<double>& v, const std::string& text) {
  PointLight p;
  p.position = Vec3(v[0], v[1], v[2]);
  p.intensity = v.size() > 3 ? v[3] : p.position.squaredNorm();
  check_intensity(p.intensity, text);
  return p;
}

Light make_directional_light(const std::vector<double>& v, const std::string& text) {
  DirectionalLight d;
  d.towards = Vec3(v[0], v[1], v[2]);
  if (!(d.towards.norm() > 0)) throw InvalidOption("lights", "'" + text + "': zero direction");
  d.intensity = v.size() > 3 ? v[3] : 1.0;
  check_intensity(d.intensity, text);
  return d;
}

Light make_area_light(const std::vector<double>& v, const std::string& text) {
  const Vec3 c(v[0], v[1], v[2]);
  const double size = v[3];
  const int n = v.size() > 4 ? static_cast<int>(v[4]) : 4;
  if (!(size > 0) || n < 1 || n > 32 || !(c.norm() > 0))
    throw InvalidOption("lights",
                        "'" + text + "': needs SIZE > 0, 1 <= N <= 32, a centre off the origin");
  const double intensity = v.size() > 5 ? v[5] : c.squaredNorm();
  check_intensity(intensity, text);
  // A square facing the origin.
  const Vec3 w = -c.normalized();
  const Vec3 helper = std::abs(w.y()) < 0.9 ? Vec3::UnitY() : Vec3::UnitX();
  const Vec3 u = helper.cross(w).normalized() * size;
  const Vec3 vv = w.cross(u.normalized()) * size;
  AreaLight a = AreaLight::rectangle(c, u, vv, n, n, intensity);
  if (a.normal.dot(w) < 0) a.normal = -a.normal;
  return a;
}

// The kinds of light parse_light reads. How to add one: a row here with its maker (the light
// type itself lives in core/lights.hpp); the syntax in messages and help follows from the row.
constexpr LightKindInfo kLightKinds[] = {
    {"point", "point:X,Y,Z[,I]", "a point light at X,Y,Z (I: intensity, default |X,Y,Z|^2)", 3, 4,
     make_point_light},
    {"dir", "dir:X,Y,Z[,I]", "a directional light from direction X,Y,Z (I default 1)", 3, 4,
     make_directional_light},
    {"area", "area:X,Y,Z,SIZE[,N[,I]]",
     "a SIZE x SIZE square at X,Y,Z facing the origin, N x N samples (default 4)", 4, 6,
     make_area_light},
};

}  // namespace

std::span<const ShadingInfo> shadings() {
  return kShadings;
}

Shading parse_shading(std::string_view s) {
  for (const ShadingInfo& info : kShadings)
    if (info.name == s) return info.shading;
  throw InvalidOption(
      "shading",
      "names an unknown shading '" + std::string(s) + "' (known: " +
          join_names(kShadings, [](const ShadingInfo& i) { return std::string(i.name); }) + ")");
}

std::string to_string(Shading s) {
  return std::string(kShadings[static_cast<std::size_t>(s)].name);
}

std::span<const LightKindInfo> light_kinds() {
  return kLightKinds;
}

Light parse_light(std::string_view text) {
  const std::string t(text);
  const auto colon = t.find(':');
  if (colon == std::string::npos)
    throw InvalidOption(
        "lights", "'" + t + "': expected " + join_names(kLightKinds, [](const LightKindInfo& k) {
                    return std::string(k.syntax);
                  }));
  const std::string kind = t.substr(0, colon);
  std::vector<double> v;
  std::stringstream ss(t.substr(colon + 1));
  for (std::string item; std::getline(ss, item, ',');) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(x))
      throw InvalidOption("lights", "'" + t + "': '" + item + "' is not a number");
    v.push_back(x);
  }
  for (const LightKindInfo& k : kLightKinds) {
    if (k.name != kind) continue;
    if (v.size() < k.min_values || v.size() > k.max_values)
      throw InvalidOption("lights",
                          "'" + t + "': wrong number of values (" + std::string(k.syntax) + ")");
    return k.make(v, t);
  }
  throw InvalidOption(
      "lights",
      "'" + t + "': unknown kind '" + kind + "' (" +
          join_names(kLightKinds, [](const LightKindInfo& k) { return std::string(k.name); }) +
          ")");
}

void RenderOptions::validate() const {
  auto size_ok = [](int v) { return v >= 1 && v <= kMaxRenderSize; };
  if (!size_ok(width))
    throw InvalidOption("width", "must be between 1 and " + std::to_string(kMaxRenderSize) +
                                     " pixels, got " + std::to_string(width));
  if (!size_ok(height))
    throw InvalidOption("height", "must be between 1 and " + std::to_string(kMaxRenderSize) +
                                      " pixels, got " + std::to_string(height));
  if (static_cast<std::size_t>(shading) >= std::size(kShadings))
    throw InvalidOption("shading", "is not a shading mode");
  auto check_light_intensity = [](double intensity) {
    if (!(intensity >= 0 && std::isfinite(intensity)))
      throw InvalidOption("lights",
                          "intensities must be finite and >= 0, got " + value_text(intensity));
  };
  for (const Light& light : lights) {
    if (const auto* point = std::get_if<PointLight>(&light)) {
      check_light_intensity(point->intensity);
    } else if (const auto* dir = std::get_if<DirectionalLight>(&light)) {
      check_light_intensity(dir->intensity);
    } else {
      for (const PointLight& p : std::get<AreaLight>(light).points)
        check_light_intensity(p.intensity);
    }
  }
  if (!(ambient >= 0 && std::isfinite(ambient)))
    throw InvalidOption("ambient", "must be a finite number >= 0, got " + value_text(ambient));
  if (!(floor_albedo >= 0 && floor_albedo <= 1))
    throw InvalidOption("floor_albedo", "must lie in [0, 1], got " + value_text(floor_albedo));
  if (!(std::abs(yaw_deg) <= 1e6))
    throw InvalidOption(
        "yaw_deg", "must be a finite number of degrees within +-1e6, got " + value_text(yaw_deg));
  if (!(std::abs(pitch_deg) <= 1e6))
    throw InvalidOption("pitch_deg", "must be a finite number of degrees within +-1e6, got " +
                                         value_text(pitch_deg));
  if (!(fov_deg > 1 && fov_deg < 170))
    throw InvalidOption("fov_deg", "must lie in (1, 170) degrees, got " + value_text(fov_deg));
  if (!(fill > 0 && fill <= 1))
    throw InvalidOption("fill", "must lie in (0, 1], got " + value_text(fill));
  if (threads < 0)
    throw InvalidOption(
        "threads", "must be >= 0 (0: one per hardware thread), got " + std::to_string(threads));
}

std::vector<Light> default_lights() {
  PointLight key;
  key.position = Vec3(-3.0, 4.0, 5.0);
  key.intensity = key.position.squaredNorm();  // unit intensity at the origin
  DirectionalLight fill;
  fill.towards = Vec3(4.0, 0.5, 2.0);
  fill.intensity = 0.25;
  return {key, fill};
}

namespace {

struct Camera {
  Vec3 eye, right, up, fwd;
  double focal = 1;  // pixels
  double cx = 0, cy = 0;
};

// Orthonormal tangent frame around a unit normal (Duff et al. 2017).
inline void tangent_frame(const Vec3& n, Vec3& t, Vec3& b) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double bb = n.x() * n.y() * a;
  t = Vec3(1.0 + sign * n.x() * n.x() * a, sign * bb, -sign * n.x());
  b = Vec3(bb, sign + n.y() * n.y() * a, -n.y());
}

// Directional albedo against cos(theta_o), tabulated for the ambient term.
struct AlbedoTable {
  static constexpr int kN = 17;
  std::vector<std::array<double, 3>> rho;  // kN entries, cos from 0 to 1
  std::array<double, 3> at(double c) const {
    const double x = std::clamp(c, 0.0, 1.0) * (kN - 1);
    const int i = std::min(kN - 2, static_cast<int>(x));
    const double f = x - i;
    std::array<double, 3> out;
    for (int k = 0; k < 3; ++k)
      out[static_cast<std::size_t>(k)] =
          (1 - f) * rho[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] +
          f * rho[static_cast<std::size_t>(i + 1)][static_cast<std::size_t>(k)];
    return out;
  }
};

class Shader {
 public:
  Shader(const Brdf& brdf, const RenderOptions& opts, const TriangleBvh* bvh)
      : brdf_(brdf), opts_(opts), bvh_(bvh), fr_(brdf.channels().size()) {
    std::vector<double> idx(brdf.channels().size());
    for (std::size_t c = 0; c < idx.size(); ++c) idx[c] = static_cast<double>(c);
    const auto rgb = to_rgb(idx, brdf.channels());
    for (int k = 0; k < 3; ++k)
      rgb_index_[k] = static_cast<std::size_t>(rgb[static_cast<std::size_t>(k)]);
    if (opts.ambient > 0) {
      AlbedoOptions ao;
      ao.nodes_per_panel = 6;
      ao.azimuth_nodes = 16;
      ao.finest_angle = 1e-3;
      albedo_.rho.resize(AlbedoTable::kN);
      std::vector<double> rho(fr_.size());
      for (int i = 0; i < AlbedoTable::kN; ++i) {
        const double c = std::max(1e-3, static_cast<double>(i) / (AlbedoTable::kN - 1));
        const Vec3 wo(std::sqrt(1 - c * c), 0.0, c);
        directional_albedo(brdf, wo, rho, ao);
        for (int k = 0; k < 3; ++k)
          albedo_.rho[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] =
              std::clamp(rho[rgb_index_[k]], 0.0, 1.0);
      }
    }
  }

  // Radiance at p with shading normal n seen from `eye`; `offset_normal` lifts shadow rays off
  // the surface. floor_albedo >= 0 shades a Lambertian floor instead of the material.
  Rgb shade(const Vec3& p, const Vec3& n_in, const Vec3& offset_normal, const Vec3& eye,
            double floor_albedo, std::size_t& shadow_rays) const {
    const Vec3 n = n_in.normalized();
    const Vec3 v = (eye - p).normalized();
    Vec3 t, b;
    tangent_frame(n, t, b);
    const Vec3 wo(t.dot(v), b.dot(v), n.dot(v));
    double acc[3] = {0, 0, 0};
    if (opts_.ambient > 0) {
      if (floor_albedo >= 0) {
        for (double& a : acc) a += opts_.ambient * floor_albedo;
      } else {
        const auto rho = albedo_.at(wo.z());
        for (int k = 0; k < 3; ++k) acc[k] += opts_.ambient * rho[static_cast<std::size_t>(k)];
      }
    }
    const Vec3 origin = p + 1e-3 * offset_normal;
    auto add = [&](const LightSample& s) {
      if (!(s.scale > 0)) return;
      const double cos_i = n.dot(s.l);
      if (cos_i <= 0) return;
      if (opts_.shadows && bvh_) {
        ++shadow_rays;
        if (bvh_->occluded(origin, s.l, 1e-5, s.distance)) return;
      }
      if (floor_albedo >= 0) {
        for (double& a : acc) a += s.scale * floor_albedo * cos_i;
        return;
      }
      const Vec3 wi(t.dot(s.l), b.dot(s.l), cos_i);
      brdf_.eval(wi, wo, fr_);
      const double w = s.scale * kPi * cos_i;
      for (int k = 0; k < 3; ++k) acc[k] += w * fr_[rgb_index_[k]];
    };
    for (const Light& light : opts_.lights) {
      if (const auto* pl = std::get_if<PointLight>(&light)) {
        add(pl->at(p));
      } else if (const auto* dl = std::get_if<DirectionalLight>(&light)) {
        add(dl->at(p));
      } else {
        for (const LightSample& s : std::get<AreaLight>(light).at(p)) add(s);
      }
    }
    return {static_cast<float>(acc[0]), static_cast<float>(acc[1]), static_cast<float>(acc[2])};
  }

 private:
  const Brdf& brdf_;
  const RenderOptions& opts_;
  const TriangleBvh* bvh_;
  mutable std::vector<double> fr_;
  std::size_t rgb_index_[3] = {0, 0, 0};
  AlbedoTable albedo_;
};

// Worker threads for per-pixel shading: `requested` when positive, else one per hardware thread
// (at most 8); small images are shaded on the calling thread.
int render_threads(int requested, std::size_t pixels) {
  if (requested > 0) return std::min(requested, 64);
  if (pixels < 128 * 128) return 1;
  const unsigned hw = std::thread::hardware_concurrency();
  return static_cast<int>(std::clamp(hw, 1u, 8u));
}

Vec3 rotate(const Vec3& p, double yaw, double pitch) {
  const double cy = std::cos(yaw), sy = std::sin(yaw), cp = std::cos(pitch), sp = std::sin(pitch);
  const Vec3 a(cy * p.x() + sy * p.z(), p.y(), -sy * p.x() + cy * p.z());
  return {a.x(), cp * a.y() - sp * a.z(), sp * a.y() + cp * a.z()};
}

}  // namespace

Image render_image(const Mesh& mesh_in, const Brdf& brdf, const RenderOptions& opts,
                   RenderStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  opts.validate();
  mesh_in.validate();
  RenderStats st;

  // World-space mesh: centred on its bounds, scaled to a unit bounding sphere, oriented.
  Vec3 lo = mesh_in.positions[0], hi = lo;
  for (const Vec3& p : mesh_in.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec3 centre = 0.5 * (lo + hi);
  double radius = 0;
  for (const Vec3& p : mesh_in.positions) radius = std::max(radius, (p - centre).norm());
  if (!(radius > 0)) throw Error("mesh has zero extent");
  const double yaw = deg_to_rad(opts.yaw_deg), pitch = deg_to_rad(opts.pitch_deg);
  std::vector<Vec3> P(mesh_in.vertex_count()), N(mesh_in.vertex_count());
  double min_y = HUGE_VAL;
  for (std::size_t i = 0; i < P.size(); ++i) {
    P[i] = rotate((mesh_in.positions[i] - centre) / radius, yaw, pitch);
    N[i] = rotate(mesh_in.normals[i], yaw, pitch).normalized();
    min_y = std::min(min_y, P[i].y());
  }
  std::vector<std::array<int, 3>> T = mesh_in.triangles;
  const std::size_t object_triangles = T.size();
  if (opts.floor) {
    const double y = min_y - 1e-3, s = 3.5;
    const int base = static_cast<int>(P.size());
    for (const Vec3& c : {Vec3(-s, y, -s), Vec3(-s, y, s), Vec3(s, y, s), Vec3(s, y, -s)}) {
      P.push_back(c);
      N.push_back(Vec3::UnitY());
    }
    T.push_back({base, base + 1, base + 2});
    T.push_back({base, base + 2, base + 3});
  }
  std::vector<Vec3> face_normal(T.size());
  for (std::size_t f = 0; f < T.size(); ++f) {
    const Vec3& a = P[static_cast<std::size_t>(T[f][0])];
    const Vec3 n =
        (P[static_cast<std::size_t>(T[f][1])] - a).cross(P[static_cast<std::size_t>(T[f][2])] - a);
    face_normal[f] = n.norm() > 0 ? n.normalized() : N[static_cast<std::size_t>(T[f][0])];
  }

  std::unique_ptr<TriangleBvh> bvh;
  if (opts.shadows) {
    std::vector<TriangleBvh::Triangle> tris(T.size());
    for (std::size_t f = 0; f < T.size(); ++f)
      tris[f] = {P[static_cast<std::size_t>(T[f][0])], P[static_cast<std::size_t>(T[f][1])],
                 P[static_cast<std::size_t>(T[f][2])]};
    bvh = std::make_unique<TriangleBvh>(std::move(tris));
  }

  // Camera on a circle in the y-z plane (raised when there is a floor), looking at the origin.
  Camera cam;
  const double half = deg_to_rad(opts.fov_deg) / 2;
  const double dist = 1.0 / std::sin(std::min(half * opts.fill, 1.5));
  const double elev = opts.floor ? deg_to_rad(18.0) : 0.0;
  cam.eye = dist * Vec3(0, std::sin(elev), std::cos(elev));
  cam.fwd = (-cam.eye).normalized();
  cam.right = cam.fwd.cross(Vec3::UnitY()).normalized();
  cam.up = cam.right.cross(cam.fwd);
  cam.focal = 0.5 * opts.height / std::tan(half);
  cam.cx = 0.5 * opts.width;
  cam.cy = 0.5 * opts.height;

  const int W = opts.width, H = opts.height;
  const std::size_t npix = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
  // Per-pixel buffers on huge pages: a fresh render's page faults would otherwise cost a good
  // part of its time on machines where faults are slow.
  HugePageVector<float> inv_z(npix, 0.0f);  // 1 / depth; 0 = empty
  HugePageVector<int> tri_id(npix, -1);
  HugePageVector<std::array<float, 2>> bary(npix);

  // Screen projection of every vertex.
  struct Proj {
    double x, y, iz;  // pixel coordinates and 1 / depth
    bool ok;
  };
  std::vector<Proj> proj(P.size());
  for (std::size_t i = 0; i < P.size(); ++i) {
    const Vec3 q = P[i] - cam.eye;
    const double z = q.dot(cam.fwd);
    if (z < 1e-3) {
      proj[i] = {0, 0, 0, false};
      continue;
    }
    proj[i] = {cam.cx + cam.focal * q.dot(cam.right) / z, cam.cy - cam.focal * q.dot(cam.up) / z,
               1.0 / z, true};
  }
  for (std::size_t f = 0; f < T.size(); ++f) {
    const auto& tri = T[f];
    const Proj& a = proj[static_cast<std::size_t>(tri[0])];
    const Proj& b = proj[static_cast<std::size_t>(tri[1])];
    const Proj& c = proj[static_cast<std::size_t>(tri[2])];
    if (!a.ok || !b.ok || !c.ok) continue;  // crosses the near plane: not in a preview scene
    // Back-face culling in world space.
    if (face_normal[f].dot(cam.eye - P[static_cast<std::size_t>(tri[0])]) <= 0) continue;
    const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (std::abs(area) < 1e-12) continue;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x, b.x, c.x}))));
    const int x1 = std::min(W - 1, static_cast<int>(std::ceil(std::max({a.x, b.x, c.x}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y, b.y, c.y}))));
    const int y1 = std::min(H - 1, static_cast<int>(std::ceil(std::max({a.y, b.y, c.y}))));
    if (x0 > x1 || y0 > y1) continue;
    ++st.triangles_drawn;
    const double inv_area = 1.0 / area;
    for (int y = y0; y <= y1; ++y) {
      const double py = y + 0.5;
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5;
        // Screen-space barycentrics from edge functions (either winding).
        const double w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) * inv_area;
        const double w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) * inv_area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double iz = w0 * a.iz + w1 * b.iz + w2 * c.iz;
        const std::size_t pi =
            static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
        if (iz <= inv_z[pi]) continue;
        inv_z[pi] = static_cast<float>(iz);
        tri_id[pi] = static_cast<int>(f);
        // Perspective-correct barycentrics.
        bary[pi] = {static_cast<float>(w0 * a.iz / iz), static_cast<float>(w1 * b.iz / iz)};
      }
    }
  }

  Shader shader(brdf, opts, bvh.get());
  auto floor_albedo_of = [&](std::size_t f) {
    return f >= object_triangles ? opts.floor_albedo : -1.0;
  };
  Image img(W, H, opts.background, 0.0f);

  // Per-vertex (Gouraud) and per-face (flat) illumination, computed on first use.
  std::vector<Rgb> vertex_colour, face_colour;
  std::vector<char> vertex_done, face_done;
  if (opts.shading == Shading::Gouraud) {
    vertex_colour.resize(P.size());
    vertex_done.assign(P.size(), 0);
  } else if (opts.shading == Shading::Flat) {
    face_colour.resize(T.size());
    face_done.assign(T.size(), 0);
  }

  // One row of pixels with `sh` (its own BRDF scratch), counting into `rays` and `pixels`.
  auto shade_row = [&](const Shader& sh, int y, std::size_t& rays, std::size_t& pixels) {
    for (int x = 0; x < W; ++x) {
      const std::size_t pi =
          static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
      const int fid = tri_id[pi];
      if (fid < 0) continue;
      const std::size_t f = static_cast<std::size_t>(fid);
      const auto& tri = T[f];
      const double b0 = bary[pi][0], b1 = bary[pi][1], b2 = 1.0 - b0 - b1;
      const double fa = floor_albedo_of(f);
      Rgb c;
      switch (opts.shading) {
        case Shading::Flat: {
          if (!face_done[f]) {
            const Vec3 centroid =
                (P[static_cast<std::size_t>(tri[0])] + P[static_cast<std::size_t>(tri[1])] +
                 P[static_cast<std::size_t>(tri[2])]) /
                3.0;
            face_colour[f] = sh.shade(centroid, face_normal[f], face_normal[f], cam.eye, fa, rays);
            face_done[f] = 1;
            ++st.faces_shaded;
          }
          c = face_colour[f];
          break;
        }
        case Shading::Gouraud: {
          Rgb vc[3];
          for (int k = 0; k < 3; ++k) {
            const std::size_t v = static_cast<std::size_t>(tri[static_cast<std::size_t>(k)]);
            if (!vertex_done[v]) {
              vertex_colour[v] = sh.shade(P[v], N[v], N[v], cam.eye, fa, rays);
              vertex_done[v] = 1;
              ++st.vertices_shaded;
            }
            vc[k] = vertex_colour[v];
          }
          c = {static_cast<float>(b0 * vc[0].r + b1 * vc[1].r + b2 * vc[2].r),
               static_cast<float>(b0 * vc[0].g + b1 * vc[1].g + b2 * vc[2].g),
               static_cast<float>(b0 * vc[0].b + b1 * vc[1].b + b2 * vc[2].b)};
          break;
        }
        case Shading::Phong: {
          const Vec3 p = b0 * P[static_cast<std::size_t>(tri[0])] +
                         b1 * P[static_cast<std::size_t>(tri[1])] +
                         b2 * P[static_cast<std::size_t>(tri[2])];
          const Vec3 n = b0 * N[static_cast<std::size_t>(tri[0])] +
                         b1 * N[static_cast<std::size_t>(tri[1])] +
                         b2 * N[static_cast<std::size_t>(tri[2])];
          c = sh.shade(p, n, face_normal[f], cam.eye, fa, rays);
          ++pixels;
          break;
        }
      }
      img.at(x, y) = c;
      img.alpha(x, y) = 1.0f;
    }
  };

  // Flat and Gouraud shading fill per-face / per-vertex caches as they go: one thread. Phong
  // shading is independent per pixel: rows are handed out to worker threads, each with its own
  // copy of the shader, so the image is the same for any number of threads.
  const int threads = opts.shading == Shading::Phong ? render_threads(opts.threads, npix) : 1;
  if (threads <= 1) {
    for (int y = 0; y < H; ++y) shade_row(shader, y, st.shadow_rays, st.pixels_shaded);
  } else {
    std::atomic<int> next_row{0};
    std::vector<std::size_t> rays(static_cast<std::size_t>(threads), 0),
        pixels(static_cast<std::size_t>(threads), 0);
    std::vector<std::exception_ptr> failure(static_cast<std::size_t>(threads));
    auto worker = [&](std::size_t k) {
      try {
        const Shader own = shader;
        for (int y; (y = next_row.fetch_add(1)) < H;) shade_row(own, y, rays[k], pixels[k]);
      } catch (...) {
        failure[k] = std::current_exception();
        next_row = H;
      }
    };
    std::vector<std::thread> pool;
    for (std::size_t k = 1; k < static_cast<std::size_t>(threads); ++k)
      pool.emplace_back(worker, k);
    worker(0);
    for (auto& t : pool) t.join();
    for (const auto& e : failure)
      if (e) std::rethrow_exception(e);
    for (std::size_t k = 0; k < rays.size(); ++k) {
      st.shadow_rays += rays[k];
      st.pixels_shaded += pixels[k];
    }
  }
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (stats) *stats = st;
  return img;
}

Image render_side_by_side(const Mesh& mesh, const std::vector<BrdfPtr>& brdfs,
                          const RenderOptions& opts) {
  if (brdfs.empty()) throw InvalidOption("brdfs", "is empty: no material to render");
  opts.validate();
  Image out(opts.width * static_cast<int>(brdfs.size()), opts.height, opts.background, 0.0f);
  for (std::size_t k = 0; k < brdfs.size(); ++k)
    out.blit(render_image(mesh, *brdfs[k], opts), opts.width * static_cast<int>(k), 0);
  return out;
}

}  // namespace gonio::output
