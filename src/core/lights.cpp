// Point, directional and area lights: direction and arriving intensity at a surface point.
#include "gonio/core/lights.hpp"

#include <cmath>
#include <limits>

#include "gonio/core/error.hpp"

namespace gonio {

LightSample PointLight::at(const Vec3& p) const {
  const Vec3 d = position - p;
  const double dist = d.norm();
  if (!(dist > 0)) return {Vec3::UnitZ(), 0.0, 0.0};
  const double s = falloff == Falloff::InverseSquare ? intensity / (dist * dist) : intensity;
  return {d / dist, s, dist};
}

LightSample DirectionalLight::at(const Vec3& /*p*/) const {
  const double n = towards.norm();
  if (!(n > 0)) throw Error("a directional light needs a non-zero direction");
  return {towards / n, intensity, std::numeric_limits<double>::infinity()};
}

AreaLight AreaLight::rectangle(const Vec3& centre, const Vec3& u, const Vec3& v, int nu, int nv,
                               double total_intensity, Falloff falloff, bool one_sided) {
  if (nu < 1 || nv < 1) throw Error("a rectangular area light needs at least 1 x 1 points");
  const Vec3 n = u.cross(v);
  if (!(n.norm() > 0)) throw Error("a rectangular area light needs two independent edges");
  AreaLight light;
  light.normal = n.normalized();
  light.one_sided = one_sided;
  const double each = total_intensity / (static_cast<double>(nu) * nv);
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double a = (i + 0.5) / nu - 0.5, b = (j + 0.5) / nv - 0.5;
      light.points.push_back({centre + a * u + b * v, each, falloff});
    }
  return light;
}

AreaLight AreaLight::disc(const Vec3& centre, const Vec3& normal, double radius, int rings,
                          int sectors, double total_intensity, Falloff falloff, bool one_sided) {
  if (rings < 1 || sectors < 1) throw Error("a disc area light needs at least one ring and sector");
  if (!(normal.norm() > 0) || !(radius > 0))
    throw Error("a disc area light needs a normal and a positive radius");
  AreaLight light;
  light.normal = normal.normalized();
  light.one_sided = one_sided;
  // An orthonormal frame (t, b) in the disc plane.
  const Vec3 helper = std::abs(light.normal.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 t = light.normal.cross(helper).normalized();
  const Vec3 b = light.normal.cross(t);
  const double each = total_intensity / (static_cast<double>(rings) * sectors);
  for (int r = 0; r < rings; ++r) {
    // Equal-area rings: the radius of the cell centre goes with sqrt of the area fraction.
    const double rho = radius * std::sqrt((r + 0.5) / rings);
    for (int s = 0; s < sectors; ++s) {
      const double phi = 2.0 * kPi * (s + 0.5 * (r % 2)) / sectors;
      light.points.push_back(
          {centre + rho * (std::cos(phi) * t + std::sin(phi) * b), each, falloff});
    }
  }
  return light;
}

std::vector<LightSample> AreaLight::at(const Vec3& p) const {
  std::vector<LightSample> out;
  out.reserve(points.size());
  for (const PointLight& pl : points) {
    LightSample s = pl.at(p);
    if (one_sided) {
      // Direction from the emitter towards the receiver is -l.
      const double c = -s.l.dot(normal);
      s.scale = c > 0 ? s.scale * c : 0.0;
    }
    out.push_back(s);
  }
  return out;
}

std::vector<LightSample> illuminate(const Light& light, const Vec3& p) {
  return std::visit(
      [&](const auto& l) -> std::vector<LightSample> {
        if constexpr (std::is_same_v<std::decay_t<decltype(l)>, AreaLight>)
          return l.at(p);
        else
          return {l.at(p)};
      },
      light);
}

}  // namespace gonio
