// Kinematics of the 4-axis rig: the hand case, in-plane geometries, inverse-then-forward round
// trips over random geometries, and the reachability rules.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "gonio/acquisition/kinematics.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

double angle_deg(const Vec3& a, const Vec3& b) {
  return rad_to_deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

DirectionPair deg_pair(double ti, double pi_, double to, double po) {
  return {deg_to_rad(ti), deg_to_rad(pi_), deg_to_rad(to), deg_to_rad(po)};
}

TEST(Kinematics, HandCaseFromHardwareSpec) {
  // (theta_i, phi_i, theta_o, phi_o) = (30, 0, 30, 180): the specular geometry at 30 degrees.
  const DirectionPair d = deg_pair(30, 0, 30, 180);
  const AxisAngles a = inverse_kinematics(d.wi(), d.wo(), 1);
  EXPECT_NEAR(a.omega, 30.0, 1e-12);
  EXPECT_NEAR(a.tau, 0.0, 1e-12);
  EXPECT_NEAR(a.delta, 60.0, 1e-12);
  // Sample x must point away from the source side: phi = 180 (either sign of the wrap).
  EXPECT_NEAR(std::abs(a.phi), 180.0, 1e-12);
  const AxisAngles b = inverse_kinematics(d.wi(), d.wo(), -1);
  EXPECT_NEAR(b.delta, -60.0, 1e-12);
  EXPECT_NEAR(b.tau, 0.0, 1e-12);
}

TEST(Kinematics, ForwardByHand) {
  // omega 30, everything else 0: the normal sits at 30 degrees from the source towards +y.
  // In the sample frame the source is then at theta 30 towards -x (lab -y maps to sample -x).
  AxisAngles a;
  a.omega = 30;
  a.delta = 60;
  const DirectionPair d = forward_kinematics(a);
  EXPECT_NEAR(rad_to_deg(d.theta_i), 30.0, 1e-12);
  EXPECT_NEAR(rad_to_deg(d.phi_i), 180.0, 1e-12);
  EXPECT_NEAR(rad_to_deg(d.theta_o), 30.0, 1e-12);
  EXPECT_NEAR(std::sin(d.phi_o), 0.0, 1e-12);
  EXPECT_NEAR(std::cos(d.phi_o), 1.0, 1e-12);
  // Tilt only: tau 20 tips the normal down (Ry(20) takes +x towards -z), the source
  // is 20 degrees off the normal.
  AxisAngles t;
  t.tau = 20;
  t.delta = 90;
  const DirectionPair dt = forward_kinematics(t);
  EXPECT_NEAR(rad_to_deg(dt.theta_i), 20.0, 1e-12);
  EXPECT_NEAR(rad_to_deg(dt.theta_o), 90.0, 1e-12);
}

TEST(Kinematics, InPlaneGivesZeroTau) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> th(0.0, 89.0), ph(0.0, 360.0);
  for (int k = 0; k < 500; ++k) {
    const double pi_ = ph(rng);
    for (double po : {pi_ + 180.0, pi_}) {
      const DirectionPair d = deg_pair(th(rng), pi_, th(rng), po);
      for (int sign : {1, -1}) {
        const AxisAngles a = inverse_kinematics(d.wi(), d.wo(), sign);
        EXPECT_NEAR(a.tau, 0.0, 1e-9) << "theta_i " << d.theta_i << " theta_o " << d.theta_o;
      }
    }
  }
}

TEST(Kinematics, InverseThenForwardRoundTrip) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0;
  for (int k = 0; k < 20000; ++k) {
    // Uniform over the hemisphere (cos theta uniform), avoiding the exactly degenerate wi = wo.
    const double ti = std::acos(u(rng)), to = std::acos(u(rng));
    const double pi_ = 2 * kPi * u(rng), po = 2 * kPi * u(rng);
    const DirectionPair d{ti, pi_, to, po};
    for (int sign : {1, -1}) {
      const AxisAngles a = inverse_kinematics(d.wi(), d.wo(), sign);
      const DirectionPair back = forward_kinematics(a);
      worst = std::max({worst, angle_deg(back.wi(), d.wi()), angle_deg(back.wo(), d.wo())});
      EXPECT_EQ(std::signbit(a.delta), sign < 0);
    }
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Kinematics, EveryCandidateSolutionReproducesTheGeometry) {
  const Rig rig = default_sim_rig();
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> th(0.0, deg_to_rad(85.0)), ph(0.0, 2 * kPi);
  for (int k = 0; k < 2000; ++k) {
    const DirectionPair d{th(rng), ph(rng), th(rng), ph(rng)};
    const auto cands = candidate_solutions(rig, d);
    ASSERT_EQ(cands.size(), 4u);
    for (const AxisAngles& c : cands) {
      const DirectionPair back = forward_kinematics(c);
      EXPECT_LT(angle_deg(back.wi(), d.wi()), 1e-9);
      EXPECT_LT(angle_deg(back.wo(), d.wo()), 1e-9);
    }
  }
}

