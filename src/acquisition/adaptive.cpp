// The adaptive plan: a coarse pass, then batches chosen where the Phong fit's predictive variance
// (J Sigma J^T relative to the expected noise) is largest, greedily with a rank-one covariance
// update after each pick, part of each batch near the specular peak.
#include "gonio/acquisition/adaptive.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"

namespace gonio::acquisition {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::size_t parse_size(const std::string& text, std::string_view spec, const char* what,
                       std::size_t lo, std::size_t hi) {
  std::size_t v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || v < lo || v > hi)
    throw InvalidOption("plan_spec", "'" + std::string(spec) + "': " + what +
                                         " must be a whole number in [" + std::to_string(lo) +
                                         ", " + std::to_string(hi) + "], got '" + text + "'");
  return v;
}

bool within(const DirectionPair& d, double max_theta) {
  return d.theta_i <= max_theta && d.theta_o <= max_theta;
}

// A unit vector at angle `alpha` from `axis`, at azimuth `beta` around it.
Vec3 around(const Vec3& axis, double alpha, double beta) {
  const Vec3 t =
      (std::abs(axis.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).cross(axis).normalized();
  const Vec3 b = axis.cross(t);
  return (std::cos(alpha) * axis + std::sin(alpha) * (std::cos(beta) * t + std::sin(beta) * b))
      .normalized();
}

// Rows of dy/dparameter for each channel at a geometry (flat order of PhongModel::to_vector).
MatrixXd jacobian(const PhongModel& m, const DirectionPair& d, VectorXd* y = nullptr) {
  const std::size_t nc = m.channels(), np = m.parameter_count();
  MatrixXd j = MatrixXd::Zero(static_cast<Eigen::Index>(nc), static_cast<Eigen::Index>(np));
  if (y) y->resize(static_cast<Eigen::Index>(nc));
  const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
  for (std::size_t c = 0; c < nc; ++c) {
    PhongGradient grad;
    const double v = m.eval_y(c, g, &grad);
    const auto row = static_cast<Eigen::Index>(c);
    j(row, static_cast<Eigen::Index>(c)) = grad.dka;
    j(row, static_cast<Eigen::Index>(nc + c)) = grad.dkd;
    j(row, static_cast<Eigen::Index>(2 * nc + c)) = grad.dks;
    j(row, static_cast<Eigen::Index>(3 * nc + (m.shared_ns() ? 0 : c))) = grad.dns;
    if (y) (*y)(row) = v;
  }
  return j;
}

// Expected 1-sigma noise of y: relative to the value, with a small floor.
double noise_sigma(double y, double rel_noise, double floor) {
  return rel_noise * std::abs(y) + floor;
}

double model_scale(const PhongModel& m) {
  double s = 0;
  for (std::size_t c = 0; c < m.channels(); ++c) s = std::max(s, m.ka[c] + m.kd[c] + m.ks[c]);
  return s > 0 ? s : 1.0;
}

// Parameter covariance from the Fisher information of measured points under a model.
MatrixXd fisher_covariance(const PhongModel& m, const std::vector<DirectionPair>& pts,
                           double rel_noise) {
  const auto np = static_cast<Eigen::Index>(m.parameter_count());
  MatrixXd info = MatrixXd::Zero(np, np);
  const double floor = 1e-3 * model_scale(m);
  for (const auto& d : pts) {
    VectorXd y;
    const MatrixXd j = jacobian(m, d, &y);
    for (Eigen::Index c = 0; c < j.rows(); ++c) {
      const double s = noise_sigma(y(c), rel_noise, floor);
      info += j.row(c).transpose() * j.row(c) / (s * s);
    }
  }
  // A weak prior keeps unidentified directions finite.
  const std::vector<double> p = m.to_vector();
  for (Eigen::Index i = 0; i < np; ++i) {
    const double scale = std::max(1.0, std::abs(p[static_cast<std::size_t>(i)]));
    info(i, i) += 1e-6 / (scale * scale);
  }
  return info.ldlt().solve(MatrixXd::Identity(np, np));
}

MatrixXd to_matrix(const std::vector<std::vector<double>>& v) {
  const auto n = static_cast<Eigen::Index>(v.size());
  MatrixXd m(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      m(i, j) = v[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  return m;
}

// Covariance of a fit: stddev_i stddev_j correlation_ij; undetermined parameters (infinite or
// missing stddev) get a broad but finite variance.
MatrixXd fit_covariance(const fit::FitResult& fit) {
  const std::vector<double> p = fit.model.to_vector();
  const auto n = static_cast<Eigen::Index>(p.size());
  MatrixXd cov = MatrixXd::Zero(n, n);
  std::vector<double> sd(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double broad = std::max(1.0, std::abs(p[i]));
    sd[i] = (i < fit.stddev.size() && std::isfinite(fit.stddev[i])) ? fit.stddev[i] : broad;
  }
  const bool has_corr = fit.correlation.size() == p.size();
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      const auto a = static_cast<std::size_t>(i), b = static_cast<std::size_t>(j);
      double r = i == j ? 1.0 : 0.0;
      if (has_corr && fit.correlation[a].size() == p.size() && std::isfinite(fit.correlation[a][b]))
        r = i == j ? 1.0 : fit.correlation[a][b];
      cov(i, j) = sd[a] * sd[b] * r;
    }
  return cov;
}

std::vector<std::vector<double>> to_nested(const MatrixXd& m) {
  std::vector<std::vector<double>> out(static_cast<std::size_t>(m.rows()),
                                       std::vector<double>(static_cast<std::size_t>(m.cols())));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      out[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = m(i, j);
  return out;
}

}  // namespace

AdaptiveOptions parse_adaptive_spec(std::string_view spec, std::uint64_t seed) {
  AdaptiveOptions o;
  o.seed = seed;
  if (spec.substr(0, 9) != "adaptive:")
    throw InvalidOption("plan_spec", "'" + std::string(spec) + "' is not adaptive:N");
  std::string_view rest = spec.substr(9);
  bool first = true;
  while (true) {
    const auto comma = rest.find(',');
    const std::string item(rest.substr(0, comma));
    if (item.empty())
      throw InvalidOption("plan_spec", "'" + std::string(spec) + "' has an empty argument");
    if (first) {
      o.budget = parse_size(item, spec, "N", 1, 1'000'000);
      first = false;
    } else {
      const auto eq = item.find('=');
      if (eq == std::string::npos)
        throw InvalidOption("plan_spec", "'" + std::string(spec) +
                                             "': expected key=value after N, got '" + item + "'");
      const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
      if (key == "coarse") {
        o.coarse = parse_size(value, spec, "coarse", 1, 1'000'000);
      } else if (key == "batch") {
        o.batch = parse_size(value, spec, "batch", 1, 1'000'000);
      } else if (key == "candidates") {
        o.candidates = parse_size(value, spec, "candidates", 10, 1'000'000);
      } else if (key == "seed") {
        o.seed = parse_size(value, spec, "seed", 0, std::numeric_limits<std::size_t>::max());
      } else if (key == "max_theta") {
        double v = 0;
        const auto r = std::from_chars(value.data(), value.data() + value.size(), v);
        if (r.ec != std::errc() || r.ptr != value.data() + value.size() || !(v > 5 && v <= 90))
          throw InvalidOption("plan_spec",
                              "'" + std::string(spec) + "': max_theta must be in (5, 90]");
        o.max_theta_deg = v;
      } else if (key == "variant") {
        try {
          o.variant = parse_phong_variant(value);
        } catch (const Error&) {
          throw InvalidOption("plan_spec",
                              "'" + std::string(spec) + "': variant must be classic or normalized");
        }
      } else {
        throw InvalidOption("plan_spec",
                            "'" + std::string(spec) + "': unknown option '" + key +
                                "' (known: coarse, batch, candidates, seed, max_theta, variant)");
      }
    }
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  if (o.coarse > o.budget)
    throw InvalidOption("plan_spec", "'" + std::string(spec) + "': coarse must not exceed N");
  return o;
}

void AdaptiveOptions::validate() const {
  if (budget == 0) throw InvalidOption("budget", "must be positive");
  if (!(max_theta_deg > 5 && max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg", "must be in (5, 90] degrees");
  if (!(specular_share >= 0 && specular_share <= 1))
    throw InvalidOption("specular_share", "must be in [0, 1]");
}

AdaptivePlanner::AdaptivePlanner(Rig rig, AdaptiveOptions options)
    : rig_(std::move(rig)), options_(options) {
  options_.validate();
  if (options_.coarse == 0)
    options_.coarse = std::min(options_.budget, std::max<std::size_t>(12, options_.budget * 2 / 5));
  options_.coarse = std::min(options_.coarse, options_.budget);
  if (options_.batch == 0) options_.batch = std::max<std::size_t>(4, options_.budget / 20);
}

std::vector<DirectionPair> AdaptivePlanner::coarse_pass() const {
  const double max_theta = deg_to_rad(options_.max_theta_deg);
  const std::size_t n = options_.coarse;
  std::vector<DirectionPair> out;
  auto reachable = [&](const DirectionPair& d) {
    return within(d, max_theta + 1e-12) && solve(rig_, d).angles.has_value();
  };
  // The specular ridge (cos_r = 1) at evenly spaced incidence angles, so the peak is seen
  // whatever its width.
  const std::size_t ridge = std::max<std::size_t>(1, n / 3);
  const double lo = deg_to_rad(rig_.source.min_detector_separation_deg / 2 + 2.0);
  for (std::size_t k = 0; k < ridge; ++k) {
    const double t =
        lo + (max_theta - lo) * (static_cast<double>(k) + 0.5) / static_cast<double>(ridge);
    const DirectionPair d{t, 0.0, t, kPi};
    if (reachable(d)) out.push_back(d);
  }
  // The rest spread over (cos_i, cos_o, cos_r) by farthest-point sampling of random candidates.
  const CounterRng rng(options_.seed, stream_id("adaptive.coarse"));
  const double cmin = std::cos(max_theta);
  std::vector<DirectionPair> pool;
  std::vector<Vec3> feat;
  for (std::uint64_t k = 0; pool.size() < 20 * n + 200 && k < 200 * n + 20000; ++k) {
    DirectionPair d;
    d.theta_i = std::acos(1.0 - rng.uniform(k, 0) * (1.0 - cmin));
    d.phi_i = 0.0;
    d.theta_o = std::acos(1.0 - rng.uniform(k, 1) * (1.0 - cmin));
    d.phi_o = 2.0 * kPi * rng.uniform(k, 2);
    if (!reachable(d)) continue;
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    pool.push_back(d);
    feat.emplace_back(g.cos_i, d.wo().z(), g.cos_r);
  }
  std::vector<Vec3> chosen;
  for (const auto& d : out) {
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    chosen.emplace_back(g.cos_i, d.wo().z(), g.cos_r);
  }
  std::vector<double> dist(pool.size(), std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < pool.size(); ++i)
    for (const auto& c : chosen) dist[i] = std::min(dist[i], (feat[i] - c).squaredNorm());
  while (out.size() < n && !pool.empty()) {
    const std::size_t best =
        static_cast<std::size_t>(std::max_element(dist.begin(), dist.end()) - dist.begin());
    if (dist[best] <= 0) break;
    out.push_back(pool[best]);
    for (std::size_t i = 0; i < pool.size(); ++i)
      dist[i] = std::min(dist[i], (feat[i] - feat[best]).squaredNorm());
  }
  return out;
}

std::vector<DirectionPair> AdaptivePlanner::refine(
    const PhongModel& model, const std::vector<std::vector<double>>& covariance,
    const std::vector<DirectionPair>& already, double rel_noise, std::size_t count,
    std::uint64_t round) const {
  std::vector<DirectionPair> out;
  if (count == 0) return out;
  const double max_theta = deg_to_rad(options_.max_theta_deg);
  const double cmin = std::cos(max_theta);
  const CounterRng rng(options_.seed, stream_id("adaptive.refine") + round);
  auto ok = [&](const DirectionPair& d) {
    return within(d, max_theta + 1e-12) && solve(rig_, d).angles.has_value();
  };

  // Candidates: spread over the hemispheres, and around the specular direction within a few
  // half-widths of the current lobe.
  std::vector<DirectionPair> spread, peak;
  const std::uint64_t m = options_.candidates;
  for (std::uint64_t k = 0; k < m; ++k) {
    DirectionPair d;
    d.theta_i = std::acos(1.0 - rng.uniform(k, 0) * (1.0 - cmin));
    d.theta_o = std::acos(1.0 - rng.uniform(k, 1) * (1.0 - cmin));
    d.phi_o = 2.0 * kPi * rng.uniform(k, 2);
    if (ok(d)) spread.push_back(d);
  }
  double ns = 0;
  for (double v : model.ns) ns = std::max(ns, v);
  ns = std::max(ns, 1.0);
  const double half_width = std::acos(std::pow(0.5, 1.0 / ns));
  const double reach = std::min(kPi / 3, 3.0 * half_width);
  for (std::uint64_t k = 0; k < m; ++k) {
    const double ti = std::acos(1.0 - rng.uniform(k, 4) * (1.0 - cmin));
    const Vec3 wi = spherical_to_cartesian(ti, 0.0);
    const Vec3 wo =
        around(mirror(wi), reach * std::sqrt(rng.uniform(k, 5)), 2 * kPi * rng.uniform(k, 6));
    if (wo.z() <= 0) continue;
    const DirectionPair d = DirectionPair::from_vectors(wi, wo);
    if (ok(d)) peak.push_back(d);
  }

  MatrixXd cov = to_matrix(covariance);
  const double floor = 1e-3 * model_scale(model);
  struct Cand {
    DirectionPair d;
    MatrixXd j;  // channels x parameters, rows scaled by 1 / sigma
    bool peak;
    bool used = false;
  };
  std::vector<Cand> cands;
  cands.reserve(spread.size() + peak.size());
  auto add = [&](const DirectionPair& d, bool is_peak) {
    VectorXd y;
    MatrixXd j = jacobian(model, d, &y);
    for (Eigen::Index c = 0; c < j.rows(); ++c) j.row(c) /= noise_sigma(y(c), rel_noise, floor);
    cands.push_back({d, std::move(j), is_peak});
  };
  for (const auto& d : spread) add(d, false);
  for (const auto& d : peak) add(d, true);
  (void)already;

  const auto peak_quota =
      static_cast<std::size_t>(std::lround(options_.specular_share * static_cast<double>(count)));
  for (std::size_t pick = 0; pick < count; ++pick) {
    const bool want_peak = pick < peak_quota;
    double best = -1;
    std::size_t best_i = cands.size();
    for (std::size_t i = 0; i < cands.size(); ++i) {
      if (cands[i].used || (want_peak && !cands[i].peak)) continue;
      // Predictive variance relative to the noise, summed over channels.
      const double score = (cands[i].j * cov * cands[i].j.transpose()).trace();
      if (score > best) {
        best = score;
        best_i = i;
      }
    }
    if (best_i == cands.size()) break;
    Cand& c = cands[best_i];
    c.used = true;
    out.push_back(c.d);
    // Information of the pick: Sigma <- Sigma - Sigma J^T (I + J Sigma J^T)^-1 J Sigma.
    const MatrixXd sj = cov * c.j.transpose();
    const MatrixXd s = MatrixXd::Identity(c.j.rows(), c.j.rows()) + c.j * sj;
    cov -= sj * s.ldlt().solve(sj.transpose());
  }
  return out;
}

std::vector<DirectionPair> AdaptivePlanner::next_batch(const SampleSet& measured) {
  if (proposed_ >= options_.budget) return {};
  std::vector<DirectionPair> batch;
  if (proposed_ == 0) {
    batch = coarse_pass();
  } else {
    const std::size_t count = std::min(options_.batch, options_.budget - proposed_);
    fit::FitOptions fo;
    fo.variant = options_.variant;
    fo.max_theta_deg = 90;
    fo.threads = 1;
    fo.print_warnings = false;
    if (last_fit_) fo.initial = last_fit_->model;
    std::optional<fit::FitResult> fit;
    try {
      if (measured.size() >= 8) fit = fit_phong(measured, fo);
    } catch (const Error&) {
      fit.reset();
    }
    if (fit) {
      last_fit_ = fit;
      const double rel = std::clamp(1.4826 * fit->overall.median_rel, 1e-3, 0.5);
      batch = refine(fit->model, to_nested(fit_covariance(*fit)), history_, rel, count, ++round_);
    } else {
      // No usable fit yet: a broad prior model gives the geometry.
      PhongModel prior(options_.variant, 1, true);
      prior.ka = {0.01};
      prior.kd = {0.5};
      prior.ks = {0.3};
      prior.ns = {50};
      return next_batch_for_prior(prior, 0.02, count);
    }
  }
  return accept(std::move(batch));
}

std::vector<DirectionPair> AdaptivePlanner::next_batch_for_prior(const PhongModel& prior,
                                                                 double rel_noise,
                                                                 std::size_t count) {
  if (proposed_ >= options_.budget) return {};
  count = std::min(count, options_.budget - proposed_);
  const MatrixXd cov = fisher_covariance(prior, history_, rel_noise);
  return accept(refine(prior, to_nested(cov), history_, rel_noise, count, ++round_));
}

std::vector<DirectionPair> AdaptivePlanner::accept(std::vector<DirectionPair> batch) {
  if (batch.size() > options_.budget - proposed_) batch.resize(options_.budget - proposed_);
  if (batch.empty()) proposed_ = options_.budget;  // nothing reachable left to propose
  proposed_ += batch.size();
  history_.insert(history_.end(), batch.begin(), batch.end());
  return batch;
}

Plan make_adaptive_plan(const AdaptiveOptions& options, const Rig& rig) {
  AdaptivePlanner planner(rig, options);
  const AdaptiveOptions& o = planner.options();
  Plan plan;
  plan.spec = "adaptive:" + std::to_string(o.budget);
  plan.points = planner.next_batch(SampleSet{});
  const std::size_t coarse = plan.points.size();
  // Static refinement: the remaining budget split over prior lobes from broad to sharp, each
  // chosen by predictive variance given everything chosen before.
  const double priors_ns[] = {10.0, 100.0, 1000.0};
  std::size_t remaining = o.budget - std::min(o.budget, coarse);
  for (int p = 0; p < 3 && remaining > 0; ++p) {
    const std::size_t share = p == 2 ? remaining : remaining / static_cast<std::size_t>(3 - p);
    PhongModel prior(o.variant, 1, true);
    prior.ka = {0.01};
    prior.kd = {0.5};
    prior.ks = {0.3};
    prior.ns = {priors_ns[p]};
    const auto more = planner.next_batch_for_prior(prior, 0.01, share);
    plan.points.insert(plan.points.end(), more.begin(), more.end());
    remaining -= share;
  }
  plan.extra["adaptive"] = {{"budget", o.budget},
                            {"coarse", coarse},
                            {"mode", "offline: coarse pass and static refinement"},
                            {"seed", o.seed}};
  return plan;
}

SampleSet run_adaptive(AdaptivePlanner& planner,
                       const std::function<SampleSet(const std::vector<DirectionPair>&)>& measure) {
  SampleSet all;
  bool first = true;
  while (true) {
    const std::vector<DirectionPair> batch = planner.next_batch(all);
    if (batch.empty()) break;
    SampleSet got = measure(batch);
    if (first) {
      all = SampleSet(got.channels(), got.has_sigma());
      all.set_allow_negative(got.allow_negative());
      first = false;
    }
    std::vector<double> v(got.channel_count()), s(got.channel_count());
    for (std::size_t i = 0; i < got.size(); ++i) {
      for (std::size_t c = 0; c < got.channel_count(); ++c) {
        v[c] = got.value(c)[i];
        if (got.has_sigma()) s[c] = got.sigma(c)[i];
      }
      all.push_back(got.direction(i), v,
                    got.has_sigma() ? std::span<const double>(s) : std::span<const double>());
    }
  }
  return all;
}

}  // namespace gonio::acquisition
