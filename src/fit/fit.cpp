// fit_phong: preparation, initialisation, Ceres refinement, uncertainties, goodness of fit and
// the warnings for degenerate data; batch fitting of several data sets.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <initializer_list>
#include <iostream>
#include <limits>
#include <numeric>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"
#include "gonio/fit/fit.hpp"
#include "initialise.hpp"
#include "parallel.hpp"
#include "prepared.hpp"
#include "refine.hpp"

namespace gonio::fit {

using namespace detail;

namespace {

constexpr std::size_t kSubsampleSize = 16384;
constexpr double kInf = std::numeric_limits<double>::infinity();
// A reduced chi-square above this says the model misses the data: for the sample counts of a
// measurement (hundreds and more) one that fits stays within a few tenths of 1.
constexpr double kPoorFitChi2 = 3.0;

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}

std::string channel_label(const std::vector<Channel>& ch, std::size_t c) {
  return c < ch.size() && !ch[c].name.empty() ? ch[c].name : std::to_string(c);
}

PhongModel starting_model(const PhongModel& given, const FitOptions& opts, std::size_t C) {
  if (given.channels() != C)
    throw InvalidOption("initial", "has " + std::to_string(given.channels()) +
                                       " channel(s), the data " + std::to_string(C));
  given.validate();
  PhongModel m(opts.variant, C, opts.shared_ns);
  m.ka = given.ka;
  m.kd = given.kd;
  m.ks = given.ks;
  for (std::size_t k = 0; k < m.ns.size(); ++k) m.ns[k] = given.ns_of(opts.shared_ns ? 0 : k);
  return m;
}

// y of the data in its own units, whatever form the prepared data keeps it in.
double data_y(const PreparedData& d, std::size_t c, std::size_t k) {
  if (d.target.empty()) return d.y_of(c, k);
  const double t = d.target[c][k];
  return d.loss == LossKind::Log ? std::expm1(t) : t * t * t;
}

struct GoodnessPass {
  std::vector<ChannelGoodness> channel;
  ChannelGoodness overall;
  std::vector<std::size_t> peak_samples;  // per channel: samples with cos_r^ns >= 1/2
  double mean_abs_y = 0;
  bool all_zero = true;
};

// Relative-error quantiles use every sample up to this many, else a deterministic uniform
// subsample of about this size (RMSEs always use every sample).
constexpr std::size_t kQuantileSamples = 1 << 17;

// The k-th smallest of v for k = floor(q (size - 1)), for each q of qs (ascending); reorders v.
std::vector<double> quantiles(std::vector<float>& v, std::initializer_list<double> qs) {
  std::vector<double> out;
  std::size_t from = 0;
  for (double q : qs) {
    if (v.empty()) {
      out.push_back(0);
      continue;
    }
    const auto k = static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size() - 1)));
    // Elements before `from` are no larger than v[from - 1] <= the k-th: select among the rest.
    const std::size_t lo = std::min(from, k);
    std::nth_element(v.begin() + static_cast<std::ptrdiff_t>(lo),
                     v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    out.push_back(v[k]);
    from = k + 1;
  }
  return out;
}

