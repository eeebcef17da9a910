// A GGX (Trowbridge-Reitz) microfacet BRDF with a Lambertian diffuse base:
//   f_r = kd / pi + ks * D(h) G2(wi, wo) F(wi.h) / (4 cos_i cos_o)
// D: the GGX normal distribution with roughness alpha; G2: Smith's height-correlated masking-
// shadowing; F: Schlick's approximation with a per-channel f0, or the exact unpolarised Fresnel
// reflectance of a dielectric of relative index eta. Used by the simulator as a "not Phong" truth.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/brdf.hpp"

namespace gonio {

// D(h) for cos_h = N.h; zero for cos_h <= 0.
double ggx_ndf(double cos_h, double alpha);
// Smith Lambda(v) for a direction at cos_theta from the normal.
double ggx_lambda(double cos_theta, double alpha);
// Height-correlated masking-shadowing G2 = 1 / (1 + Lambda(wi) + Lambda(wo)).
double ggx_g2(double cos_i, double cos_o, double alpha);
// Schlick: f0 + (1 - f0) (1 - cos_d)^5.
double fresnel_schlick(double cos_d, double f0);
// Exact Fresnel reflectance of unpolarised light entering a dielectric of relative index eta.
double fresnel_dielectric(double cos_d, double eta);

enum class FresnelKind { Schlick, Dielectric };

struct GgxModel {
  std::vector<double> kd, ks;  // per channel: diffuse albedo, specular scale
  std::vector<double> alpha;   // one (shared) or one per channel; > 0
  FresnelKind fresnel = FresnelKind::Schlick;
  std::vector<double> f0;  // per channel, in [0, 1] (Schlick)
  double eta = 1.5;        // relative index (Dielectric), > 0

  std::size_t channels() const { return kd.size(); }
  double alpha_of(std::size_t c) const { return alpha.size() == 1 ? alpha[0] : alpha[c]; }
  // Throws Error when sizes disagree or a parameter is out of range.
  void validate() const;
  // f_r for all channels; zero below the horizon.
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const;
};

class GgxBrdf final : public Brdf {
 public:
  GgxBrdf(GgxModel model, std::vector<Channel> channels);
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    model_.eval(wi, wo, fr);
  }
  std::string name() const override { return "ggx"; }
  const GgxModel& model() const { return model_; }

 private:
  GgxModel model_;
  std::vector<Channel> channels_;
};

}  // namespace gonio
