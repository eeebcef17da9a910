// The GGX microfacet model: distribution, masking, Fresnel terms and the Brdf adaptor.
#include "gonio/core/ggx.hpp"

#include <algorithm>
#include <cmath>

#include "gonio/core/error.hpp"

namespace gonio {

double ggx_ndf(double cos_h, double alpha) {
  if (!(cos_h > 0)) return 0.0;
  const double a2 = alpha * alpha;
  const double t = cos_h * cos_h * (a2 - 1.0) + 1.0;
  return a2 / (kPi * t * t);
}

double ggx_lambda(double cos_theta, double alpha) {
  if (cos_theta >= 1.0) return 0.0;
  if (!(cos_theta > 0)) return HUGE_VAL;
  const double c2 = cos_theta * cos_theta;
  const double tan2 = (1.0 - c2) / c2;
  return 0.5 * (std::sqrt(1.0 + alpha * alpha * tan2) - 1.0);
}

double ggx_g2(double cos_i, double cos_o, double alpha) {
  if (!(cos_i > 0) || !(cos_o > 0)) return 0.0;
  return 1.0 / (1.0 + ggx_lambda(cos_i, alpha) + ggx_lambda(cos_o, alpha));
}

double fresnel_schlick(double cos_d, double f0) {
  const double m = 1.0 - std::clamp(cos_d, 0.0, 1.0);
  const double m2 = m * m;
  return f0 + (1.0 - f0) * m2 * m2 * m;
}

double fresnel_dielectric(double cos_d, double eta) {
  const double c = std::clamp(cos_d, 0.0, 1.0);
  const double g2 = eta * eta - 1.0 + c * c;
  if (g2 < 0) return 1.0;  // total internal reflection (eta < 1)
  const double g = std::sqrt(g2);
  const double a = (g - c) / (g + c);
  const double b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0);
  return 0.5 * a * a * (1.0 + b * b);
}

void GgxModel::validate() const {
  const std::size_t n = kd.size();
  if (n == 0) throw Error("GGX model has no channels");
  if (ks.size() != n) throw Error("GGX model: kd and ks must have one value per channel");
  if (alpha.size() != 1 && alpha.size() != n)
    throw Error("GGX model: alpha must be one number or one per channel");
  auto check = [](const std::vector<double>& v, const char* name) {
    for (double x : v)
      if (!std::isfinite(x) || x < 0)
        throw Error(std::string("GGX model: ") + name + " must be finite and non-negative");
  };
  check(kd, "kd");
  check(ks, "ks");
  for (double a : alpha)
    if (!std::isfinite(a) || a <= 0) throw Error("GGX model: alpha must be finite and positive");
  if (fresnel == FresnelKind::Schlick) {
    if (f0.size() != n) throw Error("GGX model: f0 must have one value per channel");
    for (double f : f0)
      if (!(f >= 0 && f <= 1)) throw Error("GGX model: f0 must lie in [0, 1]");
  } else if (!std::isfinite(eta) || eta <= 0) {
    throw Error("GGX model: eta must be finite and positive");
  }
}

void GgxModel::eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const {
  const double ci = wi.z(), co = wo.z();
  if (!(ci > 0) || !(co > 0)) {
    for (double& v : fr) v = 0;
    return;
  }
  const Vec3 sum = wi + wo;
  const double len = sum.norm();
  const double cos_h = len > 0 ? sum.z() / len : 1.0;
  const double cos_d = len > 0 ? wi.dot(sum) / len : 1.0;
  const double denom = 4.0 * ci * co;
  const double fd = fresnel == FresnelKind::Dielectric ? fresnel_dielectric(cos_d, eta) : 0.0;
  double dg = 0;
  if (alpha.size() == 1) dg = ggx_ndf(cos_h, alpha[0]) * ggx_g2(ci, co, alpha[0]) / denom;
  for (std::size_t c = 0; c < kd.size(); ++c) {
    const double a = alpha_of(c);
    const double spec = alpha.size() == 1 ? dg : ggx_ndf(cos_h, a) * ggx_g2(ci, co, a) / denom;
    const double f = fresnel == FresnelKind::Schlick ? fresnel_schlick(cos_d, f0[c]) : fd;
    fr[c] = kd[c] / kPi + ks[c] * spec * f;
  }
}

GgxBrdf::GgxBrdf(GgxModel model, std::vector<Channel> channels)
    : model_(std::move(model)), channels_(std::move(channels)) {
  model_.validate();
  if (channels_.size() != model_.channels())
    throw Error("GGX material has " + std::to_string(model_.channels()) +
                " coefficient(s) per term but " + std::to_string(channels_.size()) + " channel(s)");
}

}  // namespace gonio
