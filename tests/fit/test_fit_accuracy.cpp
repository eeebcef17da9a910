// Accuracy: pure Phong data with 1% noise on random and grid plans is recovered within the
// reported uncertainty, for ns from 1 to 10,000, with and without ambient, both variants, every
// loss.
#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

// Half uniform directions, half around the mirror direction with an angular spread matched to
// the lobe width, so every ns has samples on its peak.
std::vector<DirectionPair> peaked_random_plan(std::size_t n, double ns, std::uint64_t seed) {
  std::vector<DirectionPair> plan = test::random_plan(n / 2, seed);
  const CounterRng rng(seed, stream_id("test.peak"));
  const double spread = 1.5 / std::sqrt(ns + 1.0);
  for (std::size_t k = 0; plan.size() < n && k < 20 * n; ++k) {
    const double ti = std::acos(rng.uniform(k, 0)), pi = 2 * kPi * rng.uniform(k, 1);
    const double to = ti + spread * rng.normal(k, 1), po = pi + kPi + spread * rng.normal(k, 2);
    if (to < 0 || to > deg_to_rad(89)) continue;
    plan.push_back({ti, pi, to, std::fmod(po, 2 * kPi)});
  }
  return plan;
}

// A regular isotropic grid plus a fine grid across the peak at a few incidence angles.
std::vector<DirectionPair> peaked_grid_plan(double ns) {
  std::vector<DirectionPair> plan = test::grid_plan(10, 80);
  const double w = rad_to_deg(1.5 / std::sqrt(ns + 1.0));
  for (double ti : {5.0, 20.0, 35.0, 50.0, 65.0})
    for (int a = -4; a <= 4; ++a)
      for (int b = -4; b <= 4; ++b) {
        const double to = ti + a * w / 2;
        if (to < 0 || to > 89) continue;
        plan.push_back({deg_to_rad(ti), 0, deg_to_rad(to), deg_to_rad(180 + b * w / 2)});
      }
  return plan;
}

struct Case {
  PhongVariant variant;
  std::string loss;
  double ns;
  bool ambient;
  bool grid;
};

void check_recovery(const Case& k, std::uint64_t seed) {
  SCOPED_TRACE(to_string(k.variant) + " loss " + k.loss + " ns " + std::to_string(k.ns) +
               (k.ambient ? " ambient" : " no ambient") + (k.grid ? " grid" : " random"));
  const double ka = k.ambient ? 0.02 : 0.0;
  const PhongModel truth =
      test::phong(k.variant, {ka, ka * 0.5, ka * 1.5}, {0.5, 0.3, 0.2}, {0.4, 0.35, 0.3}, {k.ns});
  const auto plan =
      k.grid ? peaked_grid_plan(k.ns) : peaked_random_plan(test::scaled(3000), k.ns, seed);
  const bool sigma = seed % 2 == 0;
  const SampleSet data = test::phong_samples(plan, truth, 0.01, seed, sigma);
  FitOptions o;
  o.variant = k.variant;
  o.loss = k.loss;
  o.print_warnings = false;
  const FitResult r = fit_phong(data, o);
  const std::vector<double> est = r.model.to_vector(), tru = truth.to_vector();
  ASSERT_EQ(est.size(), tru.size());
  for (std::size_t i = 0; i < est.size(); ++i) {
    ASSERT_TRUE(std::isfinite(r.stddev[i])) << r.parameter_names[i];
    EXPECT_GT(r.stddev[i], 0) << r.parameter_names[i];
    EXPECT_LE(std::abs(est[i] - tru[i]), 5 * r.stddev[i] + 1e-12)
        << r.parameter_names[i] << ": estimate " << est[i] << " truth " << tru[i] << " stddev "
        << r.stddev[i];
  }
  EXPECT_TRUE(r.info.converged);
}

TEST(FitAccuracy, RecoversTruthWithinUncertainty) {
  std::uint64_t seed = 1;
  for (PhongVariant v : {PhongVariant::Classic, PhongVariant::Normalized})
    for (const char* loss : {"linear", "log", "cbrt"})
      for (double ns : {1.0, 10.0, 100.0, 1000.0, 10000.0})
        for (bool ambient : {false, true})
          for (bool grid : {false, true}) check_recovery({v, loss, ns, ambient, grid}, seed++);
}

}  // namespace
}  // namespace gonio
