// The fitter's building blocks against independent computations: the pass's gradient and
// Gauss-Newton matrix against finite differences and explicit sums, the 3-unknown NNLS against a
// brute-force search, and the compressed Ceres problem against one residual per sample.
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/fit/fit.hpp"
#include "initialise.hpp"
#include "prepared.hpp"

namespace gonio {
namespace {

using namespace fit_detail;

struct FitSetup {
  PhongVariant variant;
  std::string loss;
  std::optional<RobustLoss> robust;
  bool shared;
};

TEST(FitInternals, GradientMatchesFiniteDifferences) {
  const PhongModel truth =
      test::phong(PhongVariant::Classic, {0.02, 0.01}, {0.5, 0.3}, {0.4, 0.35}, {30});
  const SampleSet data = test::phong_samples(test::random_plan(400, 1), truth, 0.05, 2, true);
  for (const FitSetup& s : std::vector<FitSetup>{
           {PhongVariant::Classic, "linear", std::nullopt, true},
           {PhongVariant::Normalized, "linear", std::nullopt, false},
           {PhongVariant::Classic, "log", std::nullopt, true},
           {PhongVariant::Normalized, "cbrt", std::nullopt, true},
           {PhongVariant::Classic, "linear", RobustLoss{RobustLoss::Kind::Huber, 1.0}, true},
           {PhongVariant::Classic, "linear", RobustLoss{RobustLoss::Kind::Cauchy, 1.0}, false}}) {
    SCOPED_TRACE(testing::Message() << s.loss << " " << (s.robust ? to_string(*s.robust) : "-"));
    FitOptions o;
    o.variant = s.variant;
    o.loss = s.loss;
    o.robust = s.robust;
    PrepareReport rep;
    const PreparedData d = prepare(data, o, 2, rep);
    PhongModel m(s.variant, 2, s.shared);
    m.ka = {0.03, 0.02};
    m.kd = {0.45, 0.32};
    m.ks = {0.3, 0.4};
    for (std::size_t k = 0; k < m.ns.size(); ++k) m.ns[k] = 25 + 5.0 * k;
    const NormalEquations ne = evaluate_normal_equations(d, ChannelParams::from(m), o, 2);
    EXPECT_NEAR(ne.cost, evaluate_cost(d, ChannelParams::from(m), o, 1), 1e-12 * ne.cost);
    std::vector<double> x = m.to_vector();
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double h = 1e-6 * std::max(1.0, std::abs(x[i]));
      auto cost_at = [&](double v) {
        std::vector<double> y = x;
        y[i] = v;
        PhongModel mm = m;
        mm.from_vector(y);
        return evaluate_cost(d, ChannelParams::from(mm), o, 1);
      };
      const double fd = (cost_at(x[i] + h) - cost_at(x[i] - h)) / (2 * h);
      EXPECT_NEAR(ne.jtr[i], fd, 1e-5 * std::max(1.0, std::abs(fd))) << i;
    }
    // Without a robust loss, J'J is the sum of outer products of the per-residual gradients:
    // check its diagonal against squared finite-difference gradients of y per sample.
    if (!s.robust && s.loss == "linear" && s.shared) {
      double expect = 0;  // (d r / d ka[0])^2 = w^2
      for (std::size_t k = 0; k < d.n; ++k) expect += d.weight[0][k] * d.weight[0][k];
      EXPECT_NEAR(ne.jtj[0], expect, 1e-10 * expect);
    }
  }
}

TEST(FitInternals, Nnls3MatchesBruteForce) {
  const CounterRng rng(3, 4);
  for (int t = 0; t < 200; ++t) {
    // Random least-squares problem from 6 rows.
    double A[6][3], y[6];
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 3; ++j) A[i][j] = rng.normal(t * 100 + i, j);
      y[i] = rng.normal(t * 100 + i, 7);
    }
    std::array<double, 9> G{};
    std::array<double, 3> h{};
    double yy = 0;
    for (int i = 0; i < 6; ++i) {
      for (int a = 0; a < 3; ++a) {
        h[a] += A[i][a] * y[i];
        for (int b = 0; b < 3; ++b) G[a * 3 + b] += A[i][a] * A[i][b];
      }
      yy += y[i] * y[i];
    }
    std::array<double, 3> x;
    const double cost = nnls3(G, h, yy, x);
    for (double v : x) EXPECT_GE(v, 0.0);
    // Projected coordinate descent from zero, many sweeps: a different algorithm.
    double z[3] = {0, 0, 0};
    for (int sweep = 0; sweep < 20000; ++sweep)
      for (int a = 0; a < 3; ++a) {
        double r = h[a];
        for (int b = 0; b < 3; ++b)
          if (b != a) r -= G[a * 3 + b] * z[b];
        z[a] = std::max(0.0, r / G[a * 3 + a]);
      }
    double cz = yy;
    for (int a = 0; a < 3; ++a) {
      cz -= 2 * h[a] * z[a];
      for (int b = 0; b < 3; ++b) cz += z[a] * G[a * 3 + b] * z[b];
    }
    EXPECT_NEAR(cost, 0.5 * cz, 1e-9 * std::max(1.0, cost)) << t;
  }
}

