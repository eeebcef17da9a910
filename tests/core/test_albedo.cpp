// Albedo by quadrature against closed forms, energy conservation of normalized Phong, the GGX
// model's building blocks, and the lights.
#include <gtest/gtest.h>

#include "gonio/core/albedo.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/lights.hpp"
#include "gonio/core/phong.hpp"

namespace gonio {
namespace {

PhongBrdf phong(PhongVariant v, double ka, double kd, double ks, double ns) {
  PhongModel m(v, 1, true);
  m.ka = {ka};
  m.kd = {kd};
  m.ks = {ks};
  m.ns = {ns};
  return PhongBrdf(m, {{"Y", std::nullopt}});
}

double albedo(const Brdf& b, double theta_i_deg, double phi_i_deg = 0) {
  return directional_albedo(
      b, spherical_to_cartesian(deg_to_rad(theta_i_deg), deg_to_rad(phi_i_deg)))[0];
}

TEST(Albedo, GaussLegendreIntegratesPolynomialsExactly) {
  std::vector<double> x, w;
  gauss_legendre(10, x, w);
  double s0 = 0, s18 = 0;
  for (int i = 0; i < 10; ++i) {
    s0 += w[i];
    s18 += w[i] * std::pow(x[i], 18);
  }
  EXPECT_NEAR(s0, 2.0, 1e-14);
  EXPECT_NEAR(s18, 2.0 / 19.0, 1e-14);
}

TEST(Albedo, LambertianEqualsKd) {
  const PhongBrdf b = phong(PhongVariant::Normalized, 0, 0.7, 0, 1);
  for (double t : {0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 89.0})
    EXPECT_NEAR(albedo(b, t, 17), 0.7, 1e-7) << t;
}

TEST(Albedo, NormalizedLobeClosedForms) {
  // At normal incidence the whole lobe is above the horizon:
  //   (n+2)/(2 pi) * 2 pi * int_0^{pi/2} cos^(n+1) a sin a da = 1 for every n.
  for (double n : {1.0, 2.0, 10.0, 100.0, 1000.0, 10000.0, 100000.0}) {
    const PhongBrdf b = phong(PhongVariant::Normalized, 0, 0, 1, n);
    EXPECT_NEAR(albedo(b, 0), 1.0, 1e-9) << n;
  }
  // A narrow lobe far from the horizon loses nothing to it, and cos(theta_o) averages to
  // cos(theta_r) = cos(theta_i) over the symmetric lobe: rho = cos(theta_i).
  for (double n : {3000.0, 10000.0})
    for (double t : {20.0, 45.0, 60.0}) {
      const PhongBrdf b = phong(PhongVariant::Normalized, 0, 0, 1, n);
      EXPECT_NEAR(albedo(b, t, 33), std::cos(deg_to_rad(t)), 1e-9) << n << " " << t;
    }
}

TEST(Albedo, NormalizedPhongNeverReflectsMoreThanItReceives) {
  for (double n : {1.0, 2.0, 5.0, 50.0, 500.0, 8000.0})
    for (double kd : {0.0, 0.3, 1.0}) {
      const PhongBrdf b = phong(PhongVariant::Normalized, 0, kd, 1.0 - kd, n);
      double worst = 0;
      for (double t = 0; t < 90; t += 7.5) worst = std::max(worst, albedo(b, t));
      EXPECT_LE(worst, 1.0 + 1e-6) << n << " " << kd;
      EXPECT_GE(worst, 0.99) << n << " " << kd;  // reached at normal incidence
    }
}

TEST(Albedo, ClassicPhongAmbientBreaksConservationAtGrazingIncidence) {
  // The classic model's ambient term is f_r = ka / (pi cos_i), so rho = ka / cos_i exactly:
  // above 1 as the light grazes (the quadrature is not clamped).
  const PhongBrdf b = phong(PhongVariant::Classic, 0.2, 0, 0, 10);
  for (double t : {0.0, 40.0, 85.0})
    EXPECT_NEAR(albedo(b, t), 0.2 / std::cos(deg_to_rad(t)), 1e-7) << t;
  EXPECT_GT(albedo(b, 85), 1.0);
}

TEST(Ggx, BuildingBlocks) {
  // D is normalised: int D(h) cos_h d omega_h = 1.
  for (double a : {0.05, 0.3, 0.8}) {
    double s = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
      const double t = (i + 0.5) / n * (kPi / 2);
      s += ggx_ndf(std::cos(t), a) * std::cos(t) * std::sin(t) * (kPi / 2) / n * 2 * kPi;
    }
    EXPECT_NEAR(s, 1.0, 2e-3) << a;
  }
  EXPECT_NEAR(ggx_ndf(1.0, 0.2), 1.0 / (kPi * 0.04), 1e-12);
  EXPECT_EQ(ggx_g2(1.0, 1.0, 0.3), 1.0);
  EXPECT_LT(ggx_g2(0.2, 0.9, 0.3), 1.0);
  EXPECT_NEAR(fresnel_schlick(1.0, 0.04), 0.04, 1e-15);
  EXPECT_NEAR(fresnel_schlick(0.0, 0.04), 1.0, 1e-15);
  EXPECT_NEAR(fresnel_dielectric(1.0, 1.5), 0.04, 1e-12);  // ((1.5-1)/(1.5+1))^2
  EXPECT_NEAR(fresnel_dielectric(0.0, 1.5), 1.0, 1e-12);
  // Brewster's angle for eta = 1.5: only s-polarised light reflects, R = Rs / 2 there.
  const double tb = std::atan(1.5), tt = kPi / 2 - tb;
  const double rs = std::pow(std::sin(tb - tt) / std::sin(tb + tt), 2);
  EXPECT_NEAR(fresnel_dielectric(std::cos(tb), 1.5), 0.5 * rs, 1e-12);
}

TEST(Ggx, ValueReciprocityAndEnergy) {
  GgxModel m;
  m.kd = {0.2};
  m.ks = {1.0};
  m.alpha = {0.2};
  m.f0 = {0.5};
  const GgxBrdf b(m, {{"Y", std::nullopt}});
  double f[1], g[1];
  // Normal incidence, normal view: h = N, D = 1/(pi a^2), G2 = 1, F = f0.
  b.eval(Vec3::UnitZ(), Vec3::UnitZ(), f);
  EXPECT_NEAR(f[0], 0.2 / kPi + 0.5 / (kPi * 0.04 * 4), 1e-12);
  const Vec3 wi = spherical_to_cartesian(0.7, 0.3), wo = spherical_to_cartesian(1.1, 2.5);
  b.eval(wi, wo, f);
  b.eval(wo, wi, g);
  EXPECT_NEAR(f[0], g[0], 1e-14);
  // Without Fresnel and diffuse, the lobe conserves energy and loses little at low roughness.
  m.kd = {0};
  m.f0 = {1.0};
  const GgxBrdf spec(m, {{"Y", std::nullopt}});
  for (double t : {0.0, 30.0, 60.0, 80.0}) EXPECT_LE(albedo(spec, t), 1.0 + 1e-6) << t;
  // Second method at normal incidence: with wi = N, d omega_o = 4 cos_h d omega_h, so
  // rho = int_{theta_h < 45 deg} D(h) cos_h G2(1, cos 2 theta_h) d omega_h (a 1D integral).
  double e = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double th = (i + 0.5) / n * (kPi / 4);
    e += ggx_ndf(std::cos(th), 0.2) * std::cos(th) * ggx_g2(1.0, std::cos(2 * th), 0.2) *
         std::sin(th) * 2 * kPi * (kPi / 4) / n;
  }
  EXPECT_NEAR(albedo(spec, 0), e, 1e-6);
  EXPECT_GT(e, 0.9);
  m.alpha = {-1};
  EXPECT_THROW(m.validate(), Error);
}

