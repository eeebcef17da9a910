// Fitting a renderer's model to a source material over a deterministic hemisphere sampling with
// Ceres: the shared engine of every export conversion.
#include "gonio/output/conversion.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <sstream>

#include "gonio/core/error.hpp"

namespace gonio::output {

HemisphereSampling hemisphere_sampling(int nh, int nd, int np) {
  if (nh < 2 || nd < 2 || np < 1 || nh > 512 || nd > 512 || np > 512)
    throw Error("hemisphere sampling size out of range");
  HemisphereSampling s;
  const double min_cos = std::cos(deg_to_rad(80.0));
  for (int i = 0; i < nh; ++i) {
    const double u = (i + 0.5) / nh;
    const double theta_h = u * u * (kPi / 2);
    for (int j = 0; j < nd; ++j) {
      const double theta_d = (j + 0.5) / nd * (kPi / 2);
      for (int k = 0; k < np; ++k) {
        const double phi_d = (k + 0.5) / np * kPi;
        Vec3 wi, wo;
        from_half_diff({theta_h, 0.0, theta_d, phi_d}, wi, wo);
        if (wi.z() < min_cos || wo.z() < min_cos) continue;
        s.wi.push_back(wi);
        s.wo.push_back(wo);
      }
    }
  }
  return s;
}

namespace {

// y = pi f_r cos_i for every sample and channel, sample-major.
std::vector<double> source_values(const Brdf& src, const HemisphereSampling& s) {
  const std::size_t nc = src.channels().size();
  std::vector<double> y(s.size() * nc);
  std::vector<double> fr(nc);
  for (std::size_t i = 0; i < s.size(); ++i) {
    src.eval(s.wi[i], s.wo[i], fr);
    for (std::size_t c = 0; c < nc; ++c) y[i * nc + c] = kPi * fr[c] * s.wi[i].z();
  }
  return y;
}

// Evaluates the target's y for every sample and channel from a parameter vector.
using TargetEval = std::function<void(const double* p, std::vector<double>& y)>;

struct ResidualFunctor {
  const TargetEval* eval;
  const std::vector<double>* y_source;
  const std::vector<double>* weight;  // per residual
  mutable std::vector<double> y;
  bool operator()(double const* const* params, double* residuals) const {
    (*eval)(params[0], y);
    for (std::size_t k = 0; k < y.size(); ++k) {
      const double r = (y[k] - (*y_source)[k]) * (*weight)[k];
      if (!std::isfinite(r)) return false;
      residuals[k] = r;
    }
    return true;
  }
};

struct FitOutcome {
  std::vector<double> params;
  double cost = 0;
  int iterations = 0;
  bool converged = false;
};

FitOutcome run_fit(const TargetEval& eval, const std::vector<double>& y_source,
                   const std::vector<double>& weight, std::vector<double> p0,
                   const std::vector<double>& lower, const std::vector<double>& upper,
                   int max_iterations) {
  ceres::Problem problem;
  auto* functor = new ResidualFunctor{&eval, &y_source, &weight, {}};
  auto* cost = new ceres::DynamicNumericDiffCostFunction<ResidualFunctor, ceres::CENTRAL>(functor);
  cost->AddParameterBlock(static_cast<int>(p0.size()));
  cost->SetNumResiduals(static_cast<int>(y_source.size()));
  problem.AddResidualBlock(cost, nullptr, p0.data());
  for (std::size_t k = 0; k < p0.size(); ++k) {
    p0[k] = std::clamp(p0[k], lower[k], upper[k]);
    problem.SetParameterLowerBound(p0.data(), static_cast<int>(k), lower[k]);
    problem.SetParameterUpperBound(p0.data(), static_cast<int>(k), upper[k]);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  options.logging_type = ceres::SILENT;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  FitOutcome out;
  out.params = p0;
  out.cost = summary.final_cost;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  return out;
}

// Residual weights 1 / rms(y_source of channel c), so that each channel counts equally.
std::vector<double> channel_weights(const std::vector<double>& y, std::size_t nc) {
  std::vector<double> ss(nc, 0.0);
  const std::size_t n = y.size() / nc;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t c = 0; c < nc; ++c) ss[c] += y[i * nc + c] * y[i * nc + c];
  std::vector<double> w(y.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t c = 0; c < nc; ++c) {
      const double rms = std::sqrt(ss[c] / static_cast<double>(n));
      w[i * nc + c] = rms > 0 ? 1.0 / rms : 1.0;
    }
  return w;
}

double rms_relative_of(const std::vector<double>& y_src, const std::vector<double>& y_fit) {
  double num = 0, den = 0;
  for (std::size_t k = 0; k < y_src.size(); ++k) {
    num += (y_fit[k] - y_src[k]) * (y_fit[k] - y_src[k]);
    den += y_src[k] * y_src[k];
  }
  return den > 0 ? std::sqrt(num / den) : std::sqrt(num);
}

// Per-channel diffuse estimate: mean of y / cos_i over the samples far from the specular peak.
std::vector<double> diffuse_guess(const std::vector<double>& y, const HemisphereSampling& s,
                                  std::size_t nc) {
  std::vector<double> sum(nc, 0.0);
  std::size_t count = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 h = (s.wi[i] + s.wo[i]).normalized();
    if (h.z() > std::cos(deg_to_rad(40.0))) continue;
    ++count;
    for (std::size_t c = 0; c < nc; ++c) sum[c] += y[i * nc + c] / s.wi[i].z();
  }
  for (double& v : sum) v = count ? std::max(0.0, v / static_cast<double>(count)) : 0.5;
  return sum;
}

std::string describe(const Brdf& b) {
  if (const auto* p = dynamic_cast<const PhongBrdf*>(&b))
    return "phong " + to_string(p->model().variant);
  return b.name();
}

}  // namespace

