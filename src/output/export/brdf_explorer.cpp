// The Disney BRDF Explorer export: an analytic .brdf file whose GLSL shader evaluates the source
// Phong or GGX model itself, its parameters as sliders.
#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include "common.hpp"
#include "gonio/core/error.hpp"
#include "gonio/output/image.hpp"

namespace gonio::output::exporters {

// BRDF Explorer analytic file evaluating the source model itself (Phong or GGX), so no
// conversion is needed.
void write_brdf_explorer(const ExportSource& source, const std::filesystem::path& out,
                         const ExportOptions& opts, ExportReport& rep) {
  // From measured data, or from a material of another model than phong and ggx (whose shaders
  // this writer has): Lambert + GGX fitted to it, written as a ggx material.
  MaterialDoc fitted;
  std::optional<ConversionReport> from_data;
  const bool own_shader =
      source.material && (source.material->model == "phong" || source.material->model == "ggx");
  if (!own_shader) {
    const Target t = fit_target(source, "ggx", opts, rep.notes);
    GgxModel g;
    g.kd = t.values.per_channel("kd");
    g.f0 = t.values.per_channel("f0");
    g.ks.assign(g.kd.size(), 1.0);
    g.alpha = {t.values.value("alpha")};
    fitted = material_from_ggx(g, t.channels);
    from_data = t.conversion;
  }
  const MaterialDoc& doc = own_shader ? *source.material : fitted;
  const BrdfPtr src = make_brdf(doc);
  std::ostringstream os;
  os << "analytic\n\n";
  os << "# gonio " << GONIO_VERSION << ": " << describe_source(doc) << " material\n";
  os << "# f_r in 1/sr; L towards the light, V towards the viewer.\n";
  if (from_data)
    os << "# fitted to " << from_data->source << ": " << from_data->fidelity_text() << "\n";
  os << "\n";
  os << "::begin parameters\n";
  ConversionReport conv;
  conv.source = describe_source(doc);
  conv.exact = true;
  std::string shader;
  if (const PhongBrdf* ph = as_phong(src)) {
    const PhongModel& m = ph->model();
    conv.target = "phong " + to_string(m.variant);
    const auto ka = to_rgb(m.ka, doc.channels), kd = to_rgb(m.kd, doc.channels),
               ks = to_rgb(m.ks, doc.channels);
    std::array<double, 3> ns = m.shared_ns() ? std::array<double, 3>{m.ns[0], m.ns[0], m.ns[0]}
                                             : to_rgb(m.ns, doc.channels);
    const double ns_max = std::max(1000.0, std::ceil(std::max({ns[0], ns[1], ns[2]})));
    os << "color ka " << rgb_text(ka) << "\n";
    os << "color kd " << rgb_text(kd) << "\n";
    os << "color ks " << rgb_text(ks) << "\n";
    if (m.shared_ns()) {
      os << "float ns 1 " << num(ns_max) << " " << num(ns[0]) << "\n";
    } else {
      os << "float ns_r 1 " << num(ns_max) << " " << num(ns[0]) << "\n";
      os << "float ns_g 1 " << num(ns_max) << " " << num(ns[1]) << "\n";
      os << "float ns_b 1 " << num(ns_max) << " " << num(ns[2]) << "\n";
    }
    os << "bool normalized " << (m.variant == PhongVariant::Normalized ? 1 : 0) << "\n";
    os << "bool include_ambient 0\n";
    const std::string nsv = m.shared_ns() ? "vec3(ns)" : "vec3(ns_r, ns_g, ns_b)";
    shader =
        "const float PI = 3.14159265358979323846;\n\n"
        "vec3 BRDF( vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y )\n"
        "{\n"
        "    float cosI = dot(N, L);\n"
        "    if (cosI <= 0.0 || dot(N, V) <= 0.0) return vec3(0.0);\n"
        "    vec3 R = reflect(-L, N);\n"
        "    vec3 lobe = pow(vec3(max(0.0, dot(R, V))), " +
        nsv +
        ");\n"
        "    vec3 f;\n"
        "    if (normalized)\n"
        "        f = kd / PI + ks * (" +
        nsv +
        " + 2.0) / (2.0 * PI) * lobe;\n"
        "    else\n"
        "        f = kd / PI + ks * lobe / (PI * cosI);\n"
        "    if (include_ambient)\n"
        "        f += ka / (PI * cosI);\n"
        "    return f;\n"
        "}\n";
  } else if (const auto* gg = dynamic_cast<const GgxBrdf*>(src.get())) {
    const GgxModel& m = gg->model();
    conv.target = "ggx";
    os << "color kd " << rgb_text(to_rgb(m.kd, doc.channels)) << "\n";
    os << "color ks " << rgb_text(to_rgb(m.ks, doc.channels)) << "\n";
    const bool dielectric = m.fresnel == FresnelKind::Dielectric;
    if (dielectric)
      os << "float eta 1 4 " << num(m.eta) << "\n";
    else
      os << "color f0 " << rgb_text(to_rgb(m.f0, doc.channels)) << "\n";
    std::array<double, 3> a = m.alpha.size() == 1
                                  ? std::array<double, 3>{m.alpha[0], m.alpha[0], m.alpha[0]}
                                  : to_rgb(m.alpha, doc.channels);
    os << "float alpha_r 0.001 1 " << num(a[0]) << "\n";
    os << "float alpha_g 0.001 1 " << num(a[1]) << "\n";
    os << "float alpha_b 0.001 1 " << num(a[2]) << "\n";
    shader =
        "const float PI = 3.14159265358979323846;\n\n"
        "float D_ggx(float ch, float a)\n"
        "{\n"
        "    if (ch <= 0.0) return 0.0;\n"
        "    float a2 = a * a;\n"
        "    float t = ch * ch * (a2 - 1.0) + 1.0;\n"
        "    return a2 / (PI * t * t);\n"
        "}\n\n"
        "float Lambda_ggx(float c, float a)\n"
        "{\n"
        "    if (c >= 1.0) return 0.0;\n"
        "    float t2 = (1.0 - c * c) / (c * c);\n"
        "    return 0.5 * (sqrt(1.0 + a * a * t2) - 1.0);\n"
        "}\n\n"
        "float spec_ggx(float ch, float ci, float co, float a)\n"
        "{\n"
        "    float g2 = 1.0 / (1.0 + Lambda_ggx(ci, a) + Lambda_ggx(co, a));\n"
        "    return D_ggx(ch, a) * g2 / (4.0 * ci * co);\n"
        "}\n\n"
        "vec3 BRDF( vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y )\n"
        "{\n"
        "    float ci = dot(N, L);\n"
        "    float co = dot(N, V);\n"
        "    if (ci <= 0.0 || co <= 0.0) return vec3(0.0);\n"
        "    vec3 H = normalize(L + V);\n"
        "    float ch = dot(N, H);\n"
        "    float cd = clamp(dot(L, H), 0.0, 1.0);\n";
    if (dielectric)
      shader +=
          "    float g = sqrt(max(0.0, eta * eta - 1.0 + cd * cd));\n"
          "    float A = (g - cd) / (g + cd);\n"
          "    float B = (cd * (g + cd) - 1.0) / (cd * (g - cd) + 1.0);\n"
          "    vec3 F = vec3(0.5 * A * A * (1.0 + B * B));\n";
    else
      shader += "    vec3 F = f0 + (vec3(1.0) - f0) * pow(1.0 - cd, 5.0);\n";
    shader +=
        "    vec3 s = vec3(spec_ggx(ch, ci, co, alpha_r), spec_ggx(ch, ci, co, alpha_g),\n"
        "                  spec_ggx(ch, ci, co, alpha_b));\n"
        "    return kd / PI + ks * s * F;\n"
        "}\n";
  } else {
    throw Error("brdf-explorer export supports phong and ggx materials, not '" + doc.model + "'");
  }
  os << "::end parameters\n\n::begin shader\n\n" << shader << "\n::end shader\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = from_data ? *from_data : conv;
}

}  // namespace gonio::output::exporters
