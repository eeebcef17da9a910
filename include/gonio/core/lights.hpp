// Light sources for shading (seed ch. 8.3): point lights (L = (p_l - p) / |p_l - p|), directional
// lights (constant L) and area lights approximated by a set of point lights on a rectangle or a
// disc. Each gives, at a surface point, the unit direction towards the light and the irradiance
// scale it delivers across a surface facing it (intensity times falloff).
#pragma once

#include <variant>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio {

// What reaches a surface point from one (point-like) emitter.
struct LightSample {
  Vec3 l;               // unit vector from the surface point towards the emitter
  double scale = 0;     // intensity arriving, before the receiver's cosine
  double distance = 0;  // to the emitter; infinite for a directional light
};

enum class Falloff {
  None,           // constant intensity, as in the classic Phong shading model
  InverseSquare,  // physical point source: intensity / distance^2
};

struct PointLight {
  Vec3 position = Vec3::Zero();
  double intensity = 1.0;
  Falloff falloff = Falloff::InverseSquare;

  // L and the arriving intensity at p. A light at p itself gives a zero sample.
  LightSample at(const Vec3& p) const;
};

struct DirectionalLight {
  Vec3 towards = Vec3::UnitZ();  // direction from the scene to the light (normalised on use)
  double intensity = 1.0;

  LightSample at(const Vec3& p) const;
};

// An area emitter approximated by point lights spread over its surface. One-sided emitters
// radiate like a Lambertian surface: each point's intensity is scaled by cos of the angle between
// the emitter normal and the direction to the receiver (nothing behind the emitter).
struct AreaLight {
  std::vector<PointLight> points;
  Vec3 normal = -Vec3::UnitZ();  // emitting side (one-sided only)
  bool one_sided = true;

  // A rectangle centred at `centre` spanned by the full edge vectors u and v, sampled at the
  // centres of nu x nv cells; total intensity split evenly.
  static AreaLight rectangle(const Vec3& centre, const Vec3& u, const Vec3& v, int nu, int nv,
                             double total_intensity, Falloff falloff = Falloff::InverseSquare,
                             bool one_sided = true);
  // A disc of the given radius facing along `normal`, sampled at equal-area cells of `rings`
  // rings with `sectors` sectors each.
  static AreaLight disc(const Vec3& centre, const Vec3& normal, double radius, int rings,
                        int sectors, double total_intensity,
                        Falloff falloff = Falloff::InverseSquare, bool one_sided = true);

  // One sample per point light (zero scale for points facing away).
  std::vector<LightSample> at(const Vec3& p) const;
};

using Light = std::variant<PointLight, DirectionalLight, AreaLight>;

// Every emitter sample of a light at p (one for point and directional lights).
std::vector<LightSample> illuminate(const Light& light, const Vec3& p);

}  // namespace gonio
