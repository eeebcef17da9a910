// Geometry: spherical round trips, the mirror direction, Rusinkiewicz coordinates, MERL cells.
#include <gtest/gtest.h>

#include <random>

#include "gonio/core/geometry.hpp"

namespace gonio {
namespace {

Vec3 random_upper(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double z = u(rng), phi = 2 * kPi * u(rng);
  const double r = std::sqrt(1 - z * z);
  return {r * std::cos(phi), r * std::sin(phi), z};
}

TEST(Geometry, SphericalRoundTrip) {
  std::mt19937_64 rng(1);
  double worst = 0;
  for (int k = 0; k < 100000; ++k) {
    const Vec3 v = random_upper(rng);
    const Spherical s = cartesian_to_spherical(v);
    worst = std::max(worst, (spherical_to_cartesian(s.theta, s.phi) - v).norm());
    EXPECT_GE(s.phi, 0.0);
    EXPECT_LT(s.phi, 2 * kPi);
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(Geometry, HalfDiffRoundTrip) {
  std::mt19937_64 rng(2);
  double worst = 0;
  for (int k = 0; k < 100000; ++k) {
    const Vec3 wi = random_upper(rng), wo = random_upper(rng);
    Vec3 wi2, wo2;
    from_half_diff(to_half_diff(wi, wo), wi2, wo2);
    worst = std::max({worst, (wi2 - wi).norm(), (wo2 - wo).norm()});
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(Geometry, HalfDiffHandCases) {
  // Specular configuration at 30 degrees: h is the normal, d is wi itself.
  const Vec3 wi = spherical_to_cartesian(deg_to_rad(30), 0);
  const Vec3 wo = spherical_to_cartesian(deg_to_rad(30), kPi);
  const HalfDiff hd = to_half_diff(wi, wo);
  EXPECT_NEAR(hd.theta_h, 0, 1e-15);
  EXPECT_NEAR(hd.theta_d, deg_to_rad(30), 1e-15);
  // phi_h is arbitrary on the pole; d is wi turned by -phi_h, so phi_h + phi_d = phi_i.
  EXPECT_NEAR(wrap_phi(hd.phi_d + hd.phi_h + 1e-9), 1e-9, 1e-12);
  // Retro-reflection: wi == wo, so h = wi and theta_d = 0.
  const Vec3 r = spherical_to_cartesian(deg_to_rad(40), deg_to_rad(70));
  const HalfDiff rr = to_half_diff(r, r);
  EXPECT_NEAR(rr.theta_h, deg_to_rad(40), 1e-15);
  EXPECT_NEAR(rr.phi_h, deg_to_rad(70), 1e-15);
  EXPECT_NEAR(rr.theta_d, 0, 1e-7);
}

TEST(Geometry, ReciprocityShiftsPhiDByPi) {
  std::mt19937_64 rng(3);
  for (int k = 0; k < 1000; ++k) {
    const Vec3 wi = random_upper(rng), wo = random_upper(rng);
    const HalfDiff a = to_half_diff(wi, wo), b = to_half_diff(wo, wi);
    EXPECT_NEAR(a.theta_h, b.theta_h, 1e-12);
    EXPECT_NEAR(a.theta_d, b.theta_d, 1e-12);
    EXPECT_NEAR(wrap_phi(a.phi_d + kPi), wrap_phi(b.phi_d), 1e-9);
  }
}

TEST(Geometry, MirrorDirection) {
  const Vec3 l = spherical_to_cartesian(deg_to_rad(25), deg_to_rad(10));
  const Vec3 r = mirror(l);
  const Spherical s = cartesian_to_spherical(r);
  EXPECT_NEAR(s.theta, deg_to_rad(25), 1e-14);
  EXPECT_NEAR(s.phi, deg_to_rad(190), 1e-14);
}

TEST(Geometry, MerlCellsByHand) {
  // theta_h index is sqrt-spaced: theta_h = 0.5 deg -> sqrt(0.5/90) * 90 = 6.708 -> 6.
  EXPECT_EQ(merl::theta_h_index(deg_to_rad(0.5)), 6);
  EXPECT_EQ(merl::theta_h_index(0.0), 0);
  EXPECT_EQ(merl::theta_h_index(deg_to_rad(90)), 89);
  EXPECT_EQ(merl::theta_d_index(deg_to_rad(45.5)), 45);
  EXPECT_EQ(merl::phi_d_index(deg_to_rad(-90.5)), 89);  // -90.5 + 180 = 89.5 degrees
  EXPECT_EQ(merl::phi_d_index(deg_to_rad(179.999)), 179);
  // index = phi_d + 180 * (theta_d + 90 * theta_h)
  EXPECT_EQ(merl::cell_index(deg_to_rad(0.5), deg_to_rad(45.5), deg_to_rad(10.5)),
            10 + 180 * (45 + 90 * 6));
  for (int idx : {0, 1, 179, 180, 1457999, 123456, 777777}) {
    const merl::CellCentre c = merl::cell_centre(idx);
    EXPECT_EQ(merl::cell_index(c.theta_h, c.theta_d, c.phi_d), idx);
  }
}

}  // namespace
}  // namespace gonio
