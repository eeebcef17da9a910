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

using namespace gonio::store;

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

namespace {

// Random unit directions above the horizon (z uniform in (0, 1]), some exactly mirrored pairs,
// some below the horizon when `below` is set.
void random_pairs(std::size_t n, unsigned seed, bool below, std::vector<Vec3>& wi,
                  std::vector<Vec3>& wo) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  auto dir = [&](double zmin) {
    const double z = zmin + (1 - zmin) * u(rng), ph = 2 * kPi * u(rng), s = std::sqrt(1 - z * z);
    return Vec3(s * std::cos(ph), s * std::sin(ph), z);
  };
  wi.clear();
  wo.clear();
  for (std::size_t k = 0; k < n; ++k) {
    wi.push_back(dir(below && k % 7 == 3 ? -0.5 : 1e-6));
    wo.push_back(k % 11 == 5 ? mirror(wi.back()) : dir(below && k % 13 == 4 ? -0.5 : 1e-6));
  }
}

// A table of `nc` channels whose values vary along every axis (and differ per channel).
IsotropicTable varied_table(int nh, int nd, int np, std::size_t nc, ThetaHMapping m) {
  std::vector<Channel> ch;
  for (std::size_t c = 0; c < nc; ++c) {
    std::string name = "C";
    name += std::to_string(c);
    ch.push_back({name, std::nullopt});
  }
  IsotropicTable t = IsotropicTable::make(ch, nh, nd, np, m);
  for (int h = 0; h < nh; ++h)
    for (int d = 0; d < nd; ++d)
      for (int p = 0; p < np; ++p)
        for (std::size_t c = 0; c < nc; ++c)
          t.values[c][t.index(h, d, p)] =
              1.0 + 0.5 * c + 0.3 * h + 0.01 * h * h + 0.2 * d + 0.1 * std::cos(0.37 * p + c);
  return t;
}

}  // namespace

TEST(Tabulated, FastAcosAndAtan2WithinStatedBound) {
  for (int k = -200000; k <= 200000; ++k) {
    const double x = k / 200000.0;
    ASSERT_NEAR(fast_acos(x), std::acos(x), 3e-8) << x;
  }
  EXPECT_EQ(fast_acos(1.0), 0.0);
  EXPECT_NEAR(fast_acos(-1.0), kPi, 3e-8);
  EXPECT_NEAR(fast_acos(1.5), 0.0, 3e-8);  // clamped
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 200000; ++k) {
    const double s = std::pow(10.0, 4 * u(rng));
    double y = u(rng) * s, x = u(rng) * s;
    if (k % 10 == 1) y = 0;
    if (k % 10 == 2) x = 0;
    if (k % 10 == 3) y = x;
    if (k % 10 == 4) y = -x;
    ASSERT_NEAR(fast_atan2(y, x), std::atan2(y, x), 3e-8) << y << " " << x;
  }
  EXPECT_EQ(fast_atan2(0.0, 0.0), 0.0);
  EXPECT_NEAR(fast_atan2(0.0, -1.0), kPi, 3e-8);
  EXPECT_NEAR(fast_atan2(-1.0, 0.0), -kPi / 2, 3e-8);
}

TEST(Tabulated, FoldedAnglesMatchCore) {
  std::vector<Vec3> wi, wo;
  random_pairs(20000, 12, false, wi, wo);
  for (std::size_t k = 0; k < wi.size(); ++k) {
    const HalfDiff a = to_half_diff(wi[k], wo[k]);
    const FoldedAngles b = fast_folded_angles(wi[k], wo[k]);
    ASSERT_NEAR(a.theta_h, b.theta_h, 5e-8);
    ASSERT_NEAR(a.theta_d, b.theta_d, 5e-8);
    ASSERT_GE(b.phi_d, 0.0);
    ASSERT_LE(b.phi_d, kPi);
    if (a.theta_h > 1e-4 && a.theta_d > 1e-4) {
      // phi_d and phi_d + pi are one lookup (reciprocity); pi and 0 are one cell coordinate.
      ASSERT_NEAR(std::remainder(a.phi_d - b.phi_d, kPi), 0.0, 2e-7) << k;
    }
    // Swapping the directions keeps the folded angles (reciprocity).
    const FoldedAngles c = fast_folded_angles(wo[k], wi[k]);
    ASSERT_NEAR(c.theta_h, b.theta_h, 1e-12);
    ASSERT_NEAR(c.theta_d, b.theta_d, 1e-9);
    if (a.theta_h > 1e-4 && a.theta_d > 1e-4) {
      ASSERT_NEAR(std::remainder(c.phi_d - b.phi_d, kPi), 0.0, 1e-9);
    }
  }
}

