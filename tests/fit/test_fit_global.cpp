// Global optimum: on data from other models (two-lobe sums, GGX, a MERL-layout table) the fitted
// cost equals, within 1e-6 relative, the minimum found by an independent dense ns scan with exact
// linear solves. The scan here builds the design matrix and solves each non-negative problem by QR
// on every support, sharing no code with the fitter.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "fit_test_data.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace gonio {
namespace {

struct Scan {
  std::vector<double> ci, cr;         // per sample
  std::vector<Eigen::VectorXd> y, w;  // per channel
  PhongVariant variant = PhongVariant::Classic;

  Scan(const SampleSet& s, PhongVariant v) : variant(v) {
    const std::size_t n = s.size(), C = s.channel_count();
    y.assign(C, Eigen::VectorXd(n));
    w.assign(C, Eigen::VectorXd::Ones(n));
    for (std::size_t k = 0; k < n; ++k) {
      const DirectionPair d = s.direction(k);
      const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
      ci.push_back(std::max(g.cos_i, 0.0));
      cr.push_back(g.cos_r);
      for (std::size_t c = 0; c < C; ++c) {
        y[c](static_cast<Eigen::Index>(k)) = kPi * ci.back() * s.value(c)[k];
        if (s.has_sigma())
          w[c](static_cast<Eigen::Index>(k)) = 1.0 / (kPi * ci.back() * s.sigma(c)[k]);
      }
    }
  }

  // min over x >= 0 of 1/2 |diag(w) (A x - y)|^2 for channel c at exponent ns.
  double channel_cost(std::size_t c, double ns) const {
    const auto n = static_cast<Eigen::Index>(ci.size());
    Eigen::MatrixXd A(n, 3);
    for (Eigen::Index k = 0; k < n; ++k) {
      const double lobe =
          cr[static_cast<std::size_t>(k)] > 0 ? std::pow(cr[static_cast<std::size_t>(k)], ns) : 0.0;
      const double b = variant == PhongVariant::Classic
                           ? lobe
                           : 0.5 * (ns + 2) * lobe * ci[static_cast<std::size_t>(k)];
      A(k, 0) = w[c](k);
      A(k, 1) = w[c](k) * ci[static_cast<std::size_t>(k)];
      A(k, 2) = w[c](k) * b;
    }
    const Eigen::VectorXd yw = y[c].cwiseProduct(w[c]);
    double best = 0.5 * yw.squaredNorm();
    for (int mask = 1; mask < 8; ++mask) {
      std::vector<int> cols;
      for (int j = 0; j < 3; ++j)
        if (mask & (1 << j)) cols.push_back(j);
      Eigen::MatrixXd As(n, static_cast<Eigen::Index>(cols.size()));
      for (std::size_t j = 0; j < cols.size(); ++j)
        As.col(static_cast<Eigen::Index>(j)) = A.col(cols[j]);
      const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(As);
      if (qr.rank() < As.cols()) continue;
      const Eigen::VectorXd x = qr.solve(yw);
      if ((x.array() < 0).any()) continue;
      best = std::min(best, 0.5 * (As * x - yw).squaredNorm());
    }
    return best;
  }

  // Dense log grid of ns in [1, 1e5], then golden-section refinement around the best point.
  template <class F>
  static double minimise(const F& f) {
    constexpr int K = 300;
    std::vector<double> u(K), v(K);
    int best = 0;
    for (int i = 0; i < K; ++i) {
      u[i] = std::log(1e5) * i / (K - 1);
      v[i] = f(std::exp(u[i]));
      if (v[i] < v[best]) best = i;
    }
    double a = u[std::max(best - 1, 0)], b = u[std::min(best + 1, K - 1)];
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    for (int it = 0; it < 80; ++it) {
      const double x1 = b - g * (b - a), x2 = a + g * (b - a);
      if (f(std::exp(x1)) <= f(std::exp(x2)))
        b = x2;
      else
        a = x1;
    }
    return std::min(v[best], f(std::exp(0.5 * (a + b))));
  }

