// Phong, classic (the seed's model, docs/conventions.md): y = ka + kd cos_i + ks max(0, V.R)^ns.
// The dedicated Phong fitter (fit.hpp) fits it too; this row lets the generic fitter hold
// parameters (`--fix ka=0`) and the exports compare it with the others.
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Phong {
  static constexpr std::string_view kName = "phong";
  static constexpr std::string_view kDescription =
      "classic Phong with an ambient term (docs/conventions.md)";
  static constexpr std::string_view kFormula = "y = ka + kd cos_i + ks max(0, V.R)^ns";
  static constexpr ModelParam kParams[] = {
      {"ka", true, 0, 1e3, 0, "ambient term (constant in y)"},
      {"kd", true, 0, 1e3, 0.3, "diffuse albedo"},
      {"ks", true, 0, 1e3, 0.1, "specular coefficient"},
      {"ns", false, 1, 1e5, 20, "specular exponent"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    return p[0] + p[1] * g.cos_i + p[2] * pow_lobe(g.cos_r, p[3]);
  }
  // Held by a phong material document of its variant.
  static DocumentForm document() { return phong_document("classic"); }
  static std::vector<std::vector<double>> starts() {
    return product({{0.0}, {0.3}, {0.1}, {1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 3000, 1e4}});
  }
};

}  // namespace

const ReflectanceModel& phong_model() {
  return RowOf<Phong>::row();
}

}  // namespace gonio::models
