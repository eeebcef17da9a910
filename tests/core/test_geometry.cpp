// Geometry: spherical round trips, the mirror direction, Rusinkiewicz coordinates, MERL cells.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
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

TEST(Geometry, WrapPhiAndFromVectors) {
  EXPECT_EQ(wrap_phi(0.0), 0.0);
  EXPECT_NEAR(wrap_phi(-kPi / 2), 1.5 * kPi, 1e-15);
  EXPECT_NEAR(wrap_phi(5 * kPi), kPi, 1e-14);
  EXPECT_LT(wrap_phi(-1e-300), 2 * kPi);
  const DirectionPair d{0.3, 1.2, 0.9, 4.0};
  const DirectionPair e = DirectionPair::from_vectors(d.wi(), d.wo());
  EXPECT_NEAR(e.theta_i, 0.3, 1e-14);
  EXPECT_NEAR(e.phi_i, 1.2, 1e-14);
  EXPECT_NEAR(e.theta_o, 0.9, 1e-14);
  EXPECT_NEAR(e.phi_o, 4.0, 1e-14);
  const DirectionPair r = d.reciprocal();
  EXPECT_EQ(r.theta_i, d.theta_o);
  EXPECT_EQ(r.phi_o, d.phi_i);
}

TEST(Geometry, IsotropicReduction) {
  // phi_o - phi_i wrapped to [0, 2 pi): 30 - 300 = -270 -> 90 degrees.
  const IsotropicAngles a = isotropic_reduce({0.2, deg_to_rad(300), 0.7, deg_to_rad(30)});
  EXPECT_EQ(a.theta_i, 0.2);
  EXPECT_EQ(a.theta_o, 0.7);
  EXPECT_NEAR(a.dphi, deg_to_rad(90), 1e-14);
  // Rotating both directions about the normal leaves the half/difference angles (theta_h,
  // theta_d, phi_d) unchanged: the isotropic reduction in Rusinkiewicz form.
  std::mt19937_64 rng(4);
  for (int k = 0; k < 1000; ++k) {
    const Vec3 wi = random_upper(rng), wo = random_upper(rng);
    const double turn = 6.0 * (k + 0.5) / 1000;
    const Eigen::Matrix3d rz = Eigen::AngleAxisd(turn, Vec3::UnitZ()).toRotationMatrix();
    const HalfDiff a0 = to_half_diff(wi, wo), a1 = to_half_diff(rz * wi, rz * wo);
    EXPECT_NEAR(a0.theta_h, a1.theta_h, 1e-12);
    EXPECT_NEAR(a0.theta_d, a1.theta_d, 1e-12);
    EXPECT_NEAR(std::cos(a0.phi_d), std::cos(a1.phi_d), 1e-9);
    EXPECT_NEAR(std::sin(a0.phi_d), std::sin(a1.phi_d), 1e-9);
    EXPECT_NEAR(wrap_phi(a1.phi_h - a0.phi_h + 1e-7), wrap_phi(turn + 1e-7), 1e-9);
  }
}

TEST(Geometry, MerlCellOfADirectionPairAndReciprocity) {
  // wi at 40 deg, wo at 20 deg, both at phi = 0 (same side): h lies in the x-z plane at 30 deg,
  // d is wi seen from h: theta_d = 10 deg, phi_d = 0.
  const Vec3 wi = spherical_to_cartesian(deg_to_rad(40), 0);
  const Vec3 wo = spherical_to_cartesian(deg_to_rad(20), 0);
  const HalfDiff hd = to_half_diff(wi, wo);
  EXPECT_NEAR(hd.theta_h, deg_to_rad(30), 1e-14);
  EXPECT_NEAR(hd.theta_d, deg_to_rad(10), 1e-14);
  EXPECT_NEAR(hd.phi_d, 0.0, 1e-14);
  // theta_h index: floor(sqrt(30 / 90) * 90) = floor(51.96) = 51; theta_d index 10; phi_d 0.
  EXPECT_EQ(merl::cell_index(wi, wo), 0 + 180 * (10 + 90 * 51));
  // Swapping light and viewer moves phi_d by 180 degrees, which folds into the same cell.
  std::mt19937_64 rng(6);
  int same = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 a = random_upper(rng), b = random_upper(rng);
    same += merl::cell_index(a, b) == merl::cell_index(b, a);
  }
  EXPECT_GE(same, 1990);  // all but rare samples on a cell boundary
}

}  // namespace
}  // namespace gonio