double relative_rms(const Brdf& a, const Brdf& b, const HemisphereSampling& s) {
  if (a.channels().size() != b.channels().size())
    throw Error("cannot compare materials with different channel counts");
  return rms_relative_of(source_values(a, s), source_values(b, s));
}

nlohmann::json ConversionReport::to_json() const {
  nlohmann::json j = {{"source", source},       {"target", target},
                      {"exact", exact},         {"rms_relative", rms_relative},
                      {"samples", samples},     {"iterations", iterations},
                      {"converged", converged}, {"seconds", seconds}};
  if (!note.empty()) j["note"] = note;
  return j;
}

std::string ConversionReport::summary() const {
  std::ostringstream os;
  os << source << " -> " << target << ": ";
  if (exact) {
    os << "exact (no fit)";
  } else {
    os.precision(3);
    os << "fitted over " << samples << " hemisphere samples, RMS relative error "
       << rms_relative * 100 << "% (" << iterations << " iterations"
       << (converged ? "" : ", not converged") << ")";
  }
  if (!note.empty()) os << "; " << note;
  return os.str();
}

BrdfPtr without_ambient(const BrdfPtr& source) {
  if (const auto* p = dynamic_cast<const PhongBrdf*>(source.get())) {
    PhongModel m = p->model();
    bool any = false;
    for (double& v : m.ka) {
      any = any || v != 0;
      v = 0;
    }
    if (any) return std::make_shared<PhongBrdf>(m, p->channels());
  }
  return source;
}

