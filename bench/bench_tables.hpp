// Shared by the store benchmarks: synthetic glossy RGB materials (GGX and Phong lobes with
// Schlick Fresnel over a coloured diffuse term), tabulated at MERL resolution with optional
// multiplicative noise, and the CPU clock of the calling thread.
#pragma once

#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <random>

#include "gonio/core/geometry.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/store/table.hpp"

namespace gonio::bench {

inline double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

using Material = std::function<void(const Vec3& wi, const Vec3& wo, double out[3])>;

inline double ggx_d(double cos_h, double a) {
  const double a2 = a * a, c2 = cos_h * cos_h;
  const double t = c2 * (a2 - 1) + 1;
  return a2 / (kPi * t * t);
}
inline double smith_g1(double cos_v, double a) {
  const double c2 = cos_v * cos_v;
  return 2.0 / (1.0 + std::sqrt(1.0 + a * a * (1 - c2) / std::max(c2, 1e-12)));
}
inline double schlick(double f0, double cos_d) {
  return f0 + (1 - f0) * std::pow(1 - cos_d, 5);
}

inline Material ggx_material(double alpha, std::array<double, 3> f0, std::array<double, 3> kd) {
  return [=](const Vec3& wi, const Vec3& wo, double out[3]) {
    const Vec3 h = (wi + wo).normalized();
    const double d = ggx_d(h.z(), alpha);
    const double g = smith_g1(wi.z(), alpha) * smith_g1(wo.z(), alpha);
    const double cd = std::clamp(wi.dot(h), 0.0, 1.0);
    for (int c = 0; c < 3; ++c)
      out[c] = kd[c] / kPi + schlick(f0[c], cd) * d * g / (4 * wi.z() * wo.z());
  };
}

inline Material phong_material(double ns, std::array<double, 3> ks, std::array<double, 3> kd) {
  return [=](const Vec3& wi, const Vec3& wo, double out[3]) {
    const Vec3 r = mirror(wi);
    const double cr = std::max(0.0, r.dot(wo));
    const Vec3 h = (wi + wo).normalized();
    const double fr = schlick(0.04, std::clamp(wi.dot(h), 0.0, 1.0)) / 0.04;
    for (int c = 0; c < 3; ++c)
      out[c] = kd[c] / kPi + ks[c] * fr * (ns + 2) / (2 * kPi) * std::pow(cr, ns);
  };
}

inline Material two_lobes() {
  const Material a = ggx_material(0.06, {0.95, 0.64, 0.54}, {0.02, 0.015, 0.01});
  const Material b = ggx_material(0.35, {0.04, 0.04, 0.04}, {0.25, 0.12, 0.05});
  return [=](const Vec3& wi, const Vec3& wo, double out[3]) {
    double x[3], y[3];
    a(wi, wo, x);
    b(wi, wo, y);
    for (int c = 0; c < 3; ++c) out[c] = 0.6 * x[c] + y[c];
  };
}

inline store::IsotropicTable tabulate(const Material& m, double noise, unsigned seed) {
  store::IsotropicTable t = store::IsotropicTable::make(rgb_channels());
  if (noise > 0) t.sigma.assign(3, std::vector<double>(t.cells(), 0.0));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  t.for_each_cell_above_horizon([&](int, int, int, std::size_t i, const Vec3& wi, const Vec3& wo) {
    double v[3];
    m(wi, wo, v);
    for (int c = 0; c < 3; ++c) {
      t.values[c][i] = noise > 0 ? v[c] * (1 + noise * gauss(rng)) : v[c];
      if (noise > 0) {
        t.values[c][i] = std::max(t.values[c][i], 1e-3 * v[c]);
        t.sigma[c][i] = noise * v[c];
      }
    }
  });
  return t;
}

}  // namespace gonio::bench