// The goodness sums of samples [b, e) into acc (when Sums), and the relative errors of the kept
// samples (y != 0) into rel[c]. NC > 0: the channel count, known at compile time; the parameters
// and the sums then live in local arrays the compiler keeps in registers. The sums are those
// evaluate_normal_equations gives with its goodness (NormalEquations::goodness).
template <std::size_t NC, bool Sums>
void goodness_block(const PreparedData& d, const ChannelParams& p, bool classic, double keep,
                    const CounterRng& rng, std::size_t b, std::size_t e, double* acc,
                    std::vector<float>* rel) {
  constexpr std::size_t W = kGoodnessWidth;
  const std::size_t C = NC > 0 ? NC : d.channels;
  constexpr std::size_t kL = NC > 0 ? NC : 1;
  [[maybe_unused]] double sums[kL * W] = {};
  const ParamView<NC> view(p);
  const double *ka = view.ka, *kd = view.kd, *ks = view.ks, *nsv = view.ns;
  double* a0 = acc;
  if constexpr (NC > 0) a0 = sums;
  const bool shared = p.shared_ns;
  const PhongVariant variant = classic ? PhongVariant::Classic : PhongVariant::Normalized;
  for (std::size_t k = b; k < e; ++k) {
    const bool kept = keep >= 1.0 || rng.uniform(k) < keep;
    if (!Sums && !kept) continue;
    const double ci = d.cos_i[k], lc = d.log_cr[k];
    // One division per sample: f_r = y / (pi cos_i) for every channel.
    const bool lit = ci > 0;
    const double inv_pi_ci = Sums && lit ? 1.0 / (kPi * ci) : 0.0;
    double lobe = shared ? lobe_of(nsv[0], lc) : 0.0;
    for (std::size_t c = 0; c < C; ++c) {
      if (!shared) lobe = lobe_of(nsv[c], lc);
      const double basis = phong_lobe_term(variant, nsv[c], ci, lobe);
      const double ym = phong_value(ka[c], kd[c], ks[c], ci, basis);
      const double y = data_y(d, c, k), r = ym - y;
      if constexpr (Sums) {
        add_goodness(a0 + c * W, r, inv_pi_ci, lit, y, lc * nsv[c]);
      }
      if (y != 0 && kept) rel[c].push_back(static_cast<float>(std::min(std::abs(r / y), 1e30)));
    }
  }
  if constexpr (NC > 0 && Sums)
    for (std::size_t i = 0; i < NC * W; ++i) acc[i] += sums[i];
}

// Goodness of fit of m on d. `sums`, when given, are the goodness sums at m from the last
// normal-equations pass; only the relative errors of the kept samples are then computed here.
GoodnessPass goodness(const PreparedData& d, const PhongModel& m, int threads,
                      const std::vector<double>* sums) {
  const std::size_t C = d.channels, n = d.n;
  const ChannelParams p = ChannelParams::from(m);
  const bool classic = m.variant == PhongVariant::Classic;
  const double keep = n <= kQuantileSamples ? 1.0 : static_cast<double>(kQuantileSamples) / n;
  const CounterRng rng(0x600d, stream_id("fit.goodness"));
  // Per block and channel: relative errors of the kept samples (y != 0), in block order.
  const std::size_t blocks = (n + kBlockSize - 1) / kBlockSize;
  std::vector<std::vector<float>> rel(blocks * C);
  constexpr std::size_t W = kGoodnessWidth;
  const bool have_sums = sums && sums->size() == C * W;
  const std::vector<double> s = reduce_blocks(
      n, have_sums ? 1 : C * W, threads, [&](std::size_t b, std::size_t e, double* acc) {
        std::vector<float>* r = rel.data() + (b / kBlockSize) * C;
        if (keep < 1.0)
          for (std::size_t c = 0; c < C; ++c)
            r[c].reserve(static_cast<std::size_t>(keep * static_cast<double>(e - b) * 1.25) + 16);
        if (have_sums) {
          if (C == 3)
            goodness_block<3, false>(d, p, classic, keep, rng, b, e, acc, r);
          else
            goodness_block<0, false>(d, p, classic, keep, rng, b, e, acc, r);
        } else if (C == 3) {
          goodness_block<3, true>(d, p, classic, keep, rng, b, e, acc, r);
        } else {
          goodness_block<0, true>(d, p, classic, keep, rng, b, e, acc, r);
        }
      });
  const double* sum_data = have_sums ? sums->data() : s.data();
  GoodnessPass out;
  out.channel.resize(C);
  out.peak_samples.resize(C);
  double sq = 0, sqf = 0, nf = 0, abs_y = 0;
  // Relative errors per channel (concatenated in block order) and of all channels together.
  std::vector<std::vector<float>> per(C + 1);
  for (std::size_t c = 0; c < C; ++c) {
    for (std::size_t b = 0; b < blocks; ++b)
      per[c].insert(per[c].end(), rel[b * C + c].begin(), rel[b * C + c].end());
    per[C].insert(per[C].end(), per[c].begin(), per[c].end());
  }
  std::vector<std::vector<double>> q(C + 1);
  parallel_for(C + 1, threads, [&](std::size_t i) { q[i] = quantiles(per[i], {0.5, 0.95}); });
  for (std::size_t c = 0; c < C; ++c) {
    const double* a = sum_data + c * W;
    auto& gc = out.channel[c];
    gc.samples = n;
    gc.rmse_y = std::sqrt(a[0] / static_cast<double>(n));
    gc.rmse_fr = a[2] > 0 ? std::sqrt(a[1] / a[2]) : 0.0;
    out.peak_samples[c] = static_cast<std::size_t>(a[5]);
    if (a[4] > 0) out.all_zero = false;
    sq += a[0];
    sqf += a[1];
    nf += a[2];
    abs_y += a[3];
    gc.median_rel = q[c][0];
    gc.p95_rel = q[c][1];
  }
  out.overall.samples = n;
  out.overall.rmse_y = std::sqrt(sq / static_cast<double>(n * C));
  out.overall.rmse_fr = nf > 0 ? std::sqrt(sqf / nf) : 0.0;
  out.overall.median_rel = q[C][0];
  out.overall.p95_rel = q[C][1];
  out.mean_abs_y = abs_y / static_cast<double>(n * C);
  return out;
}

