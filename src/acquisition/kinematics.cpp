// Inverse and forward kinematics of the standard 4-axis gonioreflectometer and the reachability
// rules (axis limits, source blocking near retro-reflection, the tau = +/-90 singularity).
#include "gonio/acquisition/kinematics.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

using Mat3 = Eigen::Matrix3d;

// Sample frame at rest: sample x -> lab y, sample y -> lab z, sample normal z -> lab x.
Mat3 rest_orientation() {
  Mat3 m0;
  m0 << 0, 0, 1,  //
      1, 0, 0,    //
      0, 1, 0;
  return m0;
}

Mat3 rot_x(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix();
}
Mat3 rot_y(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix();
}
Mat3 rot_z(double a) {
  return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
}

// Wraps degrees to (-180, 180].
double wrap180(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w <= -180.0) w += 360.0;
  if (w > 180.0) w -= 360.0;
  return w;
}

// The representative angle + 360 k inside [lo, hi] nearest to `near`; the wrapped angle itself
// when no multiple fits (the limit check reports it).
double fit_into_limits(double deg, double lo, double hi, double near) {
  const double eps = 1e-9;
  double best = deg;
  double best_dist = std::numeric_limits<double>::infinity();
  const double k0 = std::floor((lo - deg) / 360.0);
  for (double k = k0; deg + 360.0 * k <= hi + eps; k += 1.0) {
    const double v = deg + 360.0 * k;
    if (v < lo - eps) continue;
    const double dist = std::abs(v - near);
    if (dist < best_dist) {
      best_dist = dist;
      best = v;
    }
  }
  return best;
}

std::string fmt_deg(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// Time-like distance used to choose between equivalent solutions.
double move_proxy(const Rig& rig, const AxisAngles& a, const AxisAngles& b) {
  double t = 0;
  for (int i = 0; i < kAxisCount; ++i) {
    const Axis ax = static_cast<Axis>(i);
    t = std::max(t, std::abs(a[ax] - b[ax]) / rig.axis(ax).max_velocity_deg_s);
  }
  return t;
}

}  // namespace

double AxisAngles::operator[](Axis a) const {
  switch (a) {
    case Axis::Omega:
      return omega;
    case Axis::Tau:
      return tau;
    case Axis::Phi:
      return phi;
    case Axis::Delta:
      return delta;
  }
  return 0;
}

double& AxisAngles::operator[](Axis a) {
  switch (a) {
    case Axis::Omega:
      return omega;
    case Axis::Tau:
      return tau;
    case Axis::Phi:
      return phi;
    case Axis::Delta:
      return delta;
  }
  return omega;
}

AxisAngles inverse_kinematics(const Vec3& wi_in, const Vec3& wo_in, int delta_sign) {
  const double sign = delta_sign < 0 ? -1.0 : 1.0;
  const Vec3 wi = wi_in.normalized();
  const Vec3 wo = wo_in.normalized();
  // Part of wo orthogonal to wi; for retro-reflection (wo = wi) any orthogonal direction will
  // do, the sample frame's y (or x) made orthogonal to wi keeps the result deterministic.
  Vec3 u = wo - wi.dot(wo) * wi;
  if (u.norm() < 1e-12) {
    Vec3 t = std::abs(wi.y()) < 0.9 ? Vec3::UnitY() : Vec3::UnitX();
    u = t - wi.dot(t) * wi;
  }
  u.normalize();
  Mat3 e;
  e.col(0) = wi;
  e.col(1) = u;
  e.col(2) = wi.cross(u);
  const Vec3 s = Vec3::UnitX();
  const Vec3 side(0, sign, 0);
  Mat3 f;
  f.col(0) = s;
  f.col(1) = side;
  f.col(2) = s.cross(side);
  const Mat3 r = f * e.transpose();
  const Mat3 q = r * rest_orientation().transpose();

  AxisAngles a;
  // Separation of the two directions, robust at both small and large angles.
  a.delta = sign * rad_to_deg(std::atan2(wi.cross(wo).norm(), wi.dot(wo)));
  a.tau = rad_to_deg(std::atan2(-q(2, 0), std::hypot(q(0, 0), q(1, 0))));
  a.omega = rad_to_deg(std::atan2(q(1, 0), q(0, 0)));
  a.phi = rad_to_deg(std::atan2(q(2, 1), q(2, 2)));
  return a;
}

DirectionPair forward_kinematics(const AxisAngles& a) {
  const Mat3 r = rot_z(deg_to_rad(a.omega)) * rot_y(deg_to_rad(a.tau)) * rot_x(deg_to_rad(a.phi)) *
                 rest_orientation();
  const Vec3 s = Vec3::UnitX();
  const double d = deg_to_rad(a.delta);
  const Vec3 det(std::cos(d), std::sin(d), 0.0);
  // R maps sample to lab; its transpose brings the lab directions into the sample frame.
  const Vec3 wi = r.transpose() * s;
  const Vec3 wo = r.transpose() * det;
  return DirectionPair::from_vectors(wi, wo);
}

