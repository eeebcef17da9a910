// Model conversions for export through the fit layer: a source material sampled over a
// deterministic hemisphere sampling, the target model fitted to it by fit::fit_model, and the
// reports of what a conversion did.
#include "gonio/output/conversion.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/fit/model_fit.hpp"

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

double rms_relative_of(const std::vector<double>& y_src, const std::vector<double>& y_fit) {
  double num = 0, den = 0;
  for (std::size_t k = 0; k < y_src.size(); ++k) {
    num += (y_fit[k] - y_src[k]) * (y_fit[k] - y_src[k]);
    den += y_src[k] * y_src[k];
  }
  return den > 0 ? std::sqrt(num / den) : std::sqrt(num);
}

std::string describe(const Brdf& b) {
  if (const auto* p = dynamic_cast<const PhongBrdf*>(&b))
    return "phong " + to_string(p->model().variant);
  return b.name();
}

// The source's values on a hemisphere sampling as samples (weighted to uniform solid angle by
// the fitter), and the model fitted to them.
fit::ModelFitResult fit_to_source(const Brdf& source, const std::string& model,
                                  const ConversionOptions& opts, HemisphereSampling& s) {
  s = hemisphere_sampling(opts.n_theta_h, opts.n_theta_d, opts.n_phi_d);
  SampleSet data(source.channels(), false);
  data.set_allow_negative(true);
  std::vector<double> fr(source.channels().size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    source.eval(s.wi[i], s.wo[i], fr);
    data.push_back(DirectionPair::from_vectors(s.wi[i], s.wo[i]), fr);
  }
  fit::ModelFitOptions fo;
  fo.model = model;
  fo.max_iterations = opts.max_iterations;
  fo.max_theta_deg = 90;  // the sampling already stops at 80 degrees
  if (model == "phong" || model == "phong-normalized") fo.fixed = {{"ka", 0.0}};
  return fit::fit_model(data, fo);
}

void fill_report(const Brdf& source, const fit::ModelFitResult& r, const Brdf& fitted,
                 const HemisphereSampling& s, ConversionReport& report) {
  report.source = describe(source);
  report.exact = false;
  report.rms_relative = rms_relative_of(source_values(source, s), source_values(fitted, s));
  report.fidelity = r.fidelity;
  report.samples = s.size();
  report.iterations = r.info.iterations;
  report.converged = r.info.converged;
  report.seconds = r.info.seconds;
}

}  // namespace

double relative_rms(const Brdf& a, const Brdf& b, const HemisphereSampling& s) {
  if (a.channels().size() != b.channels().size())
    throw Error("cannot compare materials with different channel counts");
  return rms_relative_of(source_values(a, s), source_values(b, s));
}

nlohmann::json ConversionReport::to_json() const {
  nlohmann::json j = {{"source", source},   {"target", target},         {"exact", exact},
                      {"samples", samples}, {"iterations", iterations}, {"converged", converged},
                      {"seconds", seconds}, {"from_data", from_data}};
  j["rms_relative"] = from_data ? nlohmann::json() : nlohmann::json(rms_relative);
  if (fidelity >= 0) j["fidelity"] = fidelity;
  if (!note.empty()) j["note"] = note;
  return j;
}

nlohmann::json ConversionReport::fidelity_json() const {
  if (fidelity < 0) return nullptr;
  nlohmann::json j = fit::fidelity_json(fidelity, fidelity_max_theta_deg, fidelity_pairs);
  j["against"] = from_data ? "measured data" : "source material";
  return j;
}

std::string ConversionReport::fidelity_text() const {
  if (fidelity < 0) return "";
  std::ostringstream os;
  os.precision(4);
  os << "fidelity E " << fidelity << " against the "
     << (from_data ? "measured data" : "source material") << " (" << fidelity_pairs
     << " direction pairs, polar angles <= " << fidelity_max_theta_deg << " deg)";
  return os.str();
}

std::string ConversionReport::summary() const {
  std::ostringstream os;
  os.precision(3);
  os << source << " -> " << target << ": ";
  if (exact) {
    os << "exact (no fit)";
  } else {
    os << "fitted over " << samples << (from_data ? " measured samples" : " hemisphere samples");
    if (fidelity >= 0) os << ", fidelity E " << fidelity;
    if (!from_data) {
      os.precision(4);
      os << ", RMS relative error " << rms_relative * 100 << "%";
      os.precision(3);
    }
    os << " (" << iterations << " iterations" << (converged ? "" : ", not converged") << ")";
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
  HemisphereSampling s;
  const std::string model = variant == PhongVariant::Classic ? "phong" : "phong-normalized";
  const fit::ModelFitResult r = fit_to_source(source, model, opts, s);
  const std::size_t nc = source.channels().size();
  PhongModel m(variant, nc, shared_ns);
  for (std::size_t c = 0; c < nc; ++c) {
    m.ka[c] = 0;
    m.kd[c] = r.model.value("kd", c);
    m.ks[c] = r.model.value("ks", c);
  }
  for (double& n : m.ns) n = r.model.value("ns");
  fill_report(source, r, PhongBrdf(m, source.channels()), s, report);
  report.target = "phong " + to_string(variant);
  return m;
}

GgxModel fit_ggx_to(const Brdf& source, ConversionReport& report, const ConversionOptions& opts) {
  HemisphereSampling s;
  const fit::ModelFitResult r = fit_to_source(source, "ggx", opts, s);
  GgxModel m;
  m.fresnel = FresnelKind::Schlick;
  m.kd = r.model.per_channel("kd");
  m.f0 = r.model.per_channel("f0");
  m.ks.assign(m.kd.size(), 1.0);
  m.alpha = {r.model.value("alpha")};
  fill_report(source, r, GgxBrdf(m, source.channels()), s, report);
  report.target = "ggx (Lambert + GGX, Schlick f0)";
  return m;
}

}  // namespace gonio::output