// Covariance from J'J at the optimum: scale2 (J'J)^-1, or with the gradient covariance M of
// propagated data noise the sandwich (J'J)^-1 M (J'J)^-1. Parameters the data does not
// determine get infinity.
void uncertainty(const NormalEquations& ne, const NormalEquations* meat, double scale2,
                 FitResult& r, std::vector<std::string>& warnings) {
  const std::size_t P = ne.size;
  r.stddev.assign(P, kInf);
  r.correlation.assign(P, std::vector<double>(P, 0.0));
  for (std::size_t i = 0; i < P; ++i) r.correlation[i][i] = 1.0;
  if (!std::isfinite(scale2)) return;
  std::vector<std::size_t> live;
  for (std::size_t i = 0; i < P; ++i)
    if (ne.jtj[i * P + i] > 0 && std::isfinite(ne.jtj[i * P + i])) live.push_back(i);
  const auto L = static_cast<Eigen::Index>(live.size());
  if (L == 0) return;
  Eigen::MatrixXd Hn(L, L);
  Eigen::VectorXd dinv(L);
  for (Eigen::Index a = 0; a < L; ++a) dinv(a) = 1.0 / std::sqrt(ne.jtj[live[a] * P + live[a]]);
  for (Eigen::Index a = 0; a < L; ++a)
    for (Eigen::Index b = 0; b < L; ++b)
      Hn(a, b) = ne.jtj[live[a] * P + live[b]] * dinv(a) * dinv(b);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Hn);
  const Eigen::VectorXd& lam = eig.eigenvalues();
  const Eigen::MatrixXd& V = eig.eigenvectors();
  Eigen::MatrixXd inv = Eigen::MatrixXd::Zero(L, L);
  std::vector<bool> undetermined(static_cast<std::size_t>(L), false);
  bool singular = false;
  for (Eigen::Index k = 0; k < L; ++k) {
    if (lam(k) > 1e-12) {
      inv += V.col(k) * V.col(k).transpose() / lam(k);
    } else {
      singular = true;
      for (Eigen::Index a = 0; a < L; ++a)
        if (std::abs(V(a, k)) > 0.1) undetermined[static_cast<std::size_t>(a)] = true;
    }
  }
  if (singular) {
    std::string names;
    for (Eigen::Index a = 0; a < L; ++a)
      if (undetermined[static_cast<std::size_t>(a)])
        names += (names.empty() ? "" : ", ") + r.parameter_names[live[a]];
    warnings.push_back("the data cannot separate " + names + ": their uncertainty is unbounded");
  }
  if (meat) {
    Eigen::MatrixXd Mn(L, L);
    for (Eigen::Index a = 0; a < L; ++a)
      for (Eigen::Index b = 0; b < L; ++b)
        Mn(a, b) = meat->jtj[live[a] * P + live[b]] * dinv(a) * dinv(b);
    inv = (inv * Mn * inv).eval();
  }
  for (Eigen::Index a = 0; a < L; ++a) {
    if (undetermined[static_cast<std::size_t>(a)]) continue;
    const double var = inv(a, a) * dinv(a) * dinv(a) * scale2;
    r.stddev[live[a]] = std::sqrt(std::max(var, 0.0));
    for (Eigen::Index b = 0; b < L; ++b) {
      if (undetermined[static_cast<std::size_t>(b)] || a == b) continue;
      const double c = inv(a, b) / std::sqrt(inv(a, a) * inv(b, b));
      r.correlation[live[a]][live[b]] = std::isfinite(c) ? std::clamp(c, -1.0, 1.0) : 0.0;
    }
  }
}

}  // namespace