  double shared_minimum() const {
    return minimise([&](double ns) {
      double s = 0;
      for (std::size_t c = 0; c < y.size(); ++c) s += channel_cost(c, ns);
      return s;
    });
  }
  double per_channel_minimum() const {
    double s = 0;
    for (std::size_t c = 0; c < y.size(); ++c)
      s += minimise([&](double ns) { return channel_cost(c, ns); });
    return s;
  }
};

std::vector<DirectionPair> plan_with_peak(std::size_t n, std::uint64_t seed) {
  auto plan = test::random_plan(n, seed);
  const CounterRng rng(seed, stream_id("test.global.peak"));
  for (std::size_t k = 0; k < n / 2; ++k) {
    const double ti = std::acos(rng.uniform(k, 0)) * 0.95, pi = 2 * kPi * rng.uniform(k, 1);
    const double to = std::clamp(ti + 0.15 * rng.normal(k, 1), 0.0, deg_to_rad(89.0));
    plan.push_back({ti, pi, to, std::fmod(pi + kPi + 0.15 * rng.normal(k, 2) + 4 * kPi, 2 * kPi)});
  }
  return plan;
}

SampleSet two_lobe_data(bool sigma) {
  return test::make_samples(
      plan_with_peak(test::scaled(2000), 21), 3,
      [](std::size_t c, const PhongGeometry& g, const DirectionPair&) {
        const double cr = std::max(g.cos_r, 0.0), ci = std::max(g.cos_i, 0.0);
        const double s = 1.0 + 0.3 * static_cast<double>(c);
        return 0.02 + 0.35 * ci / s + 0.2 * s * std::pow(cr, 12) + 0.35 * std::pow(cr, 300);
      },
      0.005, 4, sigma);
}

SampleSet ggx_data(bool sigma) {
  GgxModel m;
  m.kd = {0.4, 0.25, 0.15};
  m.ks = {0.8, 0.8, 0.8};
  m.alpha = {0.12};
  m.f0 = {0.04, 0.05, 0.06};
  const GgxBrdf brdf(m, rgb_channels());
  return test::make_samples(
      plan_with_peak(test::scaled(2000), 22), 3,
      [&](std::size_t c, const PhongGeometry&, const DirectionPair& d) {
        double fr[3];
        brdf.eval(d.wi(), d.wo(), fr);
        return kPi * fr[c] * std::max(std::cos(d.theta_i), 0.0);
      },
      0.005, 5, sigma);
}

// A measured table in the MERL layout: samples at the centres of (theta_h, theta_d, phi_d)
// cells (theta_h on the square-root mapping), stored in single precision, from a GGX material
// with a Fresnel term and a slight per-cell measurement error, as a real table would be read.
SampleSet tabulated_data() {
  GgxModel m;
  m.kd = {0.3, 0.2, 0.1};
  m.ks = {0.9, 0.9, 0.9};
  m.alpha = {0.08};
  m.f0 = {0.05, 0.05, 0.06};
  const GgxBrdf brdf(m, rgb_channels());
  const CounterRng rng(23, stream_id("test.global.table"));
  SampleSet s(rgb_channels(), false);
  std::size_t cell = 0;
  for (int ih = 0; ih < 90; ih += 3)
    for (int id = 0; id < 90; id += 6)
      for (int ip = 0; ip < 180; ip += 12, ++cell) {
        const double u = (ih + 0.5) / 90.0;
        HalfDiff hd;
        hd.theta_h = u * u * kPi / 2;
        hd.theta_d = (id + 0.5) / 90.0 * kPi / 2;
        hd.phi_d = (ip + 0.5) / 180.0 * kPi;
        Vec3 wi, wo;
        from_half_diff(hd, wi, wo);
        if (wi.z() <= 0.01 || wo.z() <= 0.01) continue;
        const DirectionPair d = DirectionPair::from_vectors(wi, wo);
        double fr[3];
        brdf.eval(wi, wo, fr);
        double v[3];
        for (std::size_t c = 0; c < 3; ++c)
          v[c] = static_cast<float>(fr[c] * (1 + 0.01 * rng.normal(cell, c)));
        s.push_back(d, v);
      }
  return s;
}

void expect_global(const SampleSet& data, PhongVariant variant, bool shared) {
  FitOptions o;
  o.variant = variant;
  o.shared_ns = shared;
  o.print_warnings = false;
  const FitResult r = fit_phong(data, o);
  const Scan scan(data, variant);
  const double ref = shared ? scan.shared_minimum() : scan.per_channel_minimum();
  EXPECT_LE(std::abs(r.info.cost - ref), 1e-6 * ref)
      << "fit " << r.info.cost << " scan " << ref << " ns " << r.model.ns[0];
  // The fitter's reported cost is the cost of its parameters.
  EXPECT_NEAR(phong_cost(data, r.model, o), r.info.cost, 1e-12 * r.info.cost);
}

TEST(FitGlobal, TwoLobesClassicShared) {
  expect_global(two_lobe_data(false), PhongVariant::Classic, true);
}
TEST(FitGlobal, TwoLobesNormalizedShared) {
  expect_global(two_lobe_data(false), PhongVariant::Normalized, true);
}
TEST(FitGlobal, TwoLobesPerChannel) {
  expect_global(two_lobe_data(false), PhongVariant::Classic, false);
}
TEST(FitGlobal, GgxSigmaWeighted) {
  expect_global(ggx_data(true), PhongVariant::Classic, true);
}
TEST(FitGlobal, GgxNormalized) {
  expect_global(ggx_data(false), PhongVariant::Normalized, true);
}
TEST(FitGlobal, TabulatedClassic) {
  const SampleSet data = tabulated_data();
  ASSERT_GT(data.size(), 1500u);
  expect_global(data, PhongVariant::Classic, true);
}
TEST(FitGlobal, TabulatedNormalizedPerChannel) {
  expect_global(tabulated_data(), PhongVariant::Normalized, false);
}

}  // namespace
}  // namespace gonio