PhongModel fit_phong_to(const Brdf& source, PhongVariant variant, bool shared_ns,
                        ConversionReport& report, const ConversionOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t nc = source.channels().size();
  const HemisphereSampling s = hemisphere_sampling(opts.n_theta_h, opts.n_theta_d, opts.n_phi_d);
  const std::vector<double> y_src = source_values(source, s);
  const std::vector<double> w = channel_weights(y_src, nc);
  std::vector<PhongGeometry> geo(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) geo[i] = PhongGeometry::from(s.wi[i], s.wo[i]);

  const std::size_t nn = shared_ns ? 1 : nc;
  // p = [kd..., ks..., ns...]
  const TargetEval eval = [&](const double* p, std::vector<double>& y) {
    y.resize(s.size() * nc);
    for (std::size_t i = 0; i < s.size(); ++i)
      for (std::size_t c = 0; c < nc; ++c)
        y[i * nc + c] =
            phong_y(variant, 0.0, p[c], p[nc + c], p[2 * nc + (shared_ns ? 0 : c)], geo[i]);
  };

  // Starting points: the source's own exponent when it is Phong, else one from the GGX alpha
  // (Walter et al.'s 2 / alpha^2 - 2), else a few spread values.
  std::vector<double> ns_starts = {10.0, 50.0, 250.0};
  if (const auto* ph = dynamic_cast<const PhongBrdf*>(&source)) {
    const double n0 = ph->model().ns_of(0);
    ns_starts = {n0, 0.5 * n0, 2.0 * n0};
  } else if (const auto* gg = dynamic_cast<const GgxBrdf*>(&source)) {
    const double a = gg->model().alpha_of(0);
    const double n0 = std::max(1.0, 2.0 / (a * a) - 2.0);
    ns_starts = {n0, 0.5 * n0, 2.0 * n0};
  }
  const std::vector<double> kd0 = diffuse_guess(y_src, s, nc);
  std::vector<double> lower(2 * nc + nn, 0.0), upper(2 * nc + nn, 1e3);
  for (std::size_t k = 0; k < nn; ++k) {
    lower[2 * nc + k] = 0.5;
    upper[2 * nc + k] = 1e5;
  }
  FitOutcome best;
  best.cost = HUGE_VAL;
  int total_iterations = 0;
  for (double n0 : ns_starts) {
    std::vector<double> p0(2 * nc + nn);
    for (std::size_t c = 0; c < nc; ++c) {
      p0[c] = kd0[c];
      // Peak of the source over the sampling minus the diffuse part, over the lobe's peak value.
      double peak = 0;
      for (std::size_t i = 0; i < s.size(); ++i)
        peak = std::max(peak, y_src[i * nc + c] - kd0[c] * std::max(0.0, geo[i].cos_i));
      const double lobe_max = variant == PhongVariant::Classic ? 1.0 : 0.5 * (n0 + 2.0);
      p0[nc + c] = std::max(1e-4, peak / lobe_max);
    }
    for (std::size_t k = 0; k < nn; ++k) p0[2 * nc + k] = n0;
    FitOutcome r = run_fit(eval, y_src, w, p0, lower, upper, opts.max_iterations);
    total_iterations += r.iterations;
    if (r.cost < best.cost) best = r;
  }

  PhongModel m(variant, nc, shared_ns);
  for (std::size_t c = 0; c < nc; ++c) {
    m.kd[c] = best.params[c];
    m.ks[c] = best.params[nc + c];
  }
  for (std::size_t k = 0; k < nn; ++k) m.ns[k] = best.params[2 * nc + k];
  std::vector<double> y_fit;
  eval(best.params.data(), y_fit);

  report.source = describe(source);
  report.target = "phong " + to_string(variant);
  report.exact = false;
  report.rms_relative = rms_relative_of(y_src, y_fit);
  report.samples = s.size();
  report.iterations = total_iterations;
  report.converged = best.converged;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

GgxModel fit_ggx_to(const Brdf& source, ConversionReport& report, const ConversionOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t nc = source.channels().size();
  const HemisphereSampling s = hemisphere_sampling(opts.n_theta_h, opts.n_theta_d, opts.n_phi_d);
  const std::vector<double> y_src = source_values(source, s);
  const std::vector<double> w = channel_weights(y_src, nc);
  struct Geo {
    double ci, co, cos_h, cos_d;
  };
  std::vector<Geo> geo(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 h = (s.wi[i] + s.wo[i]).normalized();
    geo[i] = {s.wi[i].z(), s.wo[i].z(), h.z(), s.wi[i].dot(h)};
  }
  // p = [kd..., s..., alpha]; s is Schlick's f0 (Fresnel rising to 1 at grazing angles) or a
  // constant Fresnel factor. Both forms are fitted and the better one kept.
  bool schlick = true;
  const TargetEval eval = [&](const double* p, std::vector<double>& y) {
    y.resize(s.size() * nc);
    const double a = p[2 * nc];
    for (std::size_t i = 0; i < s.size(); ++i) {
      const Geo& g = geo[i];
      const double dg = ggx_ndf(g.cos_h, a) * ggx_g2(g.ci, g.co, a) / (4.0 * g.ci * g.co);
      for (std::size_t c = 0; c < nc; ++c) {
        const double f = schlick ? fresnel_schlick(g.cos_d, p[nc + c]) : p[nc + c];
        y[i * nc + c] = kPi * (p[c] / kPi + dg * f) * g.ci;
      }
    }
  };
  std::vector<double> alpha_starts = {0.05, 0.15, 0.4};
  if (const auto* ph = dynamic_cast<const PhongBrdf*>(&source)) {
    // Walter et al. 2007: alpha_b = sqrt(2 / (ns + 2)); a starting point only.
    const double a0 = std::sqrt(2.0 / (ph->model().ns_of(0) + 2.0));
    alpha_starts = {a0, 0.5 * a0, std::min(1.0, 2.0 * a0)};
  } else if (const auto* gg = dynamic_cast<const GgxBrdf*>(&source)) {
    alpha_starts = {gg->model().alpha_of(0)};
  }
  const std::vector<double> kd0 = diffuse_guess(y_src, s, nc);
  FitOutcome best;
  best.cost = HUGE_VAL;
  bool best_schlick = true;
  int total_iterations = 0;
  for (bool form : {true, false}) {
    schlick = form;
    std::vector<double> lower(2 * nc + 1, 0.0), upper(2 * nc + 1, form ? 1.0 : 100.0);
    for (std::size_t c = 0; c < nc; ++c) upper[c] = 10.0;
    lower[2 * nc] = 1e-3;
    upper[2 * nc] = 1.0;
    for (double a0 : alpha_starts) {
      std::vector<double> p0(2 * nc + 1);
      for (std::size_t c = 0; c < nc; ++c) {
        p0[c] = kd0[c];
        p0[nc + c] = 0.04;
      }
      p0[2 * nc] = a0;
      FitOutcome r = run_fit(eval, y_src, w, p0, lower, upper, opts.max_iterations);
      total_iterations += r.iterations;
      if (r.cost < best.cost) {
        best = r;
        best_schlick = form;
      }
    }
  }
  schlick = best_schlick;
  GgxModel m;
  m.fresnel = FresnelKind::Schlick;
  m.kd.assign(best.params.begin(), best.params.begin() + static_cast<long>(nc));
  const std::vector<double> sv(best.params.begin() + static_cast<long>(nc),
                               best.params.begin() + static_cast<long>(2 * nc));
  // Schlick form: ks = 1, f0 = s. Constant form: ks = s, f0 = 1 (Schlick's F is then 1).
  m.ks = schlick ? std::vector<double>(nc, 1.0) : sv;
  m.f0 = schlick ? sv : std::vector<double>(nc, 1.0);
  m.alpha = {best.params[2 * nc]};
  std::vector<double> y_fit;
  eval(best.params.data(), y_fit);

  report.source = describe(source);
  report.target =
      schlick ? "ggx (Lambert + GGX, Schlick f0)" : "ggx (Lambert + GGX, constant Fresnel ks)";
  report.exact = false;
  report.rms_relative = rms_relative_of(y_src, y_fit);
  report.samples = s.size();
  report.iterations = total_iterations;
  report.converged = best.converged;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

}  // namespace gonio::output
