// Honest uncertainties: over 100 noise seeds on pure Phong data, (estimate - truth) / reported
// stddev has a standard deviation between 0.7 and 1.4 for every parameter; and the correlation
// matrix is a valid correlation matrix.
#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

void check_calibration(bool with_sigma, PhongVariant variant, const std::string& loss = "linear") {
  const PhongModel truth =
      test::phong(variant, {0.02, 0.01, 0.03}, {0.5, 0.3, 0.2}, {0.4, 0.35, 0.3}, {30});
  const auto plan = test::random_plan(test::scaled(1500), 11);
  FitOptions o;
  o.variant = variant;
  o.loss = loss;
  o.print_warnings = false;
  o.threads = 1;
  const std::size_t P = truth.parameter_count();
  std::vector<double> sum(P, 0), sum2(P, 0);
  constexpr int kSeeds = 100;
  for (int seed = 0; seed < kSeeds; ++seed) {
    // With sigma: 1% relative noise and its sigma; without: additive noise of 0.005 in y.
    const SampleSet data = with_sigma
                               ? test::phong_samples(plan, truth, 0.01, 1000 + seed, true)
                               : test::phong_samples(plan, truth, 0.0, 1000 + seed, false, 0.005);
    const FitResult r = fit_phong(data, o);
    const auto est = r.model.to_vector(), tru = truth.to_vector();
    for (std::size_t i = 0; i < P; ++i) {
      ASSERT_TRUE(std::isfinite(r.stddev[i]) && r.stddev[i] > 0);
      const double z = (est[i] - tru[i]) / r.stddev[i];
      sum[i] += z;
      sum2[i] += z * z;
    }
  }
  const auto names = truth.parameters();
  for (std::size_t i = 0; i < P; ++i) {
    const double mean = sum[i] / kSeeds;
    const double sd =
        std::sqrt(std::max(0.0, sum2[i] / kSeeds - mean * mean) * kSeeds / (kSeeds - 1));
    EXPECT_GE(sd, 0.7) << names[i].name;
    EXPECT_LE(sd, 1.4) << names[i].name;
    EXPECT_LT(std::abs(mean), 0.5) << names[i].name;  // no gross bias either
  }
}

TEST(FitUncertainty, CalibratedWithSigma) {
  check_calibration(true, PhongVariant::Classic);
}
TEST(FitUncertainty, CalibratedFromResidualVariance) {
  check_calibration(false, PhongVariant::Classic);
}
TEST(FitUncertainty, CalibratedNormalized) {
  check_calibration(true, PhongVariant::Normalized);
}

// The log and cbrt losses do not weight by sigma, and 1% relative noise is not uniform in their
// units (the bright peak samples are noisier): the stddevs come from the sandwich covariance with
// the noise each residual inherits from sigma.
TEST(FitUncertainty, CalibratedLogLossWithSigma) {
  check_calibration(true, PhongVariant::Normalized, "log");
}
TEST(FitUncertainty, CalibratedCbrtLossWithSigma) {
  check_calibration(true, PhongVariant::Classic, "cbrt");
}

TEST(FitUncertainty, CorrelationMatrixIsValid) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.02, 0.01, 0.03}, {0.5, 0.3, 0.2},
                                       {0.4, 0.35, 0.3}, {30});
  const SampleSet data =
      test::phong_samples(test::random_plan(test::scaled(2000), 3), truth, 0.01, 5, true);
  FitOptions o;
  o.print_warnings = false;
  const FitResult r = fit_phong(data, o);
  const std::size_t P = r.correlation.size();
  ASSERT_EQ(P, 10u);
  for (std::size_t i = 0; i < P; ++i) {
    EXPECT_DOUBLE_EQ(r.correlation[i][i], 1.0);
    for (std::size_t j = 0; j < P; ++j) {
      EXPECT_LE(std::abs(r.correlation[i][j]), 1.0);
      EXPECT_NEAR(r.correlation[i][j], r.correlation[j][i], 1e-12);
    }
  }
  // ka and kd of one channel trade off against each other: negative correlation.
  EXPECT_LT(r.correlation[0][3], 0.0);
  // Channels share only ns, so ka[R] and kd[G] are nearly uncorrelated.
  EXPECT_LT(std::abs(r.correlation[0][4]), 0.3);
}

}  // namespace
}  // namespace gonio

namespace gonio {
namespace {

// The fit's reduced chi-square: near 1 on data the model describes; far above it, and a
// warning, when the data come from another variant of the model.
TEST(FitUncertainty, ReducedChiSquareFlagsAModelThatMissesTheData) {
  const PhongModel truth = test::phong(PhongVariant::Normalized, {0.0, 0.0, 0.0},
                                       {0.05, 0.04, 0.03}, {0.6, 0.5, 0.4}, {200});
  const SampleSet data =
      test::phong_samples(test::random_plan(test::scaled(2000), 5), truth, 0.01, 17, true);
  FitOptions o;
  o.print_warnings = false;
  o.threads = 1;
  const auto has_warning = [](const FitResult& r) {
    for (const auto& w : r.info.warnings)
      if (w.find("reduced chi-square") != std::string::npos) return true;
    return false;
  };
  o.variant = PhongVariant::Normalized;
  const FitResult right = fit_phong(data, o);
  EXPECT_NEAR(right.info.extra["reduced_chi_square"].get<double>(), 1.0, 0.15);
  EXPECT_FALSE(has_warning(right));
  o.variant = PhongVariant::Classic;
  const FitResult wrong = fit_phong(data, o);
  EXPECT_GT(wrong.info.extra["reduced_chi_square"].get<double>(), 3.0);
  EXPECT_TRUE(has_warning(wrong));
}

}  // namespace
}  // namespace gonio
