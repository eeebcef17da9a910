// Pieces shared by the export writers: number formatting, the dielectric f0 / eta relations, and
// the Phong and GGX targets through which a source material reaches a renderer's model (exact
// where the source already is one, fitted by conversion.hpp otherwise).
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "common.hpp"

namespace gonio::output::exporters {

std::string num(double v, int digits) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

std::string rgb_text(const std::array<double, 3>& c, const char* sep) {
  return num(c[0]) + sep + num(c[1]) + sep + num(c[2]);
}

double mean3(const std::array<double, 3>& c) {
  return (c[0] + c[1] + c[2]) / 3.0;
}

// Relative index of a dielectric with normal-incidence reflectance f0, and back.
double eta_from_f0(double f0) {
  const double r = std::sqrt(std::clamp(f0, 1e-4, 0.81));
  return (1 + r) / (1 - r);
}
double f0_from_eta(double eta) {
  return std::pow((eta - 1) / (eta + 1), 2);
}

// Where the source is a Phong model, its parameters; otherwise nullptr.
const PhongBrdf* as_phong(const BrdfPtr& b) {
  return dynamic_cast<const PhongBrdf*>(b.get());
}

std::string describe_source(const MaterialDoc& doc) {
  std::string s = doc.model;
  if (!doc.variant.empty()) s += " " + doc.variant;
  return s;
}

// --- classic / normalized Phong targets ---------------------------------------------------

// The source as a Phong model of `variant` with one shared exponent (MTL and Mitsuba 0.6 both
// have a single exponent): exact when the source already is one, fitted otherwise.
PhongTarget phong_target(const MaterialDoc& doc, PhongVariant variant, const ExportOptions& opts,
                         std::vector<std::string>& notes) {
  const BrdfPtr src = make_brdf(doc);
  const PhongBrdf* ph = as_phong(src);
  PhongTarget t;
  if (ph && ph->model().variant == variant && ph->model().shared_ns()) {
    t.model = ph->model();
    t.conversion.source = describe_source(doc);
    t.conversion.target = "phong " + to_string(variant);
    t.conversion.exact = true;
    return t;
  }
  const BrdfPtr stripped = without_ambient(src);
  t.model = fit_phong_to(*stripped, variant, true, t.conversion, opts.conversion);
  if (ph) t.model.ka = ph->model().ka;  // the ambient term is carried separately where possible
  t.conversion.source = describe_source(doc);
  if (ph && !ph->model().shared_ns()) notes.push_back("per-channel ns fitted as one exponent");
  return t;
}

// --- GGX targets ----------------------------------------------------------------------------

GgxTarget ggx_target(const MaterialDoc& doc, const ExportOptions& opts) {
  const BrdfPtr src = make_brdf(doc);
  GgxTarget t;
  const auto* gg = dynamic_cast<const GgxBrdf*>(src.get());
  if (gg && gg->model().fresnel == FresnelKind::Schlick && gg->model().alpha.size() == 1 &&
      std::all_of(gg->model().ks.begin(), gg->model().ks.end(), [](double k) { return k == 1; })) {
    t.kd = to_rgb(gg->model().kd, doc.channels);
    t.f0 = to_rgb(gg->model().f0, doc.channels);
    t.alpha = gg->model().alpha[0];
    t.conversion.source = describe_source(doc);
    t.conversion.target = "ggx (Lambert + GGX, Schlick f0)";
    t.conversion.exact = true;
    return t;
  }
  const BrdfPtr stripped = without_ambient(src);
  const GgxModel m = fit_ggx_to(*stripped, t.conversion, opts.conversion);
  t.conversion.source = describe_source(doc);
  if (as_phong(src)) {
    for (double ka : as_phong(src)->model().ka)
      if (ka > 0) t.conversion.note = "ambient ka dropped: the target has no ambient term";
  }
  t.kd = to_rgb(m.kd, doc.channels);
  std::vector<double> f0(m.f0.size());
  for (std::size_t c = 0; c < f0.size(); ++c) f0[c] = std::clamp(m.ks[c] * m.f0[c], 0.0, 1.0);
  t.f0 = to_rgb(f0, doc.channels);
  t.alpha = m.alpha[0];
  if (m.f0[0] == 1.0) {
    const std::string n =
        "best fit has a constant Fresnel factor; the renderer's Fresnel rises "
        "towards grazing angles from f0 = ks";
    t.conversion.note = t.conversion.note.empty() ? n : t.conversion.note + "; " + n;
  }
  return t;
}

bool metal_like(const GgxTarget& t) {
  return std::max({t.kd[0], t.kd[1], t.kd[2]}) < kMetalKd;
}

}  // namespace gonio::output::exporters