Reachability check_reachable(const Rig& rig, const AxisAngles& a) {
  // Targets on a boundary (a detector exactly min_detector_separation_deg from the source, as a
  // grid in steps of that size has many of) are reachable: within a millionth of a degree, far
  // below one encoder count, so that the same target solved again from a plan file's rounded
  // degrees, or from angles recomputed in another order, does not change sides.
  const double eps = kReachTolerance;
  for (int i = 0; i < kAxisCount; ++i) {
    const Axis ax = static_cast<Axis>(i);
    const AxisConfig& cfg = rig.axis(ax);
    const double v = a[ax];
    if (!std::isfinite(v)) return {false, to_string(ax) + " angle is not finite"};
    if (v < cfg.min_deg - eps || v > cfg.max_deg + eps)
      return {false, to_string(ax) + " " + fmt_deg(v) + " deg outside its limits [" +
                         fmt_deg(cfg.min_deg) + ", " + fmt_deg(cfg.max_deg) + "]"};
  }
  const double sep = rig.source.min_detector_separation_deg;
  if (std::abs(wrap180(a.delta)) < sep - eps)
    return {false, "detector within " + fmt_deg(sep) +
                       " deg of the source (retro-reflection blocked by the source)"};
  const double margin = rig.tau_singularity_margin_deg;
  if (std::abs(std::cos(deg_to_rad(a.tau))) < std::sin(deg_to_rad(std::max(margin - eps, 1e-6))))
    return {false, "tau within " + fmt_deg(margin) + " deg of the +/-90 deg singularity"};
  return {};
}

std::vector<AxisAngles> candidate_solutions(const Rig& rig, const DirectionPair& d) {
  std::vector<AxisAngles> out;
  const Vec3 wi = d.wi(), wo = d.wo();
  for (int sign : {1, -1}) {
    const AxisAngles base = inverse_kinematics(wi, wo, sign);
    // The same orientation on the other Euler branch: (omega + 180, 180 - tau, phi + 180).
    AxisAngles alt = base;
    alt.omega = wrap180(base.omega + 180.0);
    alt.tau = wrap180(180.0 - base.tau);
    alt.phi = wrap180(base.phi + 180.0);
    for (AxisAngles c : {base, alt}) {
      if (rig.isotropic_only) {
        const AxisConfig& p = rig.axis(Axis::Phi);
        c.phi = std::clamp(0.0, p.min_deg, p.max_deg);
      }
      for (int i = 0; i < kAxisCount; ++i) {
        const Axis ax = static_cast<Axis>(i);
        if (ax == Axis::Phi && rig.isotropic_only) continue;
        const AxisConfig& cfg = rig.axis(ax);
        c[ax] = fit_into_limits(c[ax], cfg.min_deg, cfg.max_deg, 0.0);
      }
      out.push_back(c);
    }
  }
  return out;
}

Solution solve(const Rig& rig, const DirectionPair& d) {
  if (!(d.theta_i >= 0 && d.theta_i <= kPi / 2 + 1e-12 && d.theta_o >= 0 &&
        d.theta_o <= kPi / 2 + 1e-12))
    return {std::nullopt, "direction below the horizon"};
  std::string first_reason;
  for (const AxisAngles& c : candidate_solutions(rig, d)) {
    const Reachability r = check_reachable(rig, c);
    if (r.reachable) return {c, ""};
    if (first_reason.empty()) first_reason = r.reason;
  }
  return {std::nullopt, first_reason};
}

Solution solve_near(const Rig& rig, const DirectionPair& d, const AxisAngles& from) {
  if (!(d.theta_i >= 0 && d.theta_i <= kPi / 2 + 1e-12 && d.theta_o >= 0 &&
        d.theta_o <= kPi / 2 + 1e-12))
    return {std::nullopt, "direction below the horizon"};
  std::optional<AxisAngles> best;
  double best_t = std::numeric_limits<double>::infinity();
  std::string first_reason;
  for (AxisAngles c : candidate_solutions(rig, d)) {
    for (int i = 0; i < kAxisCount; ++i) {
      const Axis ax = static_cast<Axis>(i);
      if (ax == Axis::Phi && rig.isotropic_only) continue;
      const AxisConfig& cfg = rig.axis(ax);
      c[ax] = fit_into_limits(c[ax], cfg.min_deg, cfg.max_deg, from[ax]);
    }
    const Reachability r = check_reachable(rig, c);
    if (!r.reachable) {
      if (first_reason.empty()) first_reason = r.reason;
      continue;
    }
    const double t = move_proxy(rig, from, c);
    if (t < best_t) {
      best_t = t;
      best = c;
    }
  }
  if (best) return {best, ""};
  return {std::nullopt, first_reason};
}

}  // namespace gonio::acquisition