TEST(Tabulated, BatchEqualsScalar) {
  // MERL and linear theta_h mappings, 3 channels (one vector per cell) and 6 (two), batch sizes
  // that are not multiples of the vector width or of the internal chunk.
  struct Case {
    std::size_t nc;
    ThetaHMapping m;
  };
  for (const Case cs : {Case{3, ThetaHMapping::Merl}, Case{6, ThetaHMapping::Linear}}) {
    const IsotropicTable t = varied_table(20, 15, 36, cs.nc, cs.m);
    const TabulatedBrdf brdf(t);
    for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{3}, std::size_t{301}}) {
      std::vector<Vec3> wi, wo;
      random_pairs(n, 13 + static_cast<unsigned>(n), true, wi, wo);
      std::vector<double> many(n * cs.nc, -7.0), one(cs.nc);
      brdf.eval_many(wi, wo, many);
      std::vector<double> th(n), td(n), pd(n), lmany(n * cs.nc, -7.0), lone(cs.nc);
      for (std::size_t k = 0; k < n; ++k) {
        const HalfDiff hd = to_half_diff(wi[k], wo[k]);
        th[k] = hd.theta_h;
        td[k] = hd.theta_d;
        pd[k] = hd.phi_d + (k % 3 == 1 ? 4 * kPi : 0.0);
      }
      brdf.lookup_many(th, td, pd, lmany);
      for (std::size_t k = 0; k < n; ++k) {
        brdf.eval(wi[k], wo[k], one);
        brdf.lookup(th[k], td[k], pd[k], lone);
        const bool above = wi[k].z() > 0 && wo[k].z() > 0;
        for (std::size_t c = 0; c < cs.nc; ++c) {
          ASSERT_NEAR(many[k * cs.nc + c], one[c], 1e-6 * std::abs(one[c])) << k << " " << c;
          ASSERT_NEAR(lmany[k * cs.nc + c], lone[c], 1e-6 * std::abs(lone[c])) << k << " " << c;
          if (!above) {
            ASSERT_EQ(many[k * cs.nc + c], 0.0);
          }
          // From directions and from the reference angles: the same cell coordinates to far
          // below a cell, so the same value to float rounding.
          if (above) {
            ASSERT_NEAR(one[c], lone[c], 2e-6 * std::abs(lone[c])) << k << " " << c;
          }
        }
      }
    }
  }
  // Anisotropic tables take the per-pair path.
  AnisotropicTable a = AnisotropicTable::make({{"Y", std::nullopt}}, 6, 8, 6, 8);
  for (std::size_t i = 0; i < a.cells(); ++i) a.values[0][i] = 1.0 + 0.01 * static_cast<double>(i);
  const TabulatedBrdf ab(a);
  std::vector<Vec3> wi, wo;
  random_pairs(50, 14, true, wi, wo);
  std::vector<double> many(50);
  ab.eval_many(wi, wo, many);
  for (std::size_t k = 0; k < 50; ++k) {
    double v;
    ab.eval(wi[k], wo[k], {&v, 1});
    EXPECT_EQ(many[k], v);
  }
}

TEST(Tabulated, BatchRejectsMismatchedSpans) {
  const TabulatedBrdf brdf(varied_table(10, 10, 20, 3, ThetaHMapping::Merl));
  std::vector<Vec3> wi(4, Vec3(0, 0, 1)), wo(3, Vec3(0, 0, 1));
  std::vector<double> fr(12);
  EXPECT_THROW(brdf.eval_many(wi, wo, fr), Error);
  wo.resize(4, Vec3(0, 0, 1));
  std::vector<double> small(11);
  EXPECT_THROW(brdf.eval_many(wi, wo, small), Error);
  std::vector<double> a(4, 0.1), b(3, 0.1);
  EXPECT_THROW(brdf.lookup_many(a, b, a, fr), Error);
  EXPECT_THROW(brdf.lookup_many(a, a, a, small), Error);
  EXPECT_NO_THROW(brdf.eval_many(wi, wo, fr));
  EXPECT_NEAR(fr[0], fr[3], 1e-12);
}