TEST(Kinematics, SolveRespectsLimitsAndRoundTrips) {
  const Rig rig = default_sim_rig();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> th(0.0, deg_to_rad(80.0)), ph(0.0, 2 * kPi);
  int solved = 0;
  for (int k = 0; k < 2000; ++k) {
    const DirectionPair d{th(rng), ph(rng), th(rng), ph(rng)};
    const Solution s = solve(rig, d);
    if (!s.angles) {
      EXPECT_FALSE(s.reason.empty());
      continue;
    }
    ++solved;
    EXPECT_TRUE(check_reachable(rig, *s.angles).reachable);
    const DirectionPair back = forward_kinematics(*s.angles);
    EXPECT_LT(angle_deg(back.wi(), d.wi()), 1e-9);
    EXPECT_LT(angle_deg(back.wo(), d.wo()), 1e-9);
  }
  EXPECT_GT(solved, 1900);
}

TEST(Kinematics, RetroReflectionIsBlockedBySource) {
  const Rig rig = default_sim_rig();
  const DirectionPair retro = deg_pair(40, 10, 40, 10);
  const Solution s = solve(rig, retro);
  EXPECT_FALSE(s.angles);
  EXPECT_NE(s.reason.find("source"), std::string::npos) << s.reason;
  // 3 degrees apart is still blocked (separation 5), 8 degrees apart is fine.
  EXPECT_FALSE(solve(rig, deg_pair(40, 0, 37, 0)).angles);
  EXPECT_TRUE(solve(rig, deg_pair(40, 0, 32, 0)).angles);
}

TEST(Kinematics, AxisLimitsAndSingularity) {
  Rig rig = default_sim_rig();
  AxisAngles a;
  a.delta = 60;
  EXPECT_TRUE(check_reachable(rig, a).reachable);
  a.tau = 89.5;
  Reachability r = check_reachable(rig, a);
  EXPECT_FALSE(r.reachable);
  EXPECT_NE(r.reason.find("singular"), std::string::npos) << r.reason;
  a.tau = 0;
  a.delta = 178;
  r = check_reachable(rig, a);
  EXPECT_FALSE(r.reachable);
  EXPECT_NE(r.reason.find("delta"), std::string::npos) << r.reason;
  // A narrow omega range: a geometry that needs omega = 30 fails on the primary branch and on the
  // other branch (omega -150), so the reason names the omega limits.
  rig.axes[0].min_deg = -10;
  rig.axes[0].max_deg = 10;
  const Solution s = solve(rig, deg_pair(30, 0, 30, 180));
  EXPECT_FALSE(s.angles);
  EXPECT_NE(s.reason.find("omega"), std::string::npos) << s.reason;
  // With the detector on the other side omega becomes -30: still out of range.
  // A geometry at omega ~5 is reachable.
  EXPECT_TRUE(solve(rig, deg_pair(5, 0, 30, 180)).angles);
}

TEST(Kinematics, SolveNearPicksTheClosestEquivalent) {
  const Rig rig = default_sim_rig();
  const DirectionPair d = deg_pair(30, 0, 30, 180);
  AxisAngles from;
  from.omega = -30;
  from.delta = -60;
  const Solution s = solve_near(rig, d, from);
  ASSERT_TRUE(s.angles);
  EXPECT_NEAR(s.angles->delta, -60.0, 1e-9);
  EXPECT_NEAR(s.angles->omega, -30.0, 1e-9);
}

TEST(Kinematics, IsotropicRigHoldsPhi) {
  Rig rig = default_sim_rig();
  rig.isotropic_only = true;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> th(0.0, deg_to_rad(80.0)), ph(0.0, 2 * kPi);
  for (int k = 0; k < 500; ++k) {
    const DirectionPair d{th(rng), ph(rng), th(rng), ph(rng)};
    const Solution s = solve(rig, d);
    if (!s.angles) continue;
    EXPECT_EQ(s.angles->phi, 0.0);
    // Same isotropic geometry: the measured pair is the request rotated about the normal.
    const IsotropicAngles want = isotropic_reduce(d);
    const IsotropicAngles got = isotropic_reduce(forward_kinematics(*s.angles));
    EXPECT_NEAR(got.theta_i, want.theta_i, 1e-9);
    EXPECT_NEAR(got.theta_o, want.theta_o, 1e-9);
    EXPECT_NEAR(std::cos(got.dphi), std::cos(want.dphi), 1e-9);
  }
}

}  // namespace
}  // namespace gonio
