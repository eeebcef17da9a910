// The fitter's building blocks against independent computations: the pass's gradient and
// Gauss-Newton matrix against finite differences and explicit sums, the 3-unknown NNLS against a
// brute-force search, and the compressed Ceres problem against one residual per sample.
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/core/random.hpp"
#include "gonio/fit/fit.hpp"
#include "initialise.hpp"
#include "prepared.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

using namespace gonio::fit::detail;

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

TEST(FitInternals, SubsampleDoesNotDependOnThreads) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.02}, {0.5}, {0.4}, {80});
  const SampleSet data = test::phong_samples(test::random_plan(50000, 11), truth, 0.01, 12, false);
  FitOptions o;
  PrepareReport rep;
  const PreparedData full = prepare(data, o, 2, rep);
  const PreparedData one = subsample(full, 4000, 1), two = subsample(full, 4000, 2),
                     three = subsample(full, 4000, 3);
  ASSERT_GT(one.n, 3000u);
  for (const PreparedData* s : {&two, &three}) {
    ASSERT_EQ(s->n, one.n);
    EXPECT_EQ(s->cos_i, one.cos_i);
    EXPECT_EQ(s->log_cr, one.log_cr);
    EXPECT_EQ(s->omega, one.omega);
    EXPECT_EQ(s->y, one.y);
  }
  // The peak stratum (weight 1) holds the samples closest to the mirror direction.
  double max_lc_rest = -1e300, min_lc_peak = 1e300;
  std::size_t peak = 0;
  for (std::size_t j = 0; j < one.n; ++j) {
    if (one.omega[j] == 1.0) {
      ++peak;
      min_lc_peak = std::min(min_lc_peak, one.log_cr[j]);
    } else {
      max_lc_rest = std::max(max_lc_rest, one.log_cr[j]);
    }
  }
  EXPECT_GT(peak, 500u);
  EXPECT_LE(peak, 1000u);
  EXPECT_GE(min_lc_peak, max_lc_rest);
}

TEST(FitInternals, PreparedGeometryMatchesLibm) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.02}, {0.5}, {0.4}, {80});
  const SampleSet data = test::phong_samples(test::random_plan(20000, 13), truth, 0.01, 14, false);
  FitOptions o;
  PrepareReport rep;
  const PreparedData d = prepare(data, o, 2, rep);
  ASSERT_EQ(d.n, data.size());
  std::size_t lobes = 0;
  for (std::size_t k = 0; k < d.n; ++k) {
    const double ti = data.theta_i()[k], to = data.theta_o()[k];
    const double dphi = data.phi_o()[k] - data.phi_i()[k];
    const double ci = std::cos(ti),
                 cr = ci * std::cos(to) - std::sin(ti) * std::sin(to) * std::cos(dphi);
    ASSERT_NEAR(d.cos_i[k], std::max(ci, 0.0), 4e-16) << k;
    if (cr > 1e-300) {
      ++lobes;
      // log cos_r within a few ulp of libm (the cosines themselves within 1 ulp).
      ASSERT_NEAR(d.log_cr[k], std::log(cr),
                  1e-15 * std::max(1.0, std::abs(std::log(cr))) + 2e-16 / cr)
          << k;
    } else {
      ASSERT_LE(d.log_cr[k], -600) << k;
    }
  }
  EXPECT_GT(lobes, d.n / 3);
}

TEST(FitInternals, GoodnessSumsOfTheNormalEquationsPass) {
  const PhongModel truth =
      test::phong(PhongVariant::Normalized, {0.02, 0.0}, {0.5, 0.3}, {0.4, 0.35}, {30, 50});
  const SampleSet data = test::phong_samples(test::random_plan(3000, 15), truth, 0.05, 16, false);
  for (const bool shared : {true, false}) {
    for (const PhongVariant v : {PhongVariant::Classic, PhongVariant::Normalized}) {
      FitOptions o;
      o.variant = v;
      o.shared_ns = shared;
      PrepareReport rep;
      const PreparedData d = prepare(data, o, 2, rep);
      PhongModel m(v, 2, shared);
      m.ka = {0.03, 0.01};
      m.kd = {0.45, 0.32};
      m.ks = {0.3, 0.4};
      for (std::size_t k = 0; k < m.ns.size(); ++k) m.ns[k] = 25 + 10.0 * k;
      const ChannelParams p = ChannelParams::from(m);
      const NormalEquations plain = evaluate_normal_equations(d, p, o, 2);
      const NormalEquations ne = evaluate_normal_equations(d, p, o, 2, true);
      EXPECT_TRUE(plain.goodness.empty());
      EXPECT_EQ(ne.jtj, plain.jtj);
      EXPECT_EQ(ne.jtr, plain.jtr);
      EXPECT_EQ(ne.cost, plain.cost);
      ASSERT_EQ(ne.goodness.size(), 2 * kGoodnessWidth);
      for (std::size_t c = 0; c < 2; ++c) {
        double sq = 0, sqf = 0, lit = 0, abs_y = 0, nonzero = 0, peak = 0;
        for (std::size_t k = 0; k < data.size(); ++k) {
          const DirectionPair dp = data.direction(k);
          const PhongGeometry g = PhongGeometry::from(dp.wi(), dp.wo());
          const double y = kPi * std::max(g.cos_i, 0.0) * data.value(c)[k];
          const double r = m.eval_y(c, g) - y;
          sq += r * r;
          if (g.cos_i > 0) {
            sqf += (r / (kPi * g.cos_i)) * (r / (kPi * g.cos_i));
            ++lit;
          }
          abs_y += std::abs(y);
          nonzero += y != 0;
          peak += g.cos_r > 0 && std::pow(g.cos_r, m.ns_of(c)) >= 0.5 ? 1 : 0;
        }
        const double* a = ne.goodness.data() + c * kGoodnessWidth;
        EXPECT_NEAR(a[0], sq, 1e-9 * sq) << c;
        EXPECT_NEAR(a[1], sqf, 1e-9 * sqf) << c;
        EXPECT_EQ(a[2], lit) << c;
        EXPECT_NEAR(a[3], abs_y, 1e-12 * abs_y) << c;
        EXPECT_EQ(a[4], nonzero) << c;
        EXPECT_NEAR(a[5], peak, 2) << c;
        EXPECT_GT(peak, 5) << c;
      }
    }
  }
}

