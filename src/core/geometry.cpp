// Directions, frames, Rusinkiewicz coordinates and the MERL cell mapping.
#include "gonio/core/geometry.hpp"

#include <algorithm>
#include <cmath>

namespace gonio {

namespace {

// Rotation of v about +z by angle a.
Vec3 rotate_z(const Vec3& v, double a) {
  const double c = std::cos(a), s = std::sin(a);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()};
}

// Rotation of v about +y (the bitangent) by angle a.
Vec3 rotate_y(const Vec3& v, double a) {
  const double c = std::cos(a), s = std::sin(a);
  return {c * v.x() + s * v.z(), v.y(), -s * v.x() + c * v.z()};
}

// Polar angle from +z, accurate near the pole (unlike acos).
double polar_angle(const Vec3& v) { return std::atan2(std::hypot(v.x(), v.y()), v.z()); }

}  // namespace

double wrap_phi(double phi) {
  constexpr double two_pi = 2.0 * kPi;
  double r = std::fmod(phi, two_pi);
  if (r < 0) r += two_pi;
  if (r >= two_pi) r = 0;  // fmod of a tiny negative can round up to 2 pi
  return r;
}

Vec3 spherical_to_cartesian(double theta, double phi) {
  const double st = std::sin(theta);
  return {st * std::cos(phi), st * std::sin(phi), std::cos(theta)};
}

Spherical cartesian_to_spherical(const Vec3& v) {
  Spherical s;
  s.theta = polar_angle(v);
  s.phi = (v.x() == 0 && v.y() == 0) ? 0.0 : wrap_phi(std::atan2(v.y(), v.x()));
  return s;
}

Vec3 mirror(const Vec3& l, const Vec3& n) { return 2.0 * n.dot(l) * n - l; }

DirectionPair DirectionPair::from_vectors(const Vec3& wi, const Vec3& wo) {
  const Spherical i = cartesian_to_spherical(wi);
  const Spherical o = cartesian_to_spherical(wo);
  return {i.theta, i.phi, o.theta, o.phi};
}

HalfDiff to_half_diff(const Vec3& wi, const Vec3& wo) {
  const Vec3 h = (wi + wo).normalized();
  HalfDiff hd;
  hd.theta_h = polar_angle(h);
  hd.phi_h = std::atan2(h.y(), h.x());
  const Vec3 d = rotate_y(rotate_z(wi, -hd.phi_h), -hd.theta_h);
  hd.theta_d = polar_angle(d);
  hd.phi_d = std::atan2(d.y(), d.x());
  return hd;
}

void from_half_diff(const HalfDiff& hd, Vec3& wi, Vec3& wo) {
  const Vec3 d = spherical_to_cartesian(hd.theta_d, hd.phi_d);
  wi = rotate_z(rotate_y(d, hd.theta_h), hd.phi_h);
  const Vec3 h = spherical_to_cartesian(hd.theta_h, hd.phi_h);
  wo = 2.0 * wi.dot(h) * h - wi;
}

IsotropicAngles isotropic_reduce(const DirectionPair& d) {
  return {d.theta_i, d.theta_o, wrap_phi(d.phi_o - d.phi_i)};
}

namespace merl {

int theta_h_index(double theta_h) {
  if (!(theta_h > 0.0)) return 0;
  const double t = std::sqrt(theta_h / (kPi / 2.0)) * kThetaH;
  return std::clamp(static_cast<int>(t), 0, kThetaH - 1);
}

int theta_d_index(double theta_d) {
  if (!(theta_d > 0.0)) return 0;
  const double t = theta_d / (kPi / 2.0) * kThetaD;
  return std::clamp(static_cast<int>(t), 0, kThetaD - 1);
}

int phi_d_index(double phi_d) {
  if (phi_d < 0.0) phi_d += kPi;
  if (!(phi_d > 0.0)) return 0;
  const double t = phi_d / kPi * kPhiD;
  return std::clamp(static_cast<int>(t), 0, kPhiD - 1);
}

int cell_index(double theta_h, double theta_d, double phi_d) {
  return phi_d_index(phi_d) + kPhiD * (theta_d_index(theta_d) + kThetaD * theta_h_index(theta_h));
}

int cell_index(const Vec3& wi, const Vec3& wo) {
  const HalfDiff hd = to_half_diff(wi, wo);
  return cell_index(hd.theta_h, hd.theta_d, hd.phi_d);
}

double theta_h_centre(int i) {
  const double u = i + 0.5;
  return (u * u / kThetaH) * (kPi / 2.0) / kThetaH;
}
double theta_d_centre(int i) { return (i + 0.5) * (kPi / 2.0) / kThetaD; }
double phi_d_centre(int i) { return (i + 0.5) * kPi / kPhiD; }

CellCentre cell_centre(int index) {
  const int p = index % kPhiD;
  const int d = (index / kPhiD) % kThetaD;
  const int h = index / (kPhiD * kThetaD);
  return {theta_h_centre(h), theta_d_centre(d), phi_d_centre(p)};
}

}  // namespace merl
}  // namespace gonio
