// pbrt-v4: a "mix" material of a "diffuse" and a "conductor" material (src/pbrt/materials.h:
// MixMaterial picks materials[1] with probability amount, so the expected BSDF is the linear mix;
// DiffuseBxDF, ConductorBxDF in src/pbrt/bxdfs.h; TrowbridgeReitzDistribution and FrComplex in
// src/pbrt/util/scattering.h). The conductor is given by its "reflectance" r, from which
// ConductorMaterial takes eta = 1 and k = 2 sqrt(r) / sqrt(1 - r):
//   f_r = (1 - amount) reflectance / pi + amount FrComplex(wi.h; 1, k(r)) D G2 / (4 cos_i cos_o)
// with pbrt's height-correlated G2 = 1 / (1 + Lambda(wi) + Lambda(wo)) and roughness = alpha
// (remaproughness false).
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Pbrt {
  static constexpr std::string_view kName = "pbrt";
  static constexpr std::string_view kDescription =
      "pbrt-v4 mix(diffuse, conductor with reflectance and Trowbridge-Reitz roughness)";
  static constexpr std::string_view kFormula =
      "f_r = (1 - amount) diffuse / pi + amount FrComplex(1, k(r)) D G2 / (4 cos_i cos_o)";
  static constexpr ModelParam kParams[] = {
      {"diffuse", true, 0, 1, 0.3, "diffuse reflectance"},
      {"reflectance", true, 0, 0.9999, 0.5, "conductor reflectance (pbrt clamps to 0.9999)"},
      {"amount", false, 0, 1, 0.5, "mix amount of the conductor"},
      {"roughness", false, 0.002, 1, 0.2, "Trowbridge-Reitz alpha (remaproughness false)"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    const T &diffuse = p[0], &r = p[1], &amount = p[2], &alpha = p[3];
    const T k = 2.0 * sqrt(at_least(r, 1e-12)) / sqrt(at_least(1.0 - r, 1e-12));
    const T g2 = 1.0 / (1.0 + ggx_lambda(g.cos_i, alpha) + ggx_lambda(g.cos_o, alpha));
    const T spec = fresnel_conductor(g.cos_d, T(1.0), k) * ggx_d(g.cos_h, alpha) * g2 /
                   (4.0 * g.cos_i * g.cos_o);
    return g.cos_i * ((1.0 - amount) * diffuse + amount * kPi * spec);
  }
  static std::vector<std::vector<double>> starts() {
    return product({{0.3},
                    {0.05, 0.9},
                    {0.05, 0.3, 0.9},
                    {0.01, 0.03, 0.06, 0.1, 0.15, 0.22, 0.32, 0.45, 0.65, 0.9}});
  }
};

}  // namespace

const ReflectanceModel& pbrt_model() {
  return RowOf<Pbrt>::row();
}

}  // namespace gonio::models
