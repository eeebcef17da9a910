// Preview renderer benchmark: a 512 x 512 Phong-shaded sphere (the default scene of `gonio
// render`: UV sphere, key point light and fill directional light, ambient term, shadow rays)
// against the target of at most 100 ms.
//
// The figures are disturbed by whatever else runs on the machine, so the run also times a
// baseline measured alongside: the same image computed without a mesh (an analytic ray-sphere
// hit per pixel, the same camera, lights and BRDF, no shadow rays), i.e. the least work any
// renderer must do to shade those pixels. Each timing is the median of REPEATS runs,
// interleaved.
// Usage: bench_render [SIZE (512)] [REPEATS (15)]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "gonio/core/phong.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/render.hpp"

using namespace gonio;
using namespace gonio::output;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

PhongBrdf material() {
  PhongModel m(PhongVariant::Classic, 3, true);
  m.ka = {0.01, 0.01, 0.01};
  m.kd = {0.5, 0.3, 0.2};
  m.ks = {0.4, 0.4, 0.4};
  m.ns = {60};
  return PhongBrdf(m, rgb_channels());
}

// The baseline: a unit sphere hit analytically per pixel, shaded with the BRDF under the same
// lights (no ambient table, no shadows), camera as RenderOptions describes it.
double baseline_image(const Brdf& brdf, const RenderOptions& o, Image& img) {
  const double half = deg_to_rad(o.fov_deg) / 2;
  const double dist = 1.0 / std::sin(half * o.fill);
  const Vec3 eye(0, 0, dist);
  const double focal = 0.5 * o.height / std::tan(half);
  std::vector<double> fr(3);
  double sum = 0;
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      const Vec3 d =
          Vec3((x + 0.5 - 0.5 * o.width) / focal, -(y + 0.5 - 0.5 * o.height) / focal, -1.0)
              .normalized();
      const double b = eye.dot(d), c = eye.squaredNorm() - 1.0, disc = b * b - c;
      if (disc < 0) continue;
      const Vec3 p = eye + (-b - std::sqrt(disc)) * d;
      const Vec3 n = p.normalized();
      const Vec3 t = (std::abs(n.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitX()).cross(n).normalized();
      const Vec3 bt = n.cross(t);
      const Vec3 v = (eye - p).normalized();
      const Vec3 wo(t.dot(v), bt.dot(v), n.dot(v));
      double acc[3] = {0, 0, 0};
      for (const Light& light : o.lights) {
        LightSample s;
        if (const auto* pl = std::get_if<PointLight>(&light))
          s = pl->at(p);
        else if (const auto* dl = std::get_if<DirectionalLight>(&light))
          s = dl->at(p);
        else
          continue;
        const double ci = n.dot(s.l);
        if (ci <= 0 || !(s.scale > 0)) continue;
        brdf.eval(Vec3(t.dot(s.l), bt.dot(s.l), ci), wo, fr);
        for (int k = 0; k < 3; ++k) acc[k] += s.scale * kPi * ci * fr[static_cast<std::size_t>(k)];
      }
      img.at(x, y) = {static_cast<float>(acc[0]), static_cast<float>(acc[1]),
                      static_cast<float>(acc[2])};
      sum += acc[1];
    }
  return sum;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 15;
  if (size < 16 || size > 4096 || repeats < 1 || repeats > 1000) {
    std::fprintf(stderr, "usage: bench_render [SIZE in [16, 4096]] [REPEATS in [1, 1000]]\n");
    return 2;
  }
  const PhongBrdf brdf = material();
  const Mesh sphere = make_uv_sphere();
  RenderOptions o;
  o.width = o.height = size;
  o.shading = Shading::Phong;

  // Warm-up (page faults, caches).
  RenderStats st;
  render_image(sphere, brdf, o, &st);
  Image base_img(size, size, {0, 0, 0}, 0.0f);
  volatile double sink = baseline_image(brdf, o, base_img);

  std::vector<double> t_render, t_noshadow, t_base;
  RenderOptions no_shadows = o;
  no_shadows.shadows = false;
  for (int r = 0; r < repeats; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    const Image img = render_image(sphere, brdf, o, &st);
    t_render.push_back(seconds_since(t0));
    sink = sink + img.at(size / 2, size / 2).g;
    t0 = std::chrono::steady_clock::now();
    const Image img2 = render_image(sphere, brdf, no_shadows);
    t_noshadow.push_back(seconds_since(t0));
    sink = sink + img2.at(size / 2, size / 2).g;
    t0 = std::chrono::steady_clock::now();
    sink = sink + baseline_image(brdf, o, base_img);
    t_base.push_back(seconds_since(t0));
  }
  const double render_s = median(t_render), noshadow_s = median(t_noshadow),
               base_s = median(t_base);
  const double best_s = *std::min_element(t_render.begin(), t_render.end());
  const double target_s = 0.100 * (static_cast<double>(size) * size) / (512.0 * 512.0);

  std::printf(
      "== preview render: %d x %d Phong-shaded UV sphere (%zu triangles), default lights, "
      "ambient, shadow rays; median of %d ==\n",
      size, size, sphere.triangles.size(), repeats);
  std::printf("pixels shaded %zu, shadow rays %zu, triangles drawn %zu\n", st.pixels_shaded,
              st.shadow_rays, st.triangles_drawn);
  std::printf("%-44s %10s\n", "", "ms");
  std::printf("%-44s %10.2f\n", "render_image (phong, shadows)", 1e3 * render_s);
  std::printf("%-44s %10.2f\n", "render_image (phong, no shadows)", 1e3 * noshadow_s);
  std::printf("%-44s %10.2f\n", "baseline: analytic sphere, no shadows", 1e3 * base_s);
  std::printf("fastest render_image run: %.2f ms\n", 1e3 * best_s);
  std::printf("ratio render / baseline: %.2f\n", render_s / base_s);
  std::printf("ratio render / target (%.0f ms): %.3f  %s\n", 1e3 * target_s, render_s / target_s,
              render_s <= target_s ? "MET" : "MISSED");
  return 0;
}
