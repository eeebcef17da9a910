// Basic behaviour of fit_phong: recovery of noise-free data, determinism, JSON output.
#include <gtest/gtest.h>

#include "fit_test_data.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

TEST(FitBasic, RecoversNoiseFreeClassic) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01, 0.02, 0.0}, {0.5, 0.3, 0.2},
                                       {0.4, 0.35, 0.3}, {40});
  const SampleSet data =
      test::phong_samples(test::random_plan(test::scaled(4000), 1), truth, 0, 0, false);
  FitOptions o;
  o.print_warnings = false;
  const FitResult r = fit_phong(data, o);
  for (std::size_t c = 0; c < 3; ++c) {
    EXPECT_NEAR(r.model.ka[c], truth.ka[c], 1e-6);
    EXPECT_NEAR(r.model.kd[c], truth.kd[c], 1e-6);
    EXPECT_NEAR(r.model.ks[c], truth.ks[c], 1e-6);
  }
  EXPECT_NEAR(r.model.ns[0], 40, 1e-4);
  EXPECT_LT(r.info.cost, 1e-12);
  EXPECT_TRUE(r.info.converged);
}

TEST(FitBasic, NsBoundsAreSettable) {
  const PhongModel truth =
      test::phong(PhongVariant::Classic, {0.01}, {0.4}, {0.5}, {std::vector<double>{300}});
  const SampleSet data =
      test::phong_samples(test::random_plan(test::scaled(3000), 2), truth, 0.01, 3, false);
  FitOptions o;
  o.print_warnings = false;
  o.ns_min = 5;
  o.ns_max = 100;  // below the truth: the fit stops at the bound and says so
  const FitResult capped = fit_phong(data, o);
  EXPECT_DOUBLE_EQ(capped.model.ns[0], 100);
  bool warned = false;
  for (const auto& w : capped.info.warnings) warned |= w.find("upper bound") != std::string::npos;
  EXPECT_TRUE(warned);
  o.ns_min = 500;  // above the truth
  o.ns_max = 1e4;
  const FitResult floored = fit_phong(data, o);
  EXPECT_DOUBLE_EQ(floored.model.ns[0], 500);
  o.ns_min = 100;  // bracketing the truth: no effect
  o.ns_max = 1000;
  const FitResult free = fit_phong(data, o);
  EXPECT_NEAR(free.model.ns[0], 300, 5 * free.stddev_ns(0));
  EXPECT_GT(free.model.ns[0], 100);
  EXPECT_LT(free.model.ns[0], 1000);
}

}  // namespace
}  // namespace gonio
