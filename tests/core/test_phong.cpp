// The Phong model: values at hand-computed geometries (seed formulas 8.1-8.3), every analytic
// derivative against central finite differences, the f_r view, reciprocity and isotropy.
#include <gtest/gtest.h>

#include <random>

#include "gonio/core/error.hpp"
#include "gonio/core/phong.hpp"

namespace gonio {
namespace {

DirectionPair deg(double ti, double pi, double to, double po) {
  return {deg_to_rad(ti), deg_to_rad(pi), deg_to_rad(to), deg_to_rad(po)};
}

PhongGeometry geom(const DirectionPair& d) {
  return PhongGeometry::from(d.wi(), d.wo());
}

TEST(Phong, GeometryCosinesByHand) {
  // L at 45 deg in the x-z plane, V at 45 deg in the y-z plane: R = (-s, 0, s), V.R = 1/2.
  const PhongGeometry g = geom(deg(45, 0, 45, 90));
  EXPECT_NEAR(g.cos_i, std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(g.cos_r, 0.5, 1e-15);
  // Retro-reflection at 60 deg: R = (-sin60, 0, cos60), V = L, V.R = -3/4 + 1/4 = -1/2.
  EXPECT_NEAR(geom(deg(60, 0, 60, 0)).cos_r, -0.5, 1e-15);
  // Mirror configuration: V = R.
  EXPECT_NEAR(geom(deg(30, 10, 30, 190)).cos_r, 1.0, 1e-15);
}

TEST(Phong, ClassicValuesFromTheSeedFormulas) {
  const double ka = 0.02, kd = 0.5, ks = 0.3, ns = 2;
  // y = ka + kd (N.L) + ks (V.R)^ns.
  // L at 60 deg, V = N: N.L = 1/2, R = (-sin60, 0, 1/2), V.R = 1/2.
  EXPECT_NEAR(phong_y(PhongVariant::Classic, ka, kd, ks, ns, geom(deg(60, 0, 0, 0))),
              0.02 + 0.5 * 0.5 + 0.3 * 0.25, 1e-15);
  // 45/45 in perpendicular planes: N.L = sqrt(1/2), V.R = 1/2.
  EXPECT_NEAR(phong_y(PhongVariant::Classic, ka, kd, ks, 3, geom(deg(45, 0, 45, 90))),
              0.02 + 0.5 * std::sqrt(0.5) + 0.3 * 0.125, 1e-15);
  // V.R < 0: no specular term.
  EXPECT_NEAR(phong_y(PhongVariant::Classic, ka, kd, ks, ns, geom(deg(60, 0, 60, 0))), 0.02 + 0.25,
              1e-15);
  // Light below the horizon: only the ambient term is left.
  PhongGeometry below{-0.3, -0.2};
  EXPECT_EQ(phong_y(PhongVariant::Classic, ka, kd, ks, ns, below), ka);
}

TEST(Phong, NormalizedValues) {
  // f_r = kd/pi + ks (ns+2)/(2 pi) (V.R)^ns; y = ka + pi f_r cos_i.
  const double ka = 0.01, kd = 0.4, ks = 0.5, ns = 2;
  const PhongGeometry g = geom(deg(60, 0, 0, 0));  // cos_i = 1/2, cos_r = 1/2
  const double fr = kd / kPi + ks * (ns + 2) / (2 * kPi) * 0.25;
  EXPECT_NEAR(phong_y(PhongVariant::Normalized, ka, kd, ks, ns, g), ka + kPi * fr * 0.5, 1e-15);
  PhongModel m(PhongVariant::Normalized, 1, true);
  m.ka = {0};
  m.kd = {kd};
  m.ks = {ks};
  m.ns = {ns};
  EXPECT_NEAR(m.eval_fr(0, g), fr, 1e-15);
  EXPECT_EQ(m.eval_fr(0, PhongGeometry{0.0, 0.5}), 0.0);
}

TEST(Phong, EveryDerivativeMatchesFiniteDifferences) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  for (PhongVariant v : {PhongVariant::Classic, PhongVariant::Normalized}) {
    int checked = 0;
    for (int k = 0; k < 400; ++k) {
      const DirectionPair d{u(rng) * 1.5, u(rng) * 6.28, u(rng) * 1.5, u(rng) * 6.28};
      const PhongGeometry g = geom(d);
      if (g.cos_r < 0.05) continue;  // the lobe is flat zero there
      const double ka = u(rng) * 0.1, kd = u(rng), ks = u(rng), ns = 1 + u(rng) * 200;
      PhongGradient grad;
      const double y = phong_y(v, ka, kd, ks, ns, g, &grad);
      EXPECT_EQ(y, phong_y(v, ka, kd, ks, ns, g));
      auto fd = [&](int which) {
        const double h = which == 3 ? 1e-5 * ns : 1e-6;
        double p[4] = {ka, kd, ks, ns}, q[4] = {ka, kd, ks, ns};
        p[which] += h;
        q[which] -= h;
        return (phong_y(v, p[0], p[1], p[2], p[3], g) - phong_y(v, q[0], q[1], q[2], q[3], g)) /
               (2 * h);
      };
      const double an[4] = {grad.dka, grad.dkd, grad.dks, grad.dns};
      for (int w = 0; w < 4; ++w) {
        const double num = fd(w);
        EXPECT_NEAR(an[w], num, 1e-6 * (1 + std::abs(num)))
            << "param " << w << " variant " << to_string(v);
      }
      ++checked;
    }
    EXPECT_GT(checked, 100);
  }
}

TEST(Phong, ModelVectorAndValidation) {
  PhongModel m(PhongVariant::Classic, 3, false);
  m.kd = {0.1, 0.2, 0.3};
  m.ns = {5, 6, 7};
  const auto p = m.to_vector();
  ASSERT_EQ(p.size(), 12u);
  PhongModel n(PhongVariant::Classic, 3, false);
  n.from_vector(p);
  EXPECT_EQ(n.kd, m.kd);
  EXPECT_EQ(n.ns, m.ns);
  EXPECT_EQ(m.parameters(rgb_channels())[4].name, "kd[G]");
  m.validate();
  m.ks[1] = -1;
  EXPECT_THROW(m.validate(), Error);
  m.ks[1] = 0;
  m.ns[2] = 0;
  EXPECT_THROW(m.validate(), Error);
  EXPECT_THROW(parse_phong_variant("blinn"), Error);
}

PhongBrdf normalized_brdf() {
  PhongModel m(PhongVariant::Normalized, 2, true);
  m.kd = {0.3, 0.1};
  m.ks = {0.5, 0.8};
  m.ns = {30};
  return PhongBrdf(m, {{"A", std::nullopt}, {"B", std::nullopt}});
}

TEST(Phong, NormalizedIsReciprocalAndIsotropic) {
  const PhongBrdf b = normalized_brdf();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 500; ++k) {
    const DirectionPair d{u(rng) * 1.5, u(rng) * 6.28, u(rng) * 1.5, u(rng) * 6.28};
    double f[2], g[2], h[2];
    b.eval(d.wi(), d.wo(), f);
    b.eval(d.wo(), d.wi(), g);
    // Rotating both directions about the normal changes nothing (isotropy); the reduced
    // angles are what matter.
    const IsotropicAngles iso = isotropic_reduce(d);
    const DirectionPair r{iso.theta_i, 0.0, iso.theta_o, iso.dphi};
    b.eval(r.wi(), r.wo(), h);
    for (int c = 0; c < 2; ++c) {
      EXPECT_NEAR(f[c], g[c], 1e-12 * (1 + f[c]));
      EXPECT_NEAR(f[c], h[c], 1e-12 * (1 + f[c]));
    }
  }
}

TEST(Phong, BrdfBelowHorizonIsZeroAndChannelCountChecked) {
  const PhongBrdf b = normalized_brdf();
  double f[2] = {1, 1};
  b.eval(Vec3(0, 0, -1), Vec3::UnitZ(), f);
  EXPECT_EQ(f[0], 0);
  EXPECT_EQ(f[1], 0);
  PhongModel m(PhongVariant::Classic, 2, true);
  EXPECT_THROW(PhongBrdf(m, rgb_channels()), Error);
}

}  // namespace
}  // namespace gonio
