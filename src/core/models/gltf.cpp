// glTF 2.0 metallic-roughness (the specification's Appendix B) with KHR_materials_ior and
// KHR_materials_specular (specularFactor; specularColorFactor left white, so that the Fresnel
// term is the same in every channel and the extension's max over channels is that term):
//   alpha = roughness^2, D = GGX, V = height-correlated Smith G2 / (4 |N.L| |N.V|),
//   f0 = ((ior - 1) / (ior + 1))^2, Fr = f0 + (1 - f0) (1 - |V.H|)^5,
//   dielectric = (1 - s Fr) baseColor / pi + s Fr D V,
//   metal = (baseColor + (1 - baseColor) (1 - |V.H|)^5) D V,
//   f_r = (1 - metallic) dielectric + metallic metal.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Gltf {
  static constexpr std::string_view kName = "gltf";
  static constexpr std::string_view kDescription =
      "glTF 2.0 metallic-roughness (Appendix B) with KHR_materials_ior and "
      "KHR_materials_specular";
  static constexpr std::string_view kFormula =
      "f_r = (1 - metallic) ((1 - s Fr) base / pi + s Fr D V) + metallic F(base) D V";
  static constexpr ModelParam kParams[] = {
      {"base_color", true, 0, 1, 0.3, "baseColorFactor"},
      {"metallic", false, 0, 1, 0, "metallicFactor"},
      {"roughness", false, 0.03, 1, 0.5, "roughnessFactor (alpha = roughness^2)"},
      {"specular", false, 0, 1, 1, "KHR_materials_specular specularFactor"},
      {"ior", false, 1, 4, 1.5, "KHR_materials_ior ior"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    const T& base = p[0];
    const T &metallic = p[1], &roughness = p[2], &s = p[3], &ior = p[4];
    const T alpha = roughness * roughness;
    const T dv = ggx_d(g.cos_h, alpha) * ggx_visibility(g.cos_i, g.cos_o, alpha);
    const T r = (ior - 1.0) / (ior + 1.0);
    const T fr = schlick(r * r, T(1.0), std::abs(g.cos_d));
    const T dielectric = (1.0 - s * fr) * base / kPi + s * fr * dv;
    const T metal = schlick(base, T(1.0), std::abs(g.cos_d)) * dv;
    return kPi * g.cos_i * ((1.0 - metallic) * dielectric + metallic * metal);
  }
  static std::vector<std::vector<double>> starts() {
    return product(
        {{0.3}, {0.0, 1.0}, {0.1, 0.17, 0.25, 0.32, 0.4, 0.5, 0.6, 0.7, 0.85}, {1.0}, {1.5}});
  }
};

}  // namespace

const ReflectanceModel& gltf_model() {
  return RowOf<Gltf>::row();
}

}  // namespace gonio::models
