// Lambert + GGX: a Lambertian base under a Trowbridge-Reitz microfacet lobe with the
// height-correlated Smith masking-shadowing and Schlick's Fresnel (core's GgxModel with ks = 1;
// Walter et al. 2007, Heitz 2014):
//   f_r = kd / pi + D(h) G2(wi, wo) F(wi.h) / (4 cos_i cos_o), F = f0 + (1 - f0) (1 - wi.h)^5.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Ggx {
  static constexpr std::string_view kName = "ggx";
  static constexpr std::string_view kDescription =
      "Lambert + GGX (Trowbridge-Reitz, height-correlated Smith, Schlick Fresnel)";
  static constexpr std::string_view kFormula =
      "f_r = kd / pi + D G2 F / (4 cos_i cos_o), F = f0 + (1 - f0) (1 - wi.h)^5";
  static constexpr ModelParam kParams[] = {
      {"kd", true, 0, 1, 0.3, "diffuse albedo"},
      {"f0", true, 0, 1, 0.04, "specular reflectance at normal incidence"},
      {"alpha", false, 0.002, 1, 0.2, "GGX roughness"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    const T spec = ggx_d(g.cos_h, p[2]) * ggx_visibility(g.cos_i, g.cos_o, p[2]) *
                   schlick(p[1], T(1.0), g.cos_d);
    return g.cos_i * (p[0] + kPi * spec);
  }
  // Held by a ggx material document (ks 1, Schlick f0, one alpha).
  static DocumentForm document() { return ggx_document(); }
  static std::vector<std::vector<double>> starts() {
    return product(
        {{0.3}, {0.04, 0.5}, {0.01, 0.03, 0.06, 0.1, 0.15, 0.22, 0.32, 0.45, 0.65, 0.9}});
  }
};

}  // namespace

const ReflectanceModel& ggx_model() {
  return RowOf<Ggx>::row();
}

}  // namespace gonio::models
