// Blinn-Phong, normalized (Blinn 1977 with the (n + 8) / (8 pi) normalisation of Akenine-Moller
// et al., Real-Time Rendering): f_r = kd / pi + ks (ns + 8) / (8 pi) max(0, N.h)^ns.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct BlinnPhong {
  static constexpr std::string_view kName = "blinn-phong";
  static constexpr std::string_view kDescription = "normalized Blinn-Phong (half-vector lobe)";
  static constexpr std::string_view kFormula =
      "f_r = kd / pi + ks (ns + 8) / (8 pi) max(0, N.h)^ns";
  static constexpr ModelParam kParams[] = {
      {"kd", true, 0, 1, 0.3, "diffuse albedo"},
      {"ks", true, 0, 1, 0.05, "specular albedo"},
      {"ns", false, 1, 1e5, 20, "specular exponent"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    return g.cos_i * (p[0] + p[1] * (p[2] + 8.0) * 0.125 * pow_lobe(g.cos_h, p[2]));
  }
  static std::vector<std::vector<double>> starts() {
    return product({{0.3}, {0.05}, {1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 3000, 1e4, 3e4}});
  }
};

}  // namespace

const ReflectanceModel& blinn_phong_model() {
  return RowOf<BlinnPhong>::row();
}

}  // namespace gonio::models
