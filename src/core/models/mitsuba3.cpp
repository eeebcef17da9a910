// Mitsuba 3: a blendbsdf of a diffuse BSDF and a GGX roughconductor (src/bsdfs/blendbsdf.cpp,
// diffuse.cpp, roughconductor.cpp; include/mitsuba/render/microfacet.h, fresnel.h):
//   f_r = (1 - weight) reflectance / pi
//         + weight specular_reflectance F_conductor(wi.h; eta, k) D G1(wi) G1(wo) / (4 cos_i cos_o)
// with Mitsuba's separable Smith G1 = 2 / (1 + sqrt(1 + alpha^2 tan^2)) and k = 0. The fitted
// values are the products diffuse = (1 - weight) reflectance and specular = weight
// specular_reflectance (weight and the two reflectances are not separable); the exporter chooses
// weight so that both reflectances stay within [0, 1] where it can.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Mitsuba3 {
  static constexpr std::string_view kName = "mitsuba3";
  static constexpr std::string_view kDescription =
      "Mitsuba 3 blendbsdf(diffuse, roughconductor GGX with eta and k = 0)";
  static constexpr std::string_view kFormula =
      "f_r = diffuse / pi + specular F(eta, 0) D G1 G1 / (4 cos_i cos_o)";
  static constexpr ModelParam kParams[] = {
      {"diffuse", true, 0, 1, 0.3, "(1 - weight) diffuse reflectance"},
      {"specular", true, 0, 1, 0.3, "weight times roughconductor specular_reflectance"},
      {"eta", false, 1.01, 20, 1.5, "roughconductor eta (k = 0)"},
      {"alpha", false, 0.002, 1, 0.2, "roughconductor GGX alpha"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    const T &diffuse = p[0], &specular = p[1], &eta = p[2], &alpha = p[3];
    const T spec = fresnel_conductor(g.cos_d, eta, T(0.0)) * ggx_d(g.cos_h, alpha) *
                   ggx_g1(g.cos_i, alpha) * ggx_g1(g.cos_o, alpha) / (4.0 * g.cos_i * g.cos_o);
    return g.cos_i * (diffuse + specular * kPi * spec);
  }
  static std::vector<std::vector<double>> starts() {
    return product({{0.3},
                    {0.3},
                    {1.5, 4.0, 15.0},
                    {0.01, 0.03, 0.06, 0.1, 0.15, 0.22, 0.32, 0.45, 0.65, 0.9}});
  }
};

}  // namespace

const ReflectanceModel& mitsuba3_model() {
  return RowOf<Mitsuba3>::row();
}

}  // namespace gonio::models