// Three channels, linear loss without sigma, shared ns: the pass with the shared basis products
// and the normal equations built from an initialisation profile, against explicit sums of the
// per-residual gradients.
TEST(FitInternals, SharedNsNormalEquationsMatchExplicitSums) {
  const PhongModel truth = test::phong(PhongVariant::Classic, {0.02, 0.01, 0.0}, {0.5, 0.3, 0.2},
                                       {0.4, 0.35, 0.3}, {40});
  const SampleSet data = test::phong_samples(test::random_plan(4000, 17), truth, 0.03, 18, false);
  for (const PhongVariant v : {PhongVariant::Classic, PhongVariant::Normalized}) {
    SCOPED_TRACE(to_string(v));
    FitOptions o;
    o.variant = v;
    PrepareReport rep;
    const PreparedData d = prepare(data, o, 2, rep);
    ASSERT_FALSE(d.raw_f.empty());
    // The coefficients of the profile at ns = 35, as the initialisation hands them over.
    const ProfilePoint pp = evaluate_profile(d, v, 35.0, 2, true);
    ASSERT_EQ(pp.ns_sums.size(), 3 * kNsSums);
    PhongModel m(v, 3, true);
    for (std::size_t c = 0; c < 3; ++c) {
      m.ka[c] = pp.coef[c][0];
      m.kd[c] = pp.coef[c][1];
      m.ks[c] = pp.coef[c][2];
    }
    m.ns[0] = 35.0;
    const std::size_t P = 10;
    std::vector<double> jtj(P * P, 0.0), jtr(P, 0.0);
    double cost = 0;
    for (std::size_t k = 0; k < data.size(); ++k) {
      const DirectionPair dp = data.direction(k);
      const PhongGeometry g = PhongGeometry::from(dp.wi(), dp.wo());
      for (std::size_t c = 0; c < 3; ++c) {
        PhongGradient gr;
        const double r = m.eval_y(c, g, &gr) - kPi * std::max(g.cos_i, 0.0) * data.value(c)[k];
        const double j[4] = {gr.dka, gr.dkd, gr.dks, gr.dns};
        const std::size_t idx[4] = {c, 3 + c, 6 + c, 9};
        for (std::size_t a = 0; a < 4; ++a) {
          jtr[idx[a]] += j[a] * r;
          for (std::size_t b = 0; b < 4; ++b) jtj[idx[a] * P + idx[b]] += j[a] * j[b];
        }
        cost += 0.5 * r * r;
      }
    }
    const NormalEquations pass = evaluate_normal_equations(d, ChannelParams::from(m), o, 2, true);
    const NormalEquations seed = seed_normal_equations(pp, m);
    EXPECT_FALSE(pass.seed);
    EXPECT_TRUE(seed.seed);
    double scale = 0;
    for (double x : jtj) scale = std::max(scale, std::abs(x));
    double gscale = 0;
    for (std::size_t i = 0; i < P; ++i) gscale = std::max(gscale, std::sqrt(jtj[i * P + i] * cost));
    for (const NormalEquations* ne : {&pass, &seed}) {
      ASSERT_EQ(ne->size, P);
      for (std::size_t i = 0; i < P * P; ++i) EXPECT_NEAR(ne->jtj[i], jtj[i], 1e-11 * scale) << i;
      for (std::size_t i = 0; i < P; ++i) EXPECT_NEAR(ne->jtr[i], jtr[i], 1e-9 * gscale) << i;
    }
    EXPECT_NEAR(pass.cost, cost, 1e-12 * cost);
    EXPECT_NEAR(seed.cost, cost, 1e-8 * cost);
  }
}

TEST(FitInternals, InlineExpWithinTwoUlpOfLibm) {
  const CounterRng rng(21, 22);
  for (std::size_t i = 0; i < 200000; ++i) {
    const double x = (i % 2 ? 1400.0 : 2.0) * (rng.uniform(i) - 0.5);
    const double a = exp_bounded(x), b = std::exp(x);
    ASSERT_NEAR(a, b, 2.3e-16 * b) << x;
  }
  EXPECT_EQ(exp_bounded(0.0), 1.0);
  EXPECT_NEAR(exp_bounded(-700.0), std::exp(-700.0), 3e-16 * std::exp(-700.0));
  EXPECT_NEAR(exp_bounded(700.0), std::exp(700.0), 3e-16 * std::exp(700.0));
  // The lobe: zero without one, cos_r^ns otherwise (also for exponents past -700).
  EXPECT_EQ(lobe_of(50.0, kNoLobe), 0.0);
  EXPECT_NEAR(lobe_of(50.0, std::log(0.9)), std::pow(0.9, 50.0), 1e-14 * std::pow(0.9, 50.0));
  EXPECT_GE(lobe_of(1e5, std::log(0.5)), 0.0);
  EXPECT_LT(lobe_of(1e5, std::log(0.5)), 1e-300);
}

}  // namespace
}  // namespace gonio