TEST(Tabulated, ReciprocityOfBatchLookups) {
  const IsotropicTable t = test::glossy_table(90, 90, 180);
  const TabulatedBrdf brdf(t);
  std::vector<Vec3> wi, wo;
  random_pairs(4000, 15, false, wi, wo);
  std::vector<double> a(wi.size() * 3), b(wi.size() * 3);
  brdf.eval_many(wi, wo, a);
  brdf.eval_many(wo, wi, b);
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_NEAR(a[k], b[k], 1e-5 * std::abs(a[k]) + 1e-9);
}

TEST(Tabulated, EdgeCellsThetaHNearZeroAndNinety) {
  const IsotropicTable t = varied_table(90, 90, 180, 3, ThetaHMapping::Merl);
  const TabulatedBrdf brdf(t);
  double a[3], b[3];
  // Below the centre of the first theta_h cell the lookup clamps to that cell (no extrapolation).
  for (const double td : {0.1, 0.7, 1.4})
    for (const double pd : {0.2, 1.9}) {
      brdf.lookup(0.0, td, pd, a);
      brdf.lookup(0.5 * t.theta_h_centre(0), td, pd, b);
      for (int c = 0; c < 3; ++c) EXPECT_EQ(a[c], b[c]);
      brdf.lookup(t.theta_h_centre(0), td, pd, b);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-6 * b[c]);
      // ... and above the centre of the last one.
      brdf.lookup(kPi / 2, td, pd, a);
      brdf.lookup(t.theta_h_centre(89), td, pd, b);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-6 * b[c]);
    }
  // theta_h = 0 exactly from directions (wo the mirror of wi): finite, the value at theta_h = 0,
  // theta_d = theta_i (phi_d taken as the azimuth of wi, as before).
  for (const double ti : {0.05, 0.6, 1.3}) {
    const Vec3 wi = spherical_to_cartesian(ti, 0.0), wo = mirror(wi);
    brdf.eval(wi, wo, a);
    brdf.lookup(0.0, ti, 0.0, b);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-6 * b[c]);
    std::vector<double> m(3);
    brdf.eval_many({&wi, 1}, {&wo, 1}, m);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(m[c], a[c], 1e-6 * a[c]);
  }
  // theta_h near 90 degrees: two grazing directions.
  const Vec3 wi = spherical_to_cartesian(deg_to_rad(89.95), 0.0);
  const Vec3 wo = spherical_to_cartesian(deg_to_rad(89.9), 0.3);
  const HalfDiff hd = to_half_diff(wi, wo);
  ASSERT_GT(hd.theta_h, deg_to_rad(89.8));
  brdf.eval(wi, wo, a);
  brdf.lookup(hd.theta_h, hd.theta_d, hd.phi_d, b);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-5 * b[c]);
}

TEST(Tabulated, PhiDWrapsAndFolds) {
  const IsotropicTable t = varied_table(10, 10, 36, 3, ThetaHMapping::Linear);
  const TabulatedBrdf brdf(t);
  const double th = t.theta_h_centre(4), td = t.theta_d_centre(6);
  double a[3], b[3];
  // phi_d = 0 lies halfway between the centres of the last and the first phi_d cells.
  brdf.lookup(th, td, 0.0, a);
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(a[c], 0.5 * (t.values[c][t.index(4, 6, 35)] + t.values[c][t.index(4, 6, 0)]),
                1e-6 * a[c]);
  // Folding: phi_d, phi_d + pi, phi_d - pi, phi_d + 2 pi, phi_d - 3 pi and far multiples.
  for (const double pd : {0.0, 0.3, 1.7, 3.1})
    for (const double shift : {kPi, -kPi, 2 * kPi, -3 * kPi, 40 * kPi, -41 * kPi}) {
      brdf.lookup(th, td, pd, a);
      brdf.lookup(th, td, pd + shift, b);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-5 * a[c]) << pd << " " << shift;
    }
  // Just below pi and just above 0 meet continuously.
  brdf.lookup(th, td, kPi - 1e-9, a);
  brdf.lookup(th, td, 1e-9, b);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-6 * a[c]);
  // A NaN angle or direction component gives a finite value (never an index out of the table).
  brdf.lookup(th, td, std::nan(""), a);
  for (int c = 0; c < 3; ++c) EXPECT_TRUE(std::isfinite(a[c]));
  brdf.eval(Vec3(std::nan(""), 0.0, 1.0), Vec3(0.0, 0.0, 1.0), a);
  for (int c = 0; c < 3; ++c) EXPECT_TRUE(std::isfinite(a[c]));
}