// One residual per sample and channel, with Ceres's own loss functions.
struct Residual {
  double ci, cr, y, w;
  int loss;  // 0 linear, 1 log, 2 cbrt
  template <class T>
  bool operator()(const T* ka, const T* kd, const T* ks, const T* ns, T* r) const {
    const T lobe = cr > 0 ? ceres::pow(T(cr), ns[0]) : T(0);
    const T ym = ka[0] + kd[0] * ci + ks[0] * lobe;
    if (loss == 0) r[0] = w * (ym - y);
    if (loss == 1) r[0] = ceres::log(T(1) + ym) - std::log1p(y);
    if (loss == 2) r[0] = ceres::cbrt(ym) - std::cbrt(y);
    return true;
  }
};

TEST(FitInternals, SameOptimumAsOneResidualPerSample) {
  const PhongModel truth =
      test::phong(PhongVariant::Classic, {0.02, 0.01}, {0.5, 0.3}, {0.4, 0.35}, {30});
  SampleSet data = test::phong_samples(test::random_plan(1500, 5), truth, 0.02, 6, true);
  for (std::size_t k = 0; k < data.size(); k += 97) data.value(1)[k] *= 3;  // outliers
  for (const FitSetup& s : std::vector<FitSetup>{
           {PhongVariant::Classic, "linear", std::nullopt, true},
           {PhongVariant::Classic, "log", std::nullopt, true},
           {PhongVariant::Classic, "cbrt", std::nullopt, true},
           {PhongVariant::Classic, "linear", RobustLoss{RobustLoss::Kind::Huber, 2.0}, true},
           {PhongVariant::Classic, "cbrt", RobustLoss{RobustLoss::Kind::Cauchy, 0.01}, true}}) {
    SCOPED_TRACE(testing::Message() << s.loss << " " << (s.robust ? to_string(*s.robust) : "-"));
    FitOptions o;
    o.loss = s.loss;
    o.robust = s.robust;
    o.print_warnings = false;
    const FitResult ours = fit_phong(data, o);

    PhongModel m = ours.model;  // start the reference at a perturbed point
    for (auto& v : m.kd) v *= 1.1;
    m.ns[0] *= 0.9;
    ceres::Problem problem;
    const int loss = s.loss == "linear" ? 0 : s.loss == "log" ? 1 : 2;
    for (std::size_t k = 0; k < data.size(); ++k) {
      const PhongGeometry g = PhongGeometry::from(data.direction(k).wi(), data.direction(k).wo());
      for (std::size_t c = 0; c < 2; ++c) {
        const double y = kPi * g.cos_i * data.value(c)[k];
        const double w = 1.0 / (kPi * g.cos_i * data.sigma(c)[k]);
        ceres::LossFunction* lf = nullptr;
        if (s.robust)
          lf = s.robust->kind == RobustLoss::Kind::Huber
                   ? static_cast<ceres::LossFunction*>(new ceres::HuberLoss(s.robust->scale))
                   : new ceres::CauchyLoss(s.robust->scale);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Residual, 1, 1, 1, 1, 1>(
                                     new Residual{g.cos_i, g.cos_r, y, w, loss}),
                                 lf, &m.ka[c], &m.kd[c], &m.ks[c], &m.ns[0]);
      }
    }
    for (std::size_t c = 0; c < 2; ++c)
      for (double* p : {&m.ka[c], &m.kd[c], &m.ks[c]}) problem.SetParameterLowerBound(p, 0, 0);
    problem.SetParameterLowerBound(&m.ns[0], 0, 1);
    ceres::Solver::Options so;
    so.max_num_iterations = 500;
    so.function_tolerance = 1e-14;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-16;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    EXPECT_NEAR(ours.info.cost, summary.final_cost, 1e-8 * summary.final_cost);
    EXPECT_NEAR(ours.model.ns[0], m.ns[0], 1e-4 * m.ns[0]);
    EXPECT_NEAR(ours.model.kd[1], m.kd[1], 1e-5);
  }
}

TEST(FitInternals, SubsampleEstimatesFullSums) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.02}, {0.5}, {0.4}, {200});
  const SampleSet data = test::phong_samples(test::random_plan(60000, 7), truth, 0.01, 8, false);
  FitOptions o;
  PrepareReport rep;
  const PreparedData full = prepare(data, o, 2, rep);
  const PreparedData sub = subsample(full, 8000);
  EXPECT_LT(sub.n, 10000u);
  EXPECT_NEAR(sub.total_weight(), 60000.0, 0.03 * 60000);
  const ChannelParams p = ChannelParams::from(truth);
  const double c_full = evaluate_cost(full, p, o, 1), c_sub = evaluate_cost(sub, p, o, 1);
  EXPECT_NEAR(c_sub, c_full, 0.1 * c_full);
}

}  // namespace
}  // namespace gonio
