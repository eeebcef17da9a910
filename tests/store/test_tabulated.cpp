// Tabulated materials: interpolated lookups against the nearest-cell reference, reciprocity,
// the fast angle conversion, and open_material for JSON, MERL and store files.
#include <gtest/gtest.h>

#include <random>

#include "gonio/core/error.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/material_file.hpp"
#include "gonio/store/merl.hpp"
#include "gonio/store/tabulated.hpp"
#include "store_test_util.hpp"

using namespace gonio;

TEST(Tabulated, FastHalfDiffMatchesCore) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 2000; ++k) {
    const Vec3 wi = spherical_to_cartesian(u(rng) * 1.5, u(rng) * 6.28);
    const Vec3 wo = spherical_to_cartesian(u(rng) * 1.5, u(rng) * 6.28);
    const HalfDiff a = to_half_diff(wi, wo), b = fast_half_diff(wi, wo);
    EXPECT_NEAR(a.theta_h, b.theta_h, 2e-7);
    EXPECT_NEAR(a.theta_d, b.theta_d, 2e-7);
    if (a.theta_d > 1e-3) {
      EXPECT_NEAR(std::remainder(a.phi_d - b.phi_d, 2 * kPi), 0, 2e-6);
    }
  }
}

TEST(Tabulated, CellCentresReturnCellValues) {
  const IsotropicTable t = test::glossy_table(20, 18, 36);
  const TabulatedBrdf brdf(t);
  double fr[3], ref[3];
  for (int h = 0; h < 20; h += 3)
    for (int d = 0; d < 18; d += 5)
      for (int p = 0; p < 36; p += 7) {
        const std::size_t i = t.index(h, d, p);
        if (!cell_valid(t.values[0][i])) continue;
        brdf.lookup(t.theta_h_centre(h), t.theta_d_centre(d), t.phi_d_centre(p), fr);
        brdf.nearest(t.theta_h_centre(h), t.theta_d_centre(d), t.phi_d_centre(p), ref);
        for (int c = 0; c < 3; ++c) {
          EXPECT_NEAR(fr[c], t.values[c][i], 1e-6 * t.values[c][i]);
          EXPECT_NEAR(ref[c], t.values[c][i], 1e-6 * t.values[c][i]);
        }
      }
}

TEST(Tabulated, InterpolationAgreesWithNearestCellReference) {
  // A slowly varying table: interpolated and nearest values differ by at most the change across
  // one cell, and interpolation is closer to the function between centres.
  IsotropicTable t = IsotropicTable::make({{"Y", std::nullopt}}, 30, 30, 60, ThetaHMapping::Linear);
  auto f = [](double th, double td, double pd) {
    return 1.0 + 0.3 * th + 0.2 * td + 0.1 * std::cos(2 * pd);
  };
  for (int h = 0; h < 30; ++h)
    for (int d = 0; d < 30; ++d)
      for (int p = 0; p < 60; ++p)
        t.values[0][t.index(h, d, p)] =
            f(t.theta_h_centre(h), t.theta_d_centre(d), t.phi_d_centre(p));
  const TabulatedBrdf brdf(t);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  double err_interp = 0, err_nearest = 0;
  for (int k = 0; k < 5000; ++k) {
    const double th = (0.05 + 0.9 * u(rng)) * kPi / 2, td = (0.05 + 0.9 * u(rng)) * kPi / 2,
                 pd = u(rng) * 2 * kPi;
    double a, b;
    brdf.lookup(th, td, pd, {&a, 1});
    brdf.nearest(th, td, pd, {&b, 1});
    EXPECT_NEAR(a, b, 0.3 * (kPi / 60) + 0.2 * (kPi / 60) + 0.2 * (kPi / 60) + 1e-6);
    const double truth = f(th, td, pd);
    err_interp += std::abs(a - truth);
    err_nearest += std::abs(b - truth);
  }
  EXPECT_LT(err_interp, 0.2 * err_nearest);
}

TEST(Tabulated, ReciprocityAndHorizon) {
  const IsotropicTable t = test::glossy_table(90, 90, 180);
  const TabulatedBrdf brdf(t);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  double a[3], b[3];
  for (int k = 0; k < 500; ++k) {
    const Vec3 wi = spherical_to_cartesian(u(rng) * 1.4, u(rng) * 6.28);
    const Vec3 wo = spherical_to_cartesian(u(rng) * 1.4, u(rng) * 6.28);
    brdf.eval(wi, wo, a);
    brdf.eval(wo, wi, b);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-4 * std::abs(a[c]) + 1e-9);
  }
  brdf.eval(Vec3(0, 0, 1), Vec3(0, 0.2, -1).normalized(), a);
  EXPECT_EQ(a[0], 0.0);
}

TEST(Tabulated, OpenMaterialForEveryKind) {
  const auto dir = test::temp_dir("material");
  const IsotropicTable t = test::glossy_table(90, 90, 180);
  write_merl(dir / "m.binary", t);
  const BrdfPtr merl = open_material(dir / "m.binary");
  EXPECT_EQ(merl->name(), "tabulated");
  Dataset d;
  d.isotropic = t;
  write_dataset(dir / "m.exr", d);
  const BrdfPtr store = open_material(dir / "m.exr");
  const Vec3 wi = spherical_to_cartesian(0.5, 0.3), wo = spherical_to_cartesian(0.45, 3.5);
  double a[3], b[3];
  merl->eval(wi, wo, a);
  store->eval(wi, wo, b);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 2e-4 * a[c]);
  const std::string json =
      R"({"model":"phong","variant":"classic","channels":[{"name":"R","wavelength_nm":630}],)"
      R"("params":{"ka":[0.0],"kd":[0.5],"ks":[0.2],"ns":20}})";
  test::write_bytes(dir / "p.json", {json.begin(), json.end()});
  const BrdfPtr phong = open_material(dir / "p.json");
  EXPECT_EQ(phong->channels().size(), 1u);
  EXPECT_THROW(open_material(dir / "none.binary"), Error);
  std::filesystem::remove_all(dir);
}