TEST(Lights, PointDirectionalArea) {
  // Seed 8.1: L = (p_l - p) / |p_l - p|.
  const PointLight pl{Vec3(3, 0, 4), 10.0, Falloff::InverseSquare};
  const LightSample s = pl.at(Vec3::Zero());
  EXPECT_NEAR((s.l - Vec3(0.6, 0, 0.8)).norm(), 0, 1e-15);
  EXPECT_NEAR(s.scale, 10.0 / 25.0, 1e-15);
  EXPECT_NEAR(s.distance, 5.0, 1e-15);
  EXPECT_EQ((PointLight{Vec3(3, 0, 4), 10.0, Falloff::None}.at(Vec3::Zero()).scale), 10.0);
  // A directional light is the same everywhere.
  const DirectionalLight dl{Vec3(0, 0, 2), 3.0};
  EXPECT_EQ(dl.at(Vec3(5, 6, 7)).l, Vec3::UnitZ());
  EXPECT_EQ(dl.at(Vec3(-1, 0, 0)).scale, 3.0);
  // A far-away area light acts like a point light of the same total on-axis intensity.
  const AreaLight rect =
      AreaLight::rectangle(Vec3(0, 0, 100), Vec3(1, 0, 0), Vec3(0, -1, 0), 4, 3, 8.0);
  ASSERT_EQ(rect.points.size(), 12u);
  EXPECT_NEAR(rect.normal.z(), -1.0, 1e-15);  // u x v faces the receiver below
  double total = 0;
  for (const LightSample& ls : illuminate(rect, Vec3::Zero())) total += ls.scale;
  EXPECT_NEAR(total, 8.0 / 1e4, 8.0 / 1e4 * 1e-4);
  // Nothing from behind a one-sided emitter.
  for (const LightSample& ls : rect.at(Vec3(0, 0, 200))) EXPECT_EQ(ls.scale, 0.0);
  const AreaLight disc = AreaLight::disc(Vec3(0, 0, 2), Vec3(0, 0, -1), 0.5, 3, 8, 1.0);
  ASSERT_EQ(disc.points.size(), 24u);
  Vec3 centroid = Vec3::Zero();
  for (const PointLight& p : disc.points) {
    EXPECT_LE((p.position - Vec3(0, 0, 2)).norm(), 0.5);
    centroid += p.position / 24.0;
  }
  EXPECT_NEAR((centroid - Vec3(0, 0, 2)).norm(), 0, 1e-12);
  EXPECT_THROW(AreaLight::rectangle(Vec3::Zero(), Vec3::UnitX(), Vec3::UnitX(), 1, 1, 1), Error);
}

}  // namespace
}  // namespace gonio
