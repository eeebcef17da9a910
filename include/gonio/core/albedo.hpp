// Directional-hemispherical reflectance (albedo) of any Brdf:
//   rho(wi) = integral over the upper hemisphere of f_r(wi, wo) cos(theta_o) d omega_o,
// by deterministic quadrature in a frame around the mirror direction of wi: geometrically graded
// Gauss-Legendre panels in the angle from the mirror direction (so lobes as narrow as ns ~ 1e4
// and beyond are resolved) and Gauss-Legendre in the azimuth around it, restricted exactly to
// the part above the horizon. Used to check energy conservation (rho <= 1).
#pragma once

#include <span>
#include <vector>

#include "gonio/core/brdf.hpp"

namespace gonio {

struct AlbedoOptions {
  int nodes_per_panel = 20;    // Gauss-Legendre nodes in each panel of the angle from the mirror
  int azimuth_nodes = 48;      // Gauss-Legendre nodes in the azimuth around the mirror direction
  double finest_angle = 1e-4;  // first panel edge (radians); panels double outwards from it
};

// rho per channel for the incident direction wi (unit, upper hemisphere; zeros otherwise).
void directional_albedo(const Brdf& brdf, const Vec3& wi, std::span<double> rho,
                        const AlbedoOptions& opts = {});
std::vector<double> directional_albedo(const Brdf& brdf, const Vec3& wi,
                                       const AlbedoOptions& opts = {});

// Gauss-Legendre nodes and weights on [-1, 1].
void gauss_legendre(int n, std::vector<double>& nodes, std::vector<double>& weights);

}  // namespace gonio
