// The virtual optical bench with every kind of ground-truth material the toolkit evaluates
// (classic and normalized Phong, GGX with Schlick and with exact dielectric Fresnel, a tabulated
// store): read through the whole simulated meter stack (SCPI over USBTMC on the in-process bus),
// a noiseless reading is P_i f_r(wi, wo) cos(theta_o) Omega_d of that material, and the features
// of each model (specular lobe, Fresnel rise at grazing angles) show in the readings.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "gonio/core/ggx.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/store/tabulated.hpp"
#include "test_pm100_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::store;

namespace gonio {
namespace {

using namespace gonio::sim;

const std::vector<Channel> kY = {{"Y", 550.0}};

BrdfPtr phong(PhongVariant variant) {
  PhongModel m(variant, 1, true);
  m.kd = {0.3};
  m.ks = {0.5};
  m.ka = {0.0};
  m.ns = {40};
  return std::make_shared<PhongBrdf>(m, kY);
}

BrdfPtr ggx(FresnelKind fresnel) {
  GgxModel m;
  m.kd = {0.1};
  m.ks = {1.0};
  m.alpha = {0.2};
  m.fresnel = fresnel;
  m.f0 = {0.04};
  m.eta = 1.5;
  return std::make_shared<GgxBrdf>(m, kY);
}

// An isotropic table whose value rises towards the specular direction (small theta_h).
BrdfPtr tabulated() {
  auto t = IsotropicTable::make(kY, 30, 30, 30, ThetaHMapping::Linear);
  for (int h = 0; h < t.n_theta_h; ++h)
    for (int d = 0; d < t.n_theta_d; ++d)
      for (int p = 0; p < t.n_phi_d; ++p)
        t.values[0][t.index(h, d, p)] =
            0.05 + 2.0 * std::pow(std::cos(t.theta_h_centre(h)), 16) + 0.01 * d / t.n_theta_d;
  return std::make_shared<TabulatedBrdf>(t);
}

struct Bench {
  explicit Bench(BrdfPtr material)
      : sample(material), rig(test::meter_config("P0000001"), optics(), material) {
    bus.add(rig.meter);
    meter = Pm100Radiometer::open(bus, "P0000001", {}, rig.clock);
    meter->set_auto_range(0, true);
  }
  static OpticalBenchConfig optics() {
    OpticalBenchConfig o;
    o.source_power_w = {5e-3};
    o.detector_solid_angle_sr = 2e-3;
    return o;
  }
  double read(double ti, double pi, double to, double po) {
    rig.set_geometry(ti, pi, to, po);
    return meter->read_power(0);
  }
  // What the reading must be: P_i f_r cos(theta_o) Omega_d of the material itself.
  double truth() const {
    const DirectionPair g = *rig.geometry;
    double fr = 0;
    sample->eval(g.wi(), g.wo(), std::span(&fr, 1));
    return 5e-3 * fr * std::cos(g.theta_o) * 2e-3;
  }
  BrdfPtr sample;
  test::MeterRig rig;
  SimulatedBus bus{rig.clock};
  std::unique_ptr<Pm100Radiometer> meter;
};

struct Geometry {
  double ti, pi, to, po;
};
const std::vector<Geometry> kGeometries = {
    {30, 0, 30, 180},  {30, 0, 35, 180}, {45, 0, 20, 90},
    {10, 40, 60, 250}, {70, 0, 70, 180}, {0, 0, 50, 0},
};

void expect_readings_follow(Bench& b) {
  for (const auto& g : kGeometries) {
    const double reading = b.read(g.ti, g.pi, g.to, g.po);
    const double truth = b.truth();
    ASSERT_GT(truth, 0);
    // The meter reports 10 significant digits.
    EXPECT_NEAR(reading, truth, 1e-8 * truth) << g.ti << " " << g.pi << " " << g.to << " " << g.po;
  }
  // Below the horizon the sample sends nothing towards the detector.
  EXPECT_EQ(b.read(30, 0, 95, 180), 0.0);
}

TEST(BenchMaterials, ClassicPhong) {
  Bench b(phong(PhongVariant::Classic));
  expect_readings_follow(b);
  // The specular lobe: mirror direction against 20 degrees off it.
  EXPECT_GT(b.read(30, 0, 30, 180), 3 * b.read(30, 0, 50, 180));
}

TEST(BenchMaterials, NormalizedPhongDiffersFromClassic) {
  Bench n(phong(PhongVariant::Normalized)), c(phong(PhongVariant::Classic));
  expect_readings_follow(n);
  // Same coefficients, other normalisation: the readings tell the variants apart.
  EXPECT_GT(std::abs(n.read(30, 0, 30, 180) / c.read(30, 0, 30, 180) - 1), 0.1);
}

TEST(BenchMaterials, GgxWithSchlickFresnel) {
  Bench b(ggx(FresnelKind::Schlick));
  expect_readings_follow(b);
  EXPECT_GT(b.read(30, 0, 30, 180), 2 * b.read(30, 0, 60, 180));
}

TEST(BenchMaterials, GgxWithDielectricFresnelRisesAtGrazingAngles) {
  Bench b(ggx(FresnelKind::Dielectric));
  expect_readings_follow(b);
  // At the mirror geometry the specular term is D G2 F / (4 cos^2): F(eta 1.5) grows from 0.04
  // at normal incidence to 0.42 at 80 degrees, so the specular f_r rises faster than D G2 / cos^2.
  auto specular = [&](double theta) {
    const double f = b.read(theta, 0, theta, 180) / (5e-3 * std::cos(deg_to_rad(theta)) * 2e-3);
    return f - 0.1 / kPi;  // minus the diffuse base
  };
  const double ratio = specular(80) / specular(5);
  GgxModel no_fresnel;
  no_fresnel.kd = {0.0};
  no_fresnel.ks = {1.0};
  no_fresnel.alpha = {0.2};
  no_fresnel.f0 = {1.0};  // Schlick with f0 = 1: F = 1 everywhere
  auto plain = [&](double theta) {
    const double t = deg_to_rad(theta);
    const DirectionPair g{t, 0, t, kPi};
    double fr = 0;
    no_fresnel.eval(g.wi(), g.wo(), std::span(&fr, 1));
    return fr;
  };
  const double fresnel_gain = ratio / (plain(80) / plain(5));
  EXPECT_NEAR(fresnel_gain,
              fresnel_dielectric(std::cos(deg_to_rad(80)), 1.5) /
                  fresnel_dielectric(std::cos(deg_to_rad(5)), 1.5),
              1e-6 * fresnel_gain);
  EXPECT_GT(fresnel_gain, 8);
}

TEST(BenchMaterials, TabulatedStore) {
  Bench b(tabulated());
  EXPECT_EQ(b.sample->name(), "tabulated");
  expect_readings_follow(b);
  EXPECT_GT(b.read(30, 0, 30, 180), 4 * b.read(30, 0, 70, 180));
}

}  // namespace
}  // namespace gonio
