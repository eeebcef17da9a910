// Fit output: FIT.json per conventions.md (and its round trip through the material parser),
// the table, determinism across thread counts and batch fits identical to one-by-one fits.
#include <gtest/gtest.h>

#include <mutex>

#include "fit_test_data.hpp"
#include "gonio/core/error.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

SampleSet sample_data(std::uint64_t seed, double ns) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01, 0.02, 0.0}, {0.5, 0.3, 0.2},
                                       {0.4, 0.35, 0.3}, {ns});
  return test::phong_samples(test::random_plan(test::scaled(3000), seed), truth, 0.01, seed, false);
}

TEST(FitOutput, MaterialDocument) {
  FitOptions o;
  o.print_warnings = false;
  o.robust = RobustLoss{RobustLoss::Kind::Huber, 0.1};
  const FitResult r = fit_phong(sample_data(1, 40), o);
  const nlohmann::json j = to_json(to_material(r));
  EXPECT_EQ(j["model"], "phong");
  EXPECT_EQ(j["variant"], "classic");
  ASSERT_EQ(j["channels"].size(), 3u);
  EXPECT_EQ(j["channels"][0]["name"], "R");
  ASSERT_EQ(j["params"]["kd"].size(), 3u);
  EXPECT_TRUE(j["params"]["ns"].is_number());
  EXPECT_DOUBLE_EQ(j["params"]["ns"].get<double>(), r.model.ns[0]);
  EXPECT_DOUBLE_EQ(j["stddev"]["ks"][1].get<double>(), r.stddev_ks(1));
  const auto& fit = j["fit"];
  EXPECT_EQ(fit["loss"], "linear");
  EXPECT_DOUBLE_EQ(fit["cost"].get<double>(), r.info.cost);
  EXPECT_EQ(fit["samples"].get<std::size_t>(), r.info.samples);
  EXPECT_TRUE(fit["converged"].get<bool>());
  EXPECT_TRUE(fit["warnings"].is_array());
  EXPECT_EQ(fit["robust"], "huber:0.10000000000000001");
  ASSERT_EQ(fit["correlation"].size(), 10u);
  EXPECT_EQ(fit["parameters"][9], "ns");
  EXPECT_TRUE(fit["goodness"]["channels"]["G"]["p95_rel_error"].is_number());
  // The document parses back as a Phong material with the same parameters.
  const PhongModel back = phong_from_material(parse_material(j, "fit.json"));
  EXPECT_EQ(back.to_vector(), r.model.to_vector());
}

TEST(FitOutput, PerChannelNsIsAnArray) {
  FitOptions o;
  o.print_warnings = false;
  o.shared_ns = false;
  const FitResult r = fit_phong(sample_data(2, 40), o);
  const nlohmann::json j = to_json(to_material(r));
  ASSERT_TRUE(j["params"]["ns"].is_array());
  EXPECT_EQ(j["params"]["ns"].size(), 3u);
  EXPECT_EQ(j["fit"]["parameters"].size(), 12u);
}

TEST(FitOutput, GoodnessIsComputedFromTheModel) {
  FitOptions o;
  o.print_warnings = false;
  const SampleSet data = sample_data(3, 40);
  const FitResult r = fit_phong(data, o);
  // Recompute the G channel's RMSE of y and the median relative error directly.
  double sq = 0;
  std::vector<double> rel;
  for (std::size_t k = 0; k < data.size(); ++k) {
    const auto d = data.direction(k);
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    const double y = kPi * std::cos(d.theta_i) * data.value(1)[k];
    const double ym = r.model.eval_y(1, g);
    sq += (ym - y) * (ym - y);
    if (y != 0) rel.push_back(std::abs((ym - y) / y));
  }
  EXPECT_NEAR(r.goodness[1].rmse_y, std::sqrt(sq / data.size()), 1e-9);
  std::sort(rel.begin(), rel.end());
  EXPECT_NEAR(r.goodness[1].median_rel, rel[(rel.size() - 1) / 2], 1e-6);
  EXPECT_NEAR(r.goodness[1].median_rel, 0.01 * 0.674, 0.002);  // 1% Gaussian noise
  EXPECT_GT(r.goodness[1].p95_rel, r.goodness[1].median_rel);
  const std::string table = format_fit_table(r);
  EXPECT_NE(table.find("kd"), std::string::npos);
  EXPECT_NE(table.find("converged"), std::string::npos);
}

TEST(FitOutput, IndependentOfThreadCount) {
  const SampleSet data = sample_data(4, 120);
  FitOptions o;
  o.print_warnings = false;
  o.threads = 1;
  const FitResult a = fit_phong(data, o);
  o.threads = 2;
  const FitResult b = fit_phong(data, o);
  o.threads = 3;
  const FitResult c = fit_phong(data, o);
  EXPECT_EQ(a.model.to_vector(), b.model.to_vector());
  EXPECT_EQ(a.model.to_vector(), c.model.to_vector());
  EXPECT_EQ(a.info.cost, c.info.cost);
  EXPECT_EQ(a.stddev, c.stddev);
}

TEST(FitOutput, BatchIdenticalToOneByOne) {
  std::vector<SampleSet> sets;
  for (int i = 0; i < 4; ++i) sets.push_back(sample_data(10 + i, 10.0 * (i + 1)));
  SampleSet bad(rgb_channels(), false);  // an empty set fails on its own
  sets.push_back(bad);
  FitOptions o;
  o.print_warnings = false;
  std::vector<std::optional<FitResult>> batch(sets.size());
  std::vector<std::string> errors(sets.size());
  std::mutex mu;
  fit_phong_batch(
      sets.size(), [&](std::size_t i) { return sets[i]; }, o,
      [&](std::size_t i, FitResult* r, const std::string& err) {
        std::lock_guard lock(mu);
        if (r) batch[i] = *r;
        errors[i] = err;
      },
      2);
  for (std::size_t i = 0; i + 1 < sets.size(); ++i) {
    ASSERT_TRUE(batch[i].has_value()) << errors[i];
    const FitResult one = fit_phong(sets[i], o);
    EXPECT_EQ(one.model.to_vector(), batch[i]->model.to_vector());
    EXPECT_EQ(one.info.cost, batch[i]->info.cost);
    EXPECT_EQ(one.stddev, batch[i]->stddev);
    EXPECT_EQ(one.info.iterations, batch[i]->info.iterations);
  }
  EXPECT_FALSE(batch.back().has_value());
  EXPECT_NE(errors.back().find("no samples"), std::string::npos);
}

TEST(FitOutput, RobustLossParsing) {
  const RobustLoss h = parse_robust_loss("huber:0.5");
  EXPECT_EQ(h.kind, RobustLoss::Kind::Huber);
  EXPECT_DOUBLE_EQ(h.scale, 0.5);
  EXPECT_EQ(parse_robust_loss("cauchy:2").kind, RobustLoss::Kind::Cauchy);
  for (const char* bad : {"huber", "huber:", "huber:-1", "huber:x", "tukey:1", "cauchy:1e999"})
    EXPECT_THROW(parse_robust_loss(bad), InvalidOption) << bad;
}

}  // namespace
}  // namespace gonio
