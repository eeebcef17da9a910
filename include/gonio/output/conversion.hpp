// Model conversions for export: when a renderer's model is not the source model (classic to
// normalized Phong, Phong to a GGX microfacet roughness), the target model is fitted by the fit
// layer (fit/model_fit.hpp) to the source model's values over a deterministic hemisphere
// sampling, and the fit's error is reported with the result.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/phong.hpp"

namespace gonio::output {

// Direction pairs on a half/difference grid: theta_h = ((i + 0.5) / NH)^2 pi/2 (dense near the
// specular peak, like the MERL table), theta_d = (j + 0.5) / ND pi/2, phi_d = (k + 0.5) / NP pi
// (isotropic and reciprocal models need only half the range). Pairs with either direction more
// than 80 degrees from the normal are left out (grazing angles, where models' asymptotics differ
// most and renderers rarely look).
struct HemisphereSampling {
  std::vector<Vec3> wi, wo;
  std::size_t size() const { return wi.size(); }
};
HemisphereSampling hemisphere_sampling(int n_theta_h = 24, int n_theta_d = 12, int n_phi_d = 12);

// Relative RMS difference of two materials over a sampling, in cosine-weighted units
// y = pi f_r cos(theta_i): sqrt(sum (y_b - y_a)^2 / sum y_a^2) over samples and channels.
double relative_rms(const Brdf& a, const Brdf& b, const HemisphereSampling& sampling);

// What a conversion did; written into exported files' comments or extras.
struct ConversionReport {
  std::string source;  // e.g. "phong classic"
  std::string target;  // e.g. "phong normalized", "ggx (Schlick f0)"
  bool exact = false;  // true when no fit was needed
  double rms_relative = 0;
  std::size_t samples = 0;
  int iterations = 0;
  bool converged = true;
  double seconds = 0;
  std::string note;  // e.g. "ambient ka dropped: the target has no ambient term"
  // The fidelity E (fit/model_fit.hpp) of the result against the measured data (from_data) or
  // against the source material; negative when not computed.
  double fidelity = -1;
  bool from_data = false;
  // The measure's parameters: the direction pairs E was computed over and their polar limit.
  std::size_t fidelity_pairs = 0;
  double fidelity_max_theta_deg = 80;

  // {"E", "max_theta_deg", "pairs", "against", "measure"}, or null when E was not computed.
  nlohmann::json fidelity_json() const;
  // "fidelity E 0.0512 against the measured data (7776 direction pairs, polar angles <= 80 deg)",
  // or "" when E was not computed: the line files' comments carry.
  std::string fidelity_text() const;

  nlohmann::json to_json() const;
  // One line for stderr and file comments.
  std::string summary() const;
};

struct ConversionOptions {
  int n_theta_h = 24, n_theta_d = 12, n_phi_d = 12;
  int max_iterations = 200;
};

// The source with its constant (ambient) term removed: a Phong source loses ka, anything else is
// returned as is. Renderer BSDFs have no ambient term; MTL carries Ka separately.
BrdfPtr without_ambient(const BrdfPtr& source);

// Fits a Phong model of `variant` (ka = 0; one shared ns when `shared_ns`) to the source.
PhongModel fit_phong_to(const Brdf& source, PhongVariant variant, bool shared_ns,
                        ConversionReport& report, const ConversionOptions& opts = {});

// Fits the GGX model with a Lambertian base and one shared alpha to the source, in two forms:
// per-channel Schlick f0 with ks = 1 (a dielectric-like Fresnel rise), or a constant Fresnel
// factor ks per channel with f0 = 1 (as Phong lobes have no Fresnel rise); the better is kept.
// The specular reflectance at normal incidence is ks * f0 in both.
GgxModel fit_ggx_to(const Brdf& source, ConversionReport& report,
                    const ConversionOptions& opts = {});

}  // namespace gonio::output
