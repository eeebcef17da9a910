// Degenerate and bad data: sensible fits with warnings, or clear errors; never NaN.
#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/core/error.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

FitOptions quiet() {
  FitOptions o;
  o.print_warnings = false;
  return o;
}

bool has_warning(const FitResult& r, const std::string& text) {
  for (const auto& w : r.info.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

void expect_finite(const FitResult& r) {
  for (double v : r.model.to_vector()) EXPECT_TRUE(std::isfinite(v));
  for (double v : r.stddev) EXPECT_FALSE(std::isnan(v));
  for (const auto& row : r.correlation)
    for (double v : row) EXPECT_TRUE(std::isfinite(v));
  EXPECT_TRUE(std::isfinite(r.info.cost));
  EXPECT_TRUE(std::isfinite(r.info.rmse_y));
  // The JSON document is writable and has no NaN.
  const std::string text = nlohmann::json(to_material(r).params).dump();
  EXPECT_EQ(text.find("nan"), std::string::npos);
}

TEST(FitDegenerate, NoSpecularLobe) {
  const PhongModel truth =
      test::phong(PhongVariant::Classic, {0.01, 0.01, 0.01}, {0.5, 0.3, 0.2}, {0, 0, 0}, {10});
  const SampleSet data = test::phong_samples(test::random_plan(500, 2), truth, 0.01, 3, false);
  const FitResult r = fit_phong(data, quiet());
  expect_finite(r);
  EXPECT_TRUE(has_warning(r, "no specular lobe")) << format_fit_table(r);
  for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(r.model.kd[c], truth.kd[c], 0.02);
  EXPECT_TRUE(std::isinf(r.stddev_ns(0))) << format_fit_table(r);
  // FIT.json writes the undetermined stddev as null.
  EXPECT_TRUE(to_material(r).stddev["ns"].is_null());
}

TEST(FitDegenerate, WarningsAlsoGoToStderr) {
  const SampleSet data = test::make_samples(
      test::random_plan(200, 16), 1,
      [](std::size_t, const PhongGeometry&, const DirectionPair&) { return 0.25; }, 0, 0, false);
  FitOptions o;  // print_warnings defaults to true
  testing::internal::CaptureStderr();
  const FitResult r = fit_phong(data, o);
  const std::string err = testing::internal::GetCapturedStderr();
  ASSERT_FALSE(r.info.warnings.empty());
  for (const auto& w : r.info.warnings) EXPECT_NE(err.find(w), std::string::npos) << w;
  EXPECT_NE(err.find("warning"), std::string::npos) << err;
}

TEST(FitDegenerate, NoSamplesNearThePeak) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.0}, {0.4}, {0.5}, {3000});
  std::vector<DirectionPair> plan;
  for (const auto& d : test::random_plan(800, 4)) {
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    if (g.cos_r < 0.99) plan.push_back(d);  // nothing within ~8 deg of the mirror direction
  }
  const SampleSet data = test::phong_samples(plan, truth, 0.01, 5, false);
  const FitResult r = fit_phong(data, quiet());
  expect_finite(r);
  EXPECT_FALSE(r.info.warnings.empty()) << format_fit_table(r);
  EXPECT_NEAR(r.model.kd[0], 0.4, 0.02);
}

TEST(FitDegenerate, SingleChannel) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01}, {0.4}, {0.5}, {50});
  const SampleSet data = test::phong_samples(test::random_plan(800, 6), truth, 0.01, 7, true);
  const FitResult r = fit_phong(data, quiet());
  expect_finite(r);
  EXPECT_EQ(r.model.channels(), 1u);
  EXPECT_NEAR(r.model.ns[0], 50, 5 * r.stddev_ns(0));
  EXPECT_EQ(r.parameter_names.size(), 4u);
}

TEST(FitDegenerate, ConstantData) {
  const SampleSet data = test::make_samples(
      test::random_plan(300, 8), 2,
      [](std::size_t, const PhongGeometry&, const DirectionPair&) { return 0.25; }, 0, 0, false);
  const FitResult r = fit_phong(data, quiet());
  expect_finite(r);
  for (std::size_t c = 0; c < 2; ++c) {
    EXPECT_NEAR(r.model.ka[c], 0.25, 1e-9);
    EXPECT_NEAR(r.model.kd[c], 0.0, 1e-9);
    EXPECT_NEAR(r.model.ks[c], 0.0, 1e-9);
  }
  EXPECT_TRUE(has_warning(r, "no specular lobe"));
}

TEST(FitDegenerate, AllZeroData) {
  const SampleSet data = test::make_samples(
      test::random_plan(300, 9), 3,
      [](std::size_t, const PhongGeometry&, const DirectionPair&) { return 0.0; }, 0, 0, false);
  for (const char* loss : {"linear", "log", "cbrt"}) {
    FitOptions o = quiet();
    o.loss = loss;
    const FitResult r = fit_phong(data, o);
    expect_finite(r);
    for (double v : r.model.ka) EXPECT_EQ(v, 0.0);
    EXPECT_TRUE(has_warning(r, "zero")) << loss;
  }
}

