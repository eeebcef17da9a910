// Numerical directional-hemispherical reflectance, concentrated around the mirror direction.
#include "gonio/core/albedo.hpp"

#include <algorithm>
#include <cmath>

#include "gonio/core/error.hpp"

namespace gonio {

void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  if (n < 1) throw Error("Gauss-Legendre needs at least one node");
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < (n + 1) / 2; ++i) {
    double z = std::cos(kPi * (i + 0.75) / (n + 0.5));
    double dp = 1;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = 0;
      for (int k = 1; k <= n; ++k) {
        const double p2 = p1;
        p1 = p0;
        p0 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p2) / k;
      }
      dp = n * (z * p0 - p1) / (z * z - 1.0);
      const double dz = p0 / dp;
      z -= dz;
      if (std::abs(dz) < 1e-16) break;
    }
    x[i] = -z;
    x[n - 1 - i] = z;
    w[i] = w[n - 1 - i] = 2.0 / ((1.0 - z * z) * dp * dp);
  }
}

void directional_albedo(const Brdf& brdf, const Vec3& wi_in, std::span<double> rho,
                        const AlbedoOptions& opts) {
  const std::size_t nc = brdf.channels().size();
  if (rho.size() != nc) throw Error("albedo: output span must have one entry per channel");
  std::fill(rho.begin(), rho.end(), 0.0);
  if (!(wi_in.z() > 0)) return;
  const Vec3 wi = wi_in.normalized();
  const Vec3 r = mirror(wi);  // unit, same polar angle as wi
  // Frame around r: t1 in the plane of r and N (pointing up), t2 horizontal.
  const double rz = std::clamp(r.z(), 0.0, 1.0);
  const double sin_r = std::sqrt(std::max(0.0, 1.0 - rz * rz));
  Vec3 t1, t2;
  if (sin_r > 1e-12) {
    t1 = (Vec3::UnitZ() - rz * r) / sin_r;  // t1.z = sin_r
    t2 = r.cross(t1);                       // t2.z = 0
  } else {
    t1 = Vec3::UnitX();
    t2 = Vec3::UnitY();
  }
  const double theta_r = std::atan2(sin_r, rz);

  // Panel edges in the angle a from r: geometric grading from finest_angle, plus the angles where
  // the cone around r touches and leaves the horizon and where it is perpendicular to r.
  const double a_max = std::min(kPi, kPi / 2 + theta_r);
  std::vector<double> edges = {0.0};
  for (double a = opts.finest_angle; a < a_max; a *= 2) edges.push_back(a);
  for (double a : {kPi / 2 - theta_r, kPi / 2, a_max})
    if (a > 0 && a <= a_max) edges.push_back(a);
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end(),
                          [](double p, double q) { return std::abs(p - q) < 1e-15; }),
              edges.end());

  std::vector<double> xa, wa, xb, wb;
  gauss_legendre(opts.nodes_per_panel, xa, wa);
  gauss_legendre(opts.azimuth_nodes, xb, wb);
  std::vector<double> fr(nc);
  for (std::size_t k = 0; k + 1 < edges.size(); ++k) {
    const double lo = edges[k], hi = edges[k + 1];
    const double half = 0.5 * (hi - lo), mid = 0.5 * (hi + lo);
    for (int i = 0; i < opts.nodes_per_panel; ++i) {
      const double a = mid + half * xa[i];
      const double ca = std::cos(a), sa = std::sin(a);
      // Above the horizon where ca rz + sa cos(b) sin_r > 0, i.e. |b| < b_max.
      double b_max;
      if (sa * sin_r <= 1e-300) {
        b_max = ca * rz > 0 ? kPi : 0.0;
      } else {
        const double c = -ca * rz / (sa * sin_r);
        b_max = c <= -1 ? kPi : c >= 1 ? 0.0 : std::acos(c);
      }
      if (b_max <= 0) continue;
      const double wa_i = wa[i] * half * sa;  // d omega = sin a da db
      for (int j = 0; j < opts.azimuth_nodes; ++j) {
        const double b = b_max * xb[j];
        const Vec3 wo = ca * r + sa * (std::cos(b) * t1 + std::sin(b) * t2);
        const double co = wo.z();
        if (!(co > 0)) continue;
        brdf.eval(wi, wo, fr);
        const double w = wa_i * wb[j] * b_max * co;
        for (std::size_t c = 0; c < nc; ++c) rho[c] += w * fr[c];
      }
    }
  }
}

std::vector<double> directional_albedo(const Brdf& brdf, const Vec3& wi,
                                       const AlbedoOptions& opts) {
  std::vector<double> rho(brdf.channels().size());
  directional_albedo(brdf, wi, rho, opts);
  return rho;
}

}  // namespace gonio
