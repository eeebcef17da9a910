// Inverse and forward kinematics of the standard 4-axis rig (docs/kinematics.md): lab frame z up,
// source along +x, detector at (cos delta, sin delta, 0); sample orientation
// R = Rz(omega) Ry(tau) Rx(phi) M0. Angles in degrees at this interface.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "gonio/acquisition/rig.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio::acquisition {

struct AxisAngles {
  double omega = 0, tau = 0, phi = 0, delta = 0;  // degrees
  double operator[](Axis a) const;
  double& operator[](Axis a);
};

// Axis angles that put the light at wi and the detector at wo (sample frame, unit vectors in the
// upper hemisphere). `delta_sign` picks the detector on the +y (1) or -y (-1) side of the source.
AxisAngles inverse_kinematics(const Vec3& wi, const Vec3& wo, int delta_sign = 1);

// The sample-frame directions of light and detector for axis angles (e.g. read back from the
// encoders after a move).
DirectionPair forward_kinematics(const AxisAngles& a);

struct Reachability {
  bool reachable = true;
  std::string reason;  // empty when reachable: "delta within 5 deg of the source", "tau limit"...
};

// Whether the rig can reach these angles: axis limits, the detector arm blocking the source near
// retro-reflection, the tau = +/-90 degree singularity. A boundary itself is reachable, within
// kReachTolerance degrees (a tenth of a K10CR1 encoder count), so that rounding never moves a
// target on a boundary to the other side.
constexpr double kReachTolerance = 1e-6;
Reachability check_reachable(const Rig& rig, const AxisAngles& a);

// The best reachable solution for a geometry (trying both delta signs), or the reason it fails.
struct Solution {
  std::optional<AxisAngles> angles;
  std::string reason;
};
Solution solve(const Rig& rig, const DirectionPair& d);
// As solve(), but among the reachable solutions picks the one the axes reach soonest from `from`
// (largest per-axis distance over that axis's velocity).
Solution solve_near(const Rig& rig, const DirectionPair& d, const AxisAngles& from);

// Every distinct axis-angle solution for a geometry (both delta signs, both Euler branches,
// angles wrapped into the axis limits where possible), reachable or not. On a rig with
// isotropic_only set, phi is held at its fixed position (0, or the limit nearest to it).
std::vector<AxisAngles> candidate_solutions(const Rig& rig, const DirectionPair& d);

}  // namespace gonio::acquisition