TEST(FitDegenerate, FewerSamplesThanParameters) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01, 0.01, 0.01}, {0.5, 0.3, 0.2},
                                       {0.3, 0.3, 0.3}, {20});
  for (std::size_t n : {1u, 2u, 3u}) {
    const SampleSet data = test::phong_samples(test::random_plan(n, 10), truth, 0.01, 11, false);
    const FitResult r = fit_phong(data, quiet());
    expect_finite(r);
    EXPECT_TRUE(has_warning(r, "underdetermined") || has_warning(r, "cannot separate")) << n;
  }
}

TEST(FitDegenerate, ClearErrors) {
  SampleSet empty(rgb_channels(), false);
  EXPECT_THROW(fit_phong(empty, quiet()), Error);

  const PhongModel truth = test::phong(PhongVariant::Classic, {0.0}, {0.4}, {0.5}, {50});
  SampleSet data = test::phong_samples(test::random_plan(50, 12), truth, 0, 0, false);
  FitOptions o = quiet();
  o.max_theta_deg = 0.001;  // nothing left
  EXPECT_THROW(fit_phong(data, o), Error);
  o = quiet();
  o.ns_min = 10;
  o.ns_max = 5;
  EXPECT_THROW(fit_phong(data, o), InvalidOption);
  o = quiet();
  o.loss = "quadratic";
  EXPECT_THROW(fit_phong(data, o), InvalidOption);

  SampleSet bad = data;
  bad.value(0)[3] = std::nan("");
  try {
    fit_phong(bad, quiet());
    ADD_FAILURE() << "no error for NaN";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sample 3"), std::string::npos) << e.what();
  }
  SampleSet negative = data;
  negative.value(0)[0] = -5.0 / std::cos(negative.theta_i()[0]);  // y < -1
  o = quiet();
  o.loss = "log";
  EXPECT_THROW(fit_phong(negative, o), Error);
}

TEST(FitDegenerate, ZeroSigmaSamplesAreSkippedWithWarning) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01}, {0.4}, {0.5}, {50});
  SampleSet data = test::phong_samples(test::random_plan(600, 13), truth, 0.01, 14, true);
  data.sigma(0)[5] = 0;
  const FitResult r = fit_phong(data, quiet());
  expect_finite(r);
  EXPECT_EQ(r.info.samples, 599u);
  EXPECT_TRUE(has_warning(r, "zero sigma"));
}

TEST(FitDegenerate, MaxThetaExcludesGrazingSamples) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.01}, {0.4}, {0.5}, {50});
  SampleSet data = test::phong_samples(test::random_plan(1000, 15), truth, 0.0, 0, false);
  std::size_t expected = 0;
  for (std::size_t k = 0; k < data.size(); ++k) {
    const bool grazing = data.theta_i()[k] > deg_to_rad(80) || data.theta_o()[k] > deg_to_rad(80);
    if (grazing)
      data.value(0)[k] = 1e3;  // garbage that must not be used
    else
      ++expected;
  }
  FitOptions o = quiet();
  o.max_theta_deg = 80;
  const FitResult r = fit_phong(data, o);
  EXPECT_EQ(r.info.samples, expected);
  EXPECT_NEAR(r.model.kd[0], 0.4, 1e-6);
  EXPECT_NEAR(r.model.ns[0], 50, 1e-3);
}

// FitOptions::validate names the field out of its domain in the library's words, and every entry
// point calls it before it touches the data.
TEST(FitDegenerate, OptionsValidateThemselvesNamingTheField) {
  auto field_of = [](const FitOptions& o) -> std::string {
    try {
      o.validate();
    } catch (const InvalidOption& e) {
      EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
      return e.field();
    }
    return "";
  };
  FitOptions o = quiet();
  EXPECT_EQ(field_of(o), "");
  o.max_theta_deg = 95;
  EXPECT_EQ(field_of(o), "max_theta_deg");
  o = quiet();
  o.ns_min = 0;
  EXPECT_EQ(field_of(o), "ns_min");
  o = quiet();
  o.ns_max = HUGE_VAL;
  EXPECT_EQ(field_of(o), "ns_max");
  o = quiet();
  o.loss = "Log";
  EXPECT_EQ(field_of(o), "loss");
  o = quiet();
  o.robust = RobustLoss{RobustLoss::Kind::Cauchy, -1};
  EXPECT_EQ(field_of(o), "robust");

  o = quiet();
  o.max_theta_deg = 0;
  bool loaded = false;
  EXPECT_THROW(fit_phong_batch(
                   1,
                   [&](std::size_t) {
                     loaded = true;
                     return SampleSet(rgb_channels(), false);
                   },
                   o, [](std::size_t, FitResult*, const std::string&) {}),
               InvalidOption);
  EXPECT_FALSE(loaded);
}

// The loss table is what the options accept.
TEST(FitDegenerate, EveryLossOfTheTableIsAccepted) {
  ASSERT_GE(fit_losses().size(), 3u);
  for (const FitLoss& loss : fit_losses()) {
    FitOptions o = quiet();
    o.loss = std::string(loss.name);
    EXPECT_NO_THROW(o.validate()) << loss.name;
    EXPECT_EQ(find_fit_loss(loss.name), &loss);
    EXPECT_FALSE(loss.description.empty());
  }
  EXPECT_EQ(fit_loss_names(), "linear, log, cbrt");
  EXPECT_EQ(find_fit_loss("quadratic"), nullptr);
}

}  // namespace
}  // namespace gonio
