// Directions, the local surface frame and the Rusinkiewicz half/difference parameterisation.
// Conventions (docs/conventions.md): N = +z, tangent +x, bitangent +y; theta from the normal,
// phi from +x towards +y. wi points to the light, wo to the viewer. Angles are radians in code.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <numbers>

namespace gonio {

using Vec3 = Eigen::Vector3d;

inline constexpr double kPi = std::numbers::pi;
inline constexpr double deg_to_rad(double deg) {
  return deg * (kPi / 180.0);
}
inline constexpr double rad_to_deg(double rad) {
  return rad * (180.0 / kPi);
}

// Wraps an azimuth to [0, 2 pi).
double wrap_phi(double phi);

// Unit vector for (theta, phi) in radians.
Vec3 spherical_to_cartesian(double theta, double phi);

struct Spherical {
  double theta = 0;  // [0, pi]
  double phi = 0;    // [0, 2 pi)
};
// Spherical angles of a (not necessarily unit) non-zero vector; phi = 0 on the pole.
Spherical cartesian_to_spherical(const Vec3& v);

// Mirror direction R = 2 (N.L) N - L.
Vec3 mirror(const Vec3& l, const Vec3& n = Vec3::UnitZ());

// A 4D sample's geometry in radians.
struct DirectionPair {
  double theta_i = 0, phi_i = 0, theta_o = 0, phi_o = 0;

  Vec3 wi() const { return spherical_to_cartesian(theta_i, phi_i); }
  Vec3 wo() const { return spherical_to_cartesian(theta_o, phi_o); }
  static DirectionPair from_vectors(const Vec3& wi, const Vec3& wo);
  // Swap the roles of light and viewer (reciprocity).
  DirectionPair reciprocal() const { return {theta_o, phi_o, theta_i, phi_i}; }
};

// Rusinkiewicz coordinates, radians.
struct HalfDiff {
  double theta_h = 0, phi_h = 0, theta_d = 0, phi_d = 0;
};

HalfDiff to_half_diff(const Vec3& wi, const Vec3& wo);
// Inverse of to_half_diff: writes unit wi and wo.
void from_half_diff(const HalfDiff& hd, Vec3& wi, Vec3& wo);

// Isotropic reduction: the three angles an isotropic BRDF depends on,
// (theta_i, theta_o, dphi = phi_o - phi_i wrapped to [0, 2 pi)).
struct IsotropicAngles {
  double theta_i = 0, theta_o = 0, dphi = 0;
};
IsotropicAngles isotropic_reduce(const DirectionPair& d);

// MERL table layout (formats.md): 90 theta_h x 90 theta_d x 180 phi_d cells.
namespace merl {
inline constexpr int kThetaH = 90;
inline constexpr int kThetaD = 90;
inline constexpr int kPhiD = 180;
inline constexpr int kCells = kThetaH * kThetaD * kPhiD;  // 1,458,000

int theta_h_index(double theta_h);
int theta_d_index(double theta_d);
int phi_d_index(double phi_d);  // applies reciprocity for phi_d < 0
// Index of the cell holding (theta_h, theta_d, phi_d) in radians.
int cell_index(double theta_h, double theta_d, double phi_d);
// Cell index for a direction pair.
int cell_index(const Vec3& wi, const Vec3& wo);

struct CellCentre {
  double theta_h, theta_d, phi_d;
};
// Angles of the centre of cell `index` (phi_h taken as 0).
CellCentre cell_centre(int index);
double theta_h_centre(int i);
double theta_d_centre(int i);
double phi_d_centre(int i);
}  // namespace merl

}  // namespace gonio
