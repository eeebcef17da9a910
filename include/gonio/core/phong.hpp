// The Phong reflection model (seed ch. 8.3) in its classic and normalized (energy-conserving)
// variants, per channel ka, kd, ks and a shared or per-channel exponent ns.
//
// In the cosine-weighted units y = pi f_r cos(theta_i), with cos_i = N.L and cos_r = V.R:
//   classic:    y = ka + kd cos_i + ks max(0, cos_r)^ns
//   normalized: y = ka + kd cos_i + ks (ns + 2) / 2 max(0, cos_r)^ns cos_i
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio {

enum class PhongVariant { Classic, Normalized };

std::string to_string(PhongVariant v);
// "classic" or "normalized"; throws Error otherwise.
PhongVariant parse_phong_variant(std::string_view s);

// The two cosines the model depends on, computed once per sample.
struct PhongGeometry {
  double cos_i = 0;  // N.L
  double cos_r = 0;  // V.R with R the mirror direction of L

  static PhongGeometry from(const Vec3& wi, const Vec3& wo) {
    return {wi.z(), 2.0 * wi.z() * wo.z() - wi.dot(wo)};
  }
};

// dy/dparameter for one channel.
struct PhongGradient {
  double dka = 0, dkd = 0, dks = 0, dns = 0;
};

// The Phong formula, the one definition every evaluation uses (PhongModel and PhongBrdf here, and
// the fitter's passes, initialisation and goodness of fit in src/fit, which compute the lobe
// cos_r^ns with their own fast exponential from a stored log cos_r and call these for the rest).
// With lobe = max(0, cos_r)^ns:
//   phong_lobe_term: dy/dks, the specular term without ks (the lobe, times (ns + 2) / 2 cos_i
//                    when normalized);
//   phong_ns_term:   dy/dns = ks lobe log cos_r (classic), ks cos_i / 2 lobe (1 + (ns + 2) log
//                    cos_r) (normalized); with ks = 1 the same per unit ks (exactly: x * 1 = x);
//   phong_value:     y = ka + kd cos_i + ks phong_lobe_term.
template <PhongVariant V>
inline double phong_lobe_term(double ns, double cos_i, double lobe) {
  if constexpr (V == PhongVariant::Classic)
    return lobe;
  else
    return 0.5 * (ns + 2.0) * cos_i * lobe;
}
template <PhongVariant V>
inline double phong_ns_term(double ks, double ns, double cos_i, double lobe, double log_cos_r) {
  if constexpr (V == PhongVariant::Classic)
    return ks * lobe * log_cos_r;
  else
    return ks * cos_i * 0.5 * lobe * (1.0 + (ns + 2.0) * log_cos_r);
}
inline double phong_lobe_term(PhongVariant v, double ns, double cos_i, double lobe) {
  return v == PhongVariant::Classic ? phong_lobe_term<PhongVariant::Classic>(ns, cos_i, lobe)
                                    : phong_lobe_term<PhongVariant::Normalized>(ns, cos_i, lobe);
}
inline double phong_value(double ka, double kd, double ks, double cos_i, double lobe_term) {
  return ka + kd * cos_i + ks * lobe_term;
}

// y for one channel and, when grad is non-null, its derivatives, with the lobe from std::exp and
// std::log (PhongModel::eval_y, the Brdf, the adaptive planner's Jacobian).
inline double phong_y(PhongVariant variant, double ka, double kd, double ks, double ns,
                      const PhongGeometry& g, PhongGradient* grad = nullptr) {
  const double ci = g.cos_i > 0 ? g.cos_i : 0.0;
  double lobe = 0, log_c = 0;
  if (g.cos_r > 0) {
    log_c = std::log(g.cos_r);
    lobe = std::exp(ns * log_c);
  }
  double dks, dns;
  if (variant == PhongVariant::Classic) {
    dks = phong_lobe_term<PhongVariant::Classic>(ns, ci, lobe);
    dns = phong_ns_term<PhongVariant::Classic>(ks, ns, ci, lobe, log_c);
  } else {
    dks = phong_lobe_term<PhongVariant::Normalized>(ns, ci, lobe);
    dns = phong_ns_term<PhongVariant::Normalized>(ks, ns, ci, lobe, log_c);
  }
  if (grad) *grad = {1.0, ci, dks, dns};
  return phong_value(ka, kd, ks, ci, dks);
}

// Bounds of a model parameter; the fitter uses them.
struct ParameterInfo {
  std::string name;  // e.g. "kd[G]" or "ns"
  double lower;
  double upper;
};

class PhongModel {
 public:
  PhongModel() = default;
  // All coefficients zero, ns = 1.
  PhongModel(PhongVariant variant, std::size_t channels, bool shared_ns);

  PhongVariant variant = PhongVariant::Classic;
  std::vector<double> ka, kd, ks;
  std::vector<double> ns;  // one entry when shared, one per channel otherwise

  std::size_t channels() const { return kd.size(); }
  bool shared_ns() const { return ns.size() == 1; }
  double ns_of(std::size_t c) const { return shared_ns() ? ns[0] : ns[c]; }

  double eval_y(std::size_t c, const PhongGeometry& g, PhongGradient* grad = nullptr) const {
    return phong_y(variant, ka[c], kd[c], ks[c], ns_of(c), g, grad);
  }
  // f_r = y / (pi cos_i); zero at or below the horizon.
  double eval_fr(std::size_t c, const PhongGeometry& g) const;

  // Flat parameter vector [ka..., kd..., ks..., ns...] and its description.
  std::size_t parameter_count() const { return 3 * channels() + ns.size(); }
  std::vector<double> to_vector() const;
  void from_vector(std::span<const double> p);
  // Names use channel names when given ("ka[R]"), else indices ("ka[0]").
  std::vector<ParameterInfo> parameters(const std::vector<Channel>& channels = {},
                                        double ns_min = 1.0, double ns_max = 1e5) const;

  // Throws Error when a coefficient is negative or not finite, ns <= 0, or sizes disagree.
  void validate() const;
};

// A PhongModel as a Brdf.
class PhongBrdf final : public Brdf {
 public:
  PhongBrdf(PhongModel model, std::vector<Channel> channels);
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override;
  std::string name() const override { return "phong"; }
  const PhongModel& model() const { return model_; }

 private:
  PhongModel model_;
  std::vector<Channel> channels_;
};

}  // namespace gonio