FitResult fit_phong(const SampleSet& data, const FitOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  // GONIO_FIT_TRACE=1 prints the time of each phase to stderr.
  static const bool trace = std::getenv("GONIO_FIT_TRACE") != nullptr;
  auto cpu_now = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  auto phase = [&, last = t0, last_cpu = trace ? cpu_now() : 0.0](const char* name) mutable {
    if (!trace) return;
    const auto t = std::chrono::steady_clock::now();
    const double c = cpu_now();
    std::cerr << "fit phase " << name << ": "
              << std::chrono::duration<double, std::milli>(t - last).count() << " ms wall, "
              << 1e3 * (c - last_cpu) << " ms cpu\n";
    last = t;
    last_cpu = c;
  };
  const int threads = resolve_threads(opts.threads);
  PrepareReport report;
  const PreparedData full = prepare(data, opts, threads, report);
  const std::size_t C = full.channels, n = full.n;
  phase("prepare");
  std::vector<std::string> warnings;
  if (report.excluded_sigma > 0)
    warnings.push_back(std::to_string(report.excluded_sigma) +
                       " sample(s) have zero sigma_y (sigma = 0 or theta_i = 90 deg) and were "
                       "not used by the sigma-weighted loss");

  PhongModel start;
  std::optional<NormalEquations> seed;
  if (opts.initial) {
    start = starting_model(*opts.initial, opts, C);
  } else {
    const PreparedData sub = subsample(full, kSubsampleSize, threads);
    phase("subsample");
    start = initial_model(sub, &full, opts, threads, &seed);
    phase("initialise");
    const bool nonlinear = full.loss != LossKind::Linear || opts.robust.has_value();
    if (nonlinear && sub.n < full.n) {
      start = refine(sub, start, opts, threads).model;
      seed.reset();
    }
  }
  // The initialisation's last profile on the full data may already give the Gauss-Newton
  // quantities at the start: the refinement then begins without a pass.
  const RefineResult rr = refine(full, start, opts, threads, seed ? &*seed : nullptr);
  phase("refine");
  FitResult r;
  r.model = rr.model;
  r.channels = data.channels();
  for (const auto& p : r.model.parameters(r.channels, opts.ns_min, opts.ns_max))
    r.parameter_names.push_back(p.name);
  const ChannelParams cp = ChannelParams::from(r.model);
  const NormalEquations ne =
      rr.at_solution ? *rr.at_solution
                     : evaluate_normal_equations(full, cp, opts, threads, /*with_goodness=*/true);
  if (!std::isfinite(ne.cost)) throw Error("fit failed: the cost at the optimum is not finite");
  for (double v : r.model.to_vector())
    if (!std::isfinite(v)) throw Error("fit failed: a parameter is not finite");

  const std::size_t P = ne.size, m = n * C;
  const bool sigma_weighted = !full.weight.empty();
  double scale2 = 1.0;
  if (!sigma_weighted) scale2 = m > P ? 2.0 * ne.cost / static_cast<double>(m - P) : kInf;
  if (m <= P)
    warnings.push_back("only " + std::to_string(m) + " residual(s) for " + std::to_string(P) +
                       " parameters: the fit is underdetermined and its uncertainty unknown");
  // Residuals in units of sigma (the plain sigma-weighted loss): their mean square should be
  // near 1 when the model describes the data; far above it, the model misses the material.
  if (sigma_weighted && !opts.robust && m > P) {
    const double reduced_chi2 = 2.0 * ne.cost / static_cast<double>(m - P);
    r.info.extra["reduced_chi_square"] = reduced_chi2;
    if (reduced_chi2 > kPoorFitChi2)
      warnings.push_back("the model misses the data by more than its sigma (reduced chi-square " +
                         fmt(reduced_chi2) +
                         ", about 1 expected): it does not describe this material well, and the "
                         "uncertainties, which assume it does, are too small");
  }
  // Losses that do not weight by sigma (log, cbrt) on data with sigma: the sandwich covariance
  // with the noise each residual inherits from sigma, since that noise varies from sample to
  // sample and a single residual variance would misstate it.
  std::optional<NormalEquations> meat;
  if (!full.noise.empty()) {
    meat = evaluate_gradient_covariance(full, cp, opts, threads);
    scale2 = 1.0;
  }
  uncertainty(ne, meat ? &*meat : nullptr, m > P || sigma_weighted || meat ? scale2 : kInf, r,
              warnings);

  phase("covariance");
  const GoodnessPass gp =
      goodness(full, r.model, threads, ne.goodness.empty() ? nullptr : &ne.goodness);
  phase("goodness");
  r.goodness = gp.channel;
  r.overall = gp.overall;

  // Degenerate-data warnings.
  if (gp.all_zero) warnings.push_back("every data value is zero: the fitted model is zero");
  const double tiny_ks = 1e-6 * std::max(gp.mean_abs_y, 1e-300);
  std::vector<bool> no_lobe(C);
  // A lobe counts when ks is clearly above 0: above a tiny fraction of the data, and (where its
  // stddev is known) more than kLobeSigmas stddevs. Noise alone, fitted with a free ns, gives
  // lobes of a few stddevs; ns of such a lobe is not determined by the data, whatever the
  // linearisation at the optimum says.
  constexpr double kLobeSigmas = 3;
  for (std::size_t c = 0; c < C; ++c) {
    const double ks = r.model.ks[c], sd = r.stddev_ks(c);
    no_lobe[c] = !(ks > tiny_ks) || (std::isfinite(sd) && !(ks > kLobeSigmas * sd));
  }
  const bool any_lobe = std::find(no_lobe.begin(), no_lobe.end(), false) != no_lobe.end();
  if (!gp.all_zero) {
    if (!any_lobe) {
      warnings.push_back(
          "no specular lobe (ks = 0 within 3 stddev in every channel): ns is undetermined");
    } else {
      for (std::size_t c = 0; c < C; ++c)
        if (no_lobe[c] && (C > 1))
          warnings.push_back("channel " + channel_label(r.channels, c) +
                             ": no specular lobe (ks = 0 within 3 stddev)" +
                             (r.model.shared_ns() ? std::string() : ": its ns is undetermined"));
    }
  }
  for (std::size_t c = 0, warned = 0; c < C; ++c) {
    if (no_lobe[c] || gp.all_zero) continue;
    // With a shared ns every channel has the same peak samples: one warning.
    if (gp.peak_samples[c] < 3 && !(r.model.shared_ns() && warned++ > 0))
      warnings.push_back(
          (r.model.shared_ns() ? std::string() : "channel " + channel_label(r.channels, c) + ": ") +
          "only " + std::to_string(gp.peak_samples[c]) +
          " sample(s) lie inside the specular peak (cos_r^ns >= 1/2): ks and ns "
          "are poorly determined");
  }
  for (std::size_t k = 0; k < r.model.ns.size(); ++k) {
    const bool lobe = r.model.shared_ns() ? any_lobe : !no_lobe[k];
    if (!lobe || gp.all_zero) continue;
    const std::string who = r.model.shared_ns() ? "ns" : "ns[" + channel_label(r.channels, k) + "]";
    if (opts.ns_max > opts.ns_min && r.model.ns[k] >= opts.ns_max * (1 - 1e-9))
      warnings.push_back(who + " reached its upper bound " + fmt(opts.ns_max));
    else if (opts.ns_max > opts.ns_min && r.model.ns[k] <= opts.ns_min * (1 + 1e-9))
      warnings.push_back(who + " reached its lower bound " + fmt(opts.ns_min));
  }
  // Without a lobe (ks ~ 0 in every channel that uses it) ns changes the model by nothing the
  // data can see: its uncertainty is unbounded, whatever a vanishing Jacobian column suggests.
  for (std::size_t k = 0; k < r.model.ns.size(); ++k) {
    const bool lobe = r.model.shared_ns() ? any_lobe : !no_lobe[k];
    if (lobe && !gp.all_zero) continue;
    const std::size_t i = 3 * C + k;
    r.stddev[i] = kInf;
    for (std::size_t j = 0; j < r.correlation.size(); ++j)
      if (j != i) r.correlation[i][j] = r.correlation[j][i] = 0.0;
  }
  if (!rr.converged) warnings.push_back("the optimiser did not converge: " + rr.message);

  r.info.loss = opts.loss;
  r.info.cost = ne.cost;
  r.info.rmse_y = gp.overall.rmse_y;
  r.info.samples = n;
  r.info.iterations = rr.iterations;
  r.info.converged = rr.converged;
  r.info.warnings = warnings;
  r.info.extra["variant"] = to_string(opts.variant);
  r.info.extra["ns_mode"] = opts.shared_ns ? "shared" : "per-channel";
  r.info.extra["ns_range"] = {opts.ns_min, opts.ns_max};
  r.info.extra["max_theta_deg"] = opts.max_theta_deg;
  r.info.extra["robust"] = opts.robust ? nlohmann::json(to_string(*opts.robust)) : nlohmann::json();
  r.info.extra["sigma_weighted"] = sigma_weighted;
  r.info.extra["stddev_from"] = sigma_weighted ? "sigma"
                                : meat         ? "sigma propagated through the loss"
                                               : "residual variance";
  r.info.extra["excluded_samples"] = report.excluded_theta + report.excluded_sigma;
  if (opts.print_warnings)
    for (const auto& w : warnings) std::cerr << "gonio fit: warning: " << w << "\n";
  r.info.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

double phong_cost(const SampleSet& data, const PhongModel& model, const FitOptions& opts) {
  PrepareReport report;
  const int threads = resolve_threads(opts.threads);
  const PreparedData d = prepare(data, opts, threads, report);
  if (model.channels() != d.channels)
    throw InvalidOption("model", "has " + std::to_string(model.channels()) +
                                     " channel(s), the data " + std::to_string(d.channels));
  return evaluate_cost(d, ChannelParams::from(model), opts, threads);
}

PhongModel initial_phong(const SampleSet& data, const FitOptions& opts) {
  PrepareReport report;
  const int threads = resolve_threads(opts.threads);
  const PreparedData full = prepare(data, opts, threads, report);
  const PreparedData sub = subsample(full, kSubsampleSize, threads);
  return initial_model(sub, &full, opts, threads, nullptr);
}

void fit_phong_batch(std::size_t count, const std::function<SampleSet(std::size_t)>& load,
                     const FitOptions& opts,
                     const std::function<void(std::size_t, FitResult*, const std::string&)>& done,
                     int threads) {
  opts.validate();  // once, before any data set is loaded
  FitOptions one = opts;
  one.threads = 1;
  parallel_for(count, resolve_threads(threads), [&](std::size_t i) {
    FitResult result;
    std::string error;
    try {
      result = fit_phong(load(i), one);
    } catch (const std::exception& e) {
      error = e.what();
    }
    done(i, error.empty() ? &result : nullptr, error);
  });
}

}  // namespace gonio::fit
