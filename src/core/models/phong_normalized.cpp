// Phong, normalized (Lafortune and Willems 1994; Mitsuba 0.6's phong BSDF, docs/conventions.md):
// f_r = kd / pi + ks (ns + 2) / (2 pi) max(0, V.R)^ns, y = ka + pi f_r cos_i.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct PhongNormalized {
  static constexpr std::string_view kName = "phong-normalized";
  static constexpr std::string_view kDescription =
      "energy-conserving Phong (Mitsuba 0.6 phong: diffuseReflectance, specularReflectance, "
      "exponent)";
  static constexpr std::string_view kFormula =
      "f_r = kd / pi + ks (ns + 2) / (2 pi) max(0, V.R)^ns; y = ka + pi f_r cos_i";
  static constexpr ModelParam kParams[] = {
      {"ka", true, 0, 1e3, 0, "ambient term (constant in y)"},
      {"kd", true, 0, 1, 0.3, "diffuse albedo"},
      {"ks", true, 0, 1, 0.05, "specular albedo"},
      {"ns", false, 1, 1e5, 20, "specular exponent"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    return p[0] + g.cos_i * (p[1] + p[2] * (p[3] + 2.0) * 0.5 * pow_lobe(g.cos_r, p[3]));
  }
  // Held by a phong material document of its variant.
  static DocumentForm document() { return phong_document("normalized"); }
  static std::vector<std::vector<double>> starts() {
    return product({{0.0}, {0.3}, {0.05}, {1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 3000, 1e4}});
  }
};

}  // namespace

const ReflectanceModel& phong_normalized_model() {
  return RowOf<PhongNormalized>::row();
}

}  // namespace gonio::models
