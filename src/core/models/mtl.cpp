// Wavefront MTL as its consumers render it: three.js's MTLLoader makes a MeshPhongMaterial
// (Kd -> color, Ks -> specular, Ns -> shininess; Ka ignored) whose shader is
// BRDF_Lambert + BRDF_BlinnPhong (src/renderers/shaders/ShaderChunk/bsdfs.glsl.js,
// lights_phong_pars_fragment.glsl.js):
//   f_r = Kd / pi + F_Schlick(Ks, 1, V.h) (1/4) (Ns / 2 + 1) / pi max(0, N.h)^Ns.
// Blender's OBJ importer and Assimp take the same numbers (docs/models.md); colours in [0, 1],
// Ns in [1, 1000].
#include "model_kit.hpp"

namespace gonio::models {
namespace {

struct Mtl {
  static constexpr std::string_view kName = "mtl";
  static constexpr std::string_view kDescription =
      "Wavefront MTL as three.js renders it (MeshPhongMaterial: Lambert + Blinn-Phong)";
  static constexpr std::string_view kFormula =
      "f_r = Kd / pi + F_Schlick(Ks, 1, V.h) (Ns / 2 + 1) / (4 pi) max(0, N.h)^Ns";
  static constexpr ModelParam kParams[] = {
      {"kd", true, 0, 1, 0.3, "Kd"},
      {"ks", true, 0, 1, 0.05, "Ks"},
      {"ns", false, 1, 1000, 20, "Ns"},
  };
  template <class T>
  static T y(const T* p, const PairGeometry& g) {
    if (g.cos_i <= 0 || g.cos_o <= 0) return T(0.0);
    const T f = schlick(p[1], T(1.0), g.cos_d);
    return g.cos_i * (p[0] + f * (p[2] * 0.5 + 1.0) * 0.25 * pow_lobe(g.cos_h, p[2]));
  }
  static std::vector<std::vector<double>> starts() {
    return product({{0.3}, {0.05}, {1, 3, 7, 15, 30, 60, 120, 250, 500, 1000}});
  }
};

}  // namespace

const ReflectanceModel& mtl_model() {
  return RowOf<Mtl>::row();
}

}  // namespace gonio::models
