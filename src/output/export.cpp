// Renderer exports of a material document: one writer per target format, sharing the model
// conversions of conversion.cpp and recording their error in each file.
#include "gonio/output/export.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/merl_export.hpp"
#include "gonio/output/mesh.hpp"

namespace gonio::output {

ExportFormat parse_export_format(std::string_view name) {
  for (ExportFormat f : kAllExportFormats)
    if (to_string(f) == name) return f;
  throw UsageError("unknown export format '" + std::string(name) +
                   "' (known: mtl, mitsuba, mitsuba3, pbrt, gltf, brdf-explorer, merl)");
}

std::string to_string(ExportFormat f) {
  switch (f) {
    case ExportFormat::Mtl:
      return "mtl";
    case ExportFormat::Mitsuba:
      return "mitsuba";
    case ExportFormat::Mitsuba3:
      return "mitsuba3";
    case ExportFormat::Pbrt:
      return "pbrt";
    case ExportFormat::Gltf:
      return "gltf";
    case ExportFormat::BrdfExplorer:
      return "brdf-explorer";
    case ExportFormat::Merl:
      return "merl";
  }
  return "unknown";
}

std::string default_extension(ExportFormat f) {
  switch (f) {
    case ExportFormat::Mtl:
      return ".mtl";
    case ExportFormat::Mitsuba:
      return ".xml";
    case ExportFormat::Mitsuba3:
      return ".xml";
    case ExportFormat::Pbrt:
      return ".pbrt";
    case ExportFormat::Gltf:
      return ".gltf";
    case ExportFormat::BrdfExplorer:
      return ".brdf";
    case ExportFormat::Merl:
      return ".binary";
  }
  return "";
}

std::string default_file_name(ExportFormat f, std::string_view stem) {
  const std::string ext = default_extension(f);
  bool shared = false;
  for (ExportFormat g : kAllExportFormats)
    if (g != f && default_extension(g) == ext) shared = true;
  std::string name(stem);
  if (shared) name += "-" + to_string(f);
  return name + ext;
}

nlohmann::json ExportReport::to_json() const {
  nlohmann::json j = {{"format", to_string(format)}, {"notes", notes}};
  j["files"] = nlohmann::json::array();
  for (const auto& f : files) j["files"].push_back(f.string());
  if (conversion) j["conversion"] = conversion->to_json();
  return j;
}

std::array<double, 3> to_rgb(const std::vector<double>& v, const std::vector<Channel>& ch) {
  if (v.size() == 1) return {v[0], v[0], v[0]};
  std::array<int, 3> idx = {-1, -1, -1};
  const char* names[3] = {"R", "G", "B"};
  for (std::size_t c = 0; c < ch.size() && c < v.size(); ++c)
    for (int k = 0; k < 3; ++k)
      if (ch[c].name == names[k]) idx[static_cast<std::size_t>(k)] = static_cast<int>(c);
  if (idx[0] >= 0 && idx[1] >= 0 && idx[2] >= 0)
    return {v[static_cast<std::size_t>(idx[0])], v[static_cast<std::size_t>(idx[1])],
            v[static_cast<std::size_t>(idx[2])]};
  if (v.size() == 3) return {v[0], v[1], v[2]};
  throw Error("material has " + std::to_string(v.size()) +
              " channels; renderer colours need channels R, G, B, three channels or one");
}

namespace {

std::string num(double v, int digits = 6) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

std::string rgb_text(const std::array<double, 3>& c, const char* sep = " ") {
  return num(c[0]) + sep + num(c[1]) + sep + num(c[2]);
}

double mean3(const std::array<double, 3>& c) {
  return (c[0] + c[1] + c[2]) / 3.0;
}

std::string xml_escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// A comment body may not contain "--" in XML.
std::string xml_comment_text(std::string s) {
  for (std::size_t p; (p = s.find("--")) != std::string::npos;) s.replace(p, 2, "- -");
  return s;
}

// Relative index of a dielectric with normal-incidence reflectance f0, and back.
double eta_from_f0(double f0) {
  const double r = std::sqrt(std::clamp(f0, 1e-4, 0.81));
  return (1 + r) / (1 - r);
}
double f0_from_eta(double eta) {
  return std::pow((eta - 1) / (eta + 1), 2);
}

// Where the source is a Phong model, its parameters; otherwise nullptr.
const PhongBrdf* as_phong(const BrdfPtr& b) {
  return dynamic_cast<const PhongBrdf*>(b.get());
}

std::string describe_source(const MaterialDoc& doc) {
  std::string s = doc.model;
  if (!doc.variant.empty()) s += " " + doc.variant;
  return s;
}

// --- classic / normalized Phong targets ---------------------------------------------------

struct PhongTarget {
  PhongModel model;
  ConversionReport conversion;
};

// The source as a Phong model of `variant` with one shared exponent (MTL and Mitsuba 0.6 both
// have a single exponent): exact when the source already is one, fitted otherwise.
PhongTarget phong_target(const MaterialDoc& doc, PhongVariant variant, const ExportOptions& opts,
                         std::vector<std::string>& notes) {
  const BrdfPtr src = make_brdf(doc);
  const PhongBrdf* ph = as_phong(src);
  PhongTarget t;
  if (ph && ph->model().variant == variant && ph->model().shared_ns()) {
    t.model = ph->model();
    t.conversion.source = describe_source(doc);
    t.conversion.target = "phong " + to_string(variant);
    t.conversion.exact = true;
    return t;
  }
  const BrdfPtr stripped = without_ambient(src);
  t.model = fit_phong_to(*stripped, variant, true, t.conversion, opts.conversion);
  if (ph) t.model.ka = ph->model().ka;  // the ambient term is carried separately where possible
  t.conversion.source = describe_source(doc);
  if (ph && !ph->model().shared_ns()) notes.push_back("per-channel ns fitted as one exponent");
  return t;
}

// --- GGX targets ----------------------------------------------------------------------------

struct GgxTarget {
  std::array<double, 3> kd, f0;
  double alpha = 0.1;
  ConversionReport conversion;
};

GgxTarget ggx_target(const MaterialDoc& doc, const ExportOptions& opts) {
  const BrdfPtr src = make_brdf(doc);
  GgxTarget t;
  const auto* gg = dynamic_cast<const GgxBrdf*>(src.get());
  if (gg && gg->model().fresnel == FresnelKind::Schlick && gg->model().alpha.size() == 1 &&
      std::all_of(gg->model().ks.begin(), gg->model().ks.end(), [](double k) { return k == 1; })) {
    t.kd = to_rgb(gg->model().kd, doc.channels);
    t.f0 = to_rgb(gg->model().f0, doc.channels);
    t.alpha = gg->model().alpha[0];
    t.conversion.source = describe_source(doc);
    t.conversion.target = "ggx (Lambert + GGX, Schlick f0)";
    t.conversion.exact = true;
    return t;
  }
  const BrdfPtr stripped = without_ambient(src);
  const GgxModel m = fit_ggx_to(*stripped, t.conversion, opts.conversion);
  t.conversion.source = describe_source(doc);
  if (as_phong(src)) {
    for (double ka : as_phong(src)->model().ka)
      if (ka > 0) t.conversion.note = "ambient ka dropped: the target has no ambient term";
  }
  t.kd = to_rgb(m.kd, doc.channels);
  std::vector<double> f0(m.f0.size());
  for (std::size_t c = 0; c < f0.size(); ++c) f0[c] = std::clamp(m.ks[c] * m.f0[c], 0.0, 1.0);
  t.f0 = to_rgb(f0, doc.channels);
  t.alpha = m.alpha[0];
  if (m.f0[0] == 1.0) {
    const std::string n =
        "best fit has a constant Fresnel factor; the renderer's Fresnel rises "
        "towards grazing angles from f0 = ks";
    t.conversion.note = t.conversion.note.empty() ? n : t.conversion.note + "; " + n;
  }
  return t;
}

// Below this diffuse albedo the material is written as a conductor.
constexpr double kMetalKd = 0.01;
bool metal_like(const GgxTarget& t) {
  return std::max({t.kd[0], t.kd[1], t.kd[2]}) < kMetalKd;
}

// --- writers --------------------------------------------------------------------------------

void export_mtl(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
                ExportReport& rep) {
  PhongTarget t = phong_target(doc, PhongVariant::Classic, opts, rep.notes);
  const auto ka = to_rgb(t.model.ka, doc.channels), kd = to_rgb(t.model.kd, doc.channels),
             ks = to_rgb(t.model.ks, doc.channels);
  double ns = t.model.ns[0];
  if (ns > 1000) {
    rep.notes.push_back("Ns " + num(ns) + " clamped to 1000, the conventional MTL range");
    ns = 1000;
  }
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": classic Phong, y = Ka + Kd cos_i + Ks cos_r^Ns\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << "newmtl " << opts.material_name << "\n";
  os << "Ka " << rgb_text(ka) << "\n";
  os << "Kd " << rgb_text(kd) << "\n";
  os << "Ks " << rgb_text(ks) << "\n";
  os << "Ns " << num(ns) << "\n";
  os << "d 1\n";
  os << "illum 2\n";
  // Both files or neither: the sphere's path is checked before the material is written.
  if (opts.obj) check_output_path(*opts.obj);
  write_file(out, os.str());
  rep.files.push_back(out);
  if (opts.obj) {
    ObjWriteOptions o;
    std::error_code ec;
    const auto rel = std::filesystem::relative(
        std::filesystem::absolute(out), std::filesystem::absolute(*opts.obj).parent_path(), ec);
    o.mtllib = ec || rel.empty() ? out.filename().string() : rel.generic_string();
    o.material = opts.material_name;
    o.comment = "gonio preview sphere using material " + opts.material_name;
    write_obj(*opts.obj, make_uv_sphere(32, 64), o);
    rep.files.push_back(*opts.obj);
  }
  rep.conversion = t.conversion;
}

void export_mitsuba(const MaterialDoc& doc, const std::filesystem::path& out,
                    const ExportOptions& opts, ExportReport& rep) {
  PhongTarget t = phong_target(doc, PhongVariant::Normalized, opts, rep.notes);
  if (std::any_of(t.model.ka.begin(), t.model.ka.end(), [](double v) { return v > 0; }))
    rep.notes.push_back("ambient ka dropped: the phong BSDF has no ambient term");
  const auto kd = to_rgb(t.model.kd, doc.channels), ks = to_rgb(t.model.ks, doc.channels);
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION
     << ": normalized Phong, f_r = kd / pi + ks (n + 2) / (2 pi) cos_r^n -->\n";
  os << "<!-- conversion: " << xml_comment_text(t.conversion.summary()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << xml_comment_text(n) << " -->\n";
  os << "<scene version=\"0.6.0\">\n";
  os << "  <bsdf type=\"phong\" id=\"" << xml_escape(opts.material_name) << "\">\n";
  os << "    <rgb name=\"diffuseReflectance\" value=\"" << rgb_text(kd, ", ") << "\"/>\n";
  os << "    <rgb name=\"specularReflectance\" value=\"" << rgb_text(ks, ", ") << "\"/>\n";
  os << "    <float name=\"exponent\" value=\"" << num(t.model.ns[0]) << "\"/>\n";
  os << "  </bsdf>\n";
  os << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

void export_mitsuba3(const MaterialDoc& doc, const std::filesystem::path& out,
                     const ExportOptions& opts, ExportReport& rep) {
  GgxTarget t = ggx_target(doc, opts);
  std::ostringstream body;
  const std::string id = xml_escape(opts.material_name);
  if (metal_like(t)) {
    body << "  <bsdf type=\"roughconductor\" id=\"" << id << "\">\n";
    body << "    <string name=\"distribution\" value=\"ggx\"/>\n";
    body << "    <float name=\"alpha\" value=\"" << num(t.alpha) << "\"/>\n";
    body << "    <string name=\"material\" value=\"none\"/>\n";
    body << "    <rgb name=\"specular_reflectance\" value=\"" << rgb_text(t.f0, ", ") << "\"/>\n";
    body << "  </bsdf>\n";
    rep.notes.push_back("diffuse albedo below " + num(kMetalKd) +
                        ": written as a perfect conductor scaled by f0 (no Fresnel rise)");
  } else {
    const double f0m = std::max(1e-4, mean3(t.f0));
    const double eta = eta_from_f0(f0m);
    const double f0e = f0_from_eta(eta);
    const std::array<double, 3> tint = {t.f0[0] / f0e, t.f0[1] / f0e, t.f0[2] / f0e};
    body << "  <bsdf type=\"roughplastic\" id=\"" << id << "\">\n";
    body << "    <string name=\"distribution\" value=\"ggx\"/>\n";
    body << "    <float name=\"alpha\" value=\"" << num(t.alpha) << "\"/>\n";
    body << "    <float name=\"int_ior\" value=\"" << num(eta) << "\"/>\n";
    body << "    <float name=\"ext_ior\" value=\"1\"/>\n";
    body << "    <rgb name=\"diffuse_reflectance\" value=\"" << rgb_text(t.kd, ", ") << "\"/>\n";
    body << "    <rgb name=\"specular_reflectance\" value=\"" << rgb_text(tint, ", ") << "\"/>\n";
    body << "    <boolean name=\"nonlinear\" value=\"false\"/>\n";
    body << "  </bsdf>\n";
    rep.notes.push_back(
        "int_ior from the mean f0; specular_reflectance carries the f0 tint; "
        "roughplastic's internal scattering differs from a plain Lambert base");
  }
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION << ": GGX microfacet material fitted to the source -->\n";
  os << "<!-- conversion: " << xml_comment_text(t.conversion.summary()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << xml_comment_text(n) << " -->\n";
  os << "<scene version=\"3.0.0\">\n" << body.str() << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

void export_pbrt(const MaterialDoc& doc, const std::filesystem::path& out,
                 const ExportOptions& opts, ExportReport& rep) {
  GgxTarget t = ggx_target(doc, opts);
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": pbrt-v4 material fitted to the source\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  std::ostringstream body;
  body << "MakeNamedMaterial \"" << opts.material_name << "\"\n";
  if (metal_like(t)) {
    body << "    \"string type\" [ \"conductor\" ]\n";
    body << "    \"rgb reflectance\" [ " << rgb_text(t.f0) << " ]\n";
    rep.notes.push_back("diffuse albedo below " + num(kMetalKd) +
                        ": written as a conductor with reflectance f0");
  } else {
    const double eta = eta_from_f0(std::max(1e-4, mean3(t.f0)));
    body << "    \"string type\" [ \"coateddiffuse\" ]\n";
    body << "    \"rgb reflectance\" [ " << rgb_text(t.kd) << " ]\n";
    body << "    \"float eta\" [ " << num(eta) << " ]\n";
    body << "    \"float thickness\" [ 0.01 ]\n";
    rep.notes.push_back("coateddiffuse has an uncoloured dielectric coat: eta from the mean f0");
  }
  body << "    \"float roughness\" [ " << num(t.alpha) << " ]\n";
  body << "    \"bool remaproughness\" [ false ]\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << body.str();
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

// glTF 2.0: a UV sphere (POSITION, NORMAL, TEXCOORD_0, uint16 indices) with the material.
void export_gltf(const MaterialDoc& doc, const std::filesystem::path& out,
                 const ExportOptions& opts, ExportReport& rep) {
  GgxTarget t = ggx_target(doc, opts);
  const Mesh mesh = make_uv_sphere(32, 64);
  const std::size_t nv = mesh.vertex_count();
  std::vector<std::uint8_t> buf;
  auto put_f32 = [&](float f) {
    std::uint8_t b[4];
    std::memcpy(b, &f, 4);
    buf.insert(buf.end(), b, b + 4);
  };
  Vec3 lo = Vec3::Constant(HUGE_VAL), hi = Vec3::Constant(-HUGE_VAL);
  for (const Vec3& p : mesh.positions) {
    for (int k = 0; k < 3; ++k) {
      const float f = static_cast<float>(p[k]);
      put_f32(f);
      lo[k] = std::min(lo[k], static_cast<double>(f));
      hi[k] = std::max(hi[k], static_cast<double>(f));
    }
  }
  const std::size_t normals_offset = buf.size();
  for (const Vec3& n : mesh.normals) {
    const Vec3 u = n.normalized();
    for (int k = 0; k < 3; ++k) put_f32(static_cast<float>(u[k]));
  }
  const std::size_t uv_offset = buf.size();
  for (const auto& uv : mesh.uvs) {
    put_f32(static_cast<float>(uv[0]));
    put_f32(static_cast<float>(1.0 - uv[1]));  // glTF's v runs downwards
  }
  const std::size_t index_offset = buf.size();
  for (const auto& tri : mesh.triangles)
    for (int i : tri) {
      const auto v = static_cast<std::uint16_t>(i);
      buf.push_back(static_cast<std::uint8_t>(v & 0xff));
      buf.push_back(static_cast<std::uint8_t>(v >> 8));
    }
  const std::size_t index_bytes = buf.size() - index_offset;
  while (buf.size() % 4) buf.push_back(0);

  using nlohmann::json;
  const double f0m = std::max(1e-4, mean3(t.f0));
  const double ior = eta_from_f0(f0m);
  const double f0e = f0_from_eta(ior);
  auto clamp01 = [](double v) { return std::clamp(v, 0.0, 1.0); };
  json conv = t.conversion.to_json();
  json material = {
      {"name", opts.material_name},
      {"pbrMetallicRoughness",
       {{"baseColorFactor", {clamp01(t.kd[0]), clamp01(t.kd[1]), clamp01(t.kd[2]), 1.0}},
        {"metallicFactor", 0.0},
        {"roughnessFactor", clamp01(std::sqrt(t.alpha))}}},
      {"extensions",
       {{"KHR_materials_ior", {{"ior", ior}}},
        {"KHR_materials_specular",
         {{"specularFactor", 1.0},
          {"specularColorFactor", {t.f0[0] / f0e, t.f0[1] / f0e, t.f0[2] / f0e}}}}}},
      {"extras", {{"gonio_conversion", conv}, {"gonio_source", to_json(doc)}}}};
  if (metal_like(t)) {
    material["pbrMetallicRoughness"]["baseColorFactor"] = {clamp01(t.f0[0]), clamp01(t.f0[1]),
                                                           clamp01(t.f0[2]), 1.0};
    material["pbrMetallicRoughness"]["metallicFactor"] = 1.0;
    material.erase("extensions");
    rep.notes.push_back("diffuse albedo below " + num(kMetalKd) +
                        ": written as a metal with base colour f0");
  }
  const bool glb = out.extension() == ".glb";
  json buffer = {{"byteLength", buf.size()}};
  if (!glb) buffer["uri"] = data_uri("application/octet-stream", buf);
  json gltf = {
      {"asset",
       {{"version", "2.0"},
        {"generator", std::string("gonio ") + GONIO_VERSION},
        {"extras", {{"gonio_conversion", conv}}}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "gonio_sphere"}}}},
      {"meshes",
       {{{"name", "sphere"},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"TEXCOORD_0", 2}}},
            {"indices", 3},
            {"material", 0},
            {"mode", 4}}}}}}},
      {"materials", {material}},
      {"buffers", {buffer}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", nv * 12}, {"target", 34962}},
        {{"buffer", 0}, {"byteOffset", normals_offset}, {"byteLength", nv * 12}, {"target", 34962}},
        {{"buffer", 0}, {"byteOffset", uv_offset}, {"byteLength", nv * 8}, {"target", 34962}},
        {{"buffer", 0},
         {"byteOffset", index_offset},
         {"byteLength", index_bytes},
         {"target", 34963}}}},
      {"accessors",
       {{{"bufferView", 0},
         {"componentType", 5126},
         {"count", nv},
         {"type", "VEC3"},
         {"min", {lo.x(), lo.y(), lo.z()}},
         {"max", {hi.x(), hi.y(), hi.z()}}},
        {{"bufferView", 1}, {"componentType", 5126}, {"count", nv}, {"type", "VEC3"}},
        {{"bufferView", 2}, {"componentType", 5126}, {"count", nv}, {"type", "VEC2"}},
        {{"bufferView", 3},
         {"componentType", 5123},
         {"count", mesh.triangles.size() * 3},
         {"type", "SCALAR"}}}}};
  if (!metal_like(t)) gltf["extensionsUsed"] = {"KHR_materials_ior", "KHR_materials_specular"};
  if (!rep.notes.empty()) gltf["asset"]["extras"]["gonio_notes"] = rep.notes;
  if (!glb) {
    write_file(out, gltf.dump(2) + "\n");
  } else {
    std::string js = gltf.dump();
    while (js.size() % 4) js += ' ';
    std::vector<std::uint8_t> bin;
    auto put_u32 = [&](std::uint32_t v) {
      for (int k = 0; k < 4; ++k) bin.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
    };
    const std::size_t total = 12 + 8 + js.size() + 8 + buf.size();
    put_u32(0x46546C67u);  // "glTF"
    put_u32(2);
    put_u32(static_cast<std::uint32_t>(total));
    put_u32(static_cast<std::uint32_t>(js.size()));
    put_u32(0x4E4F534Au);  // "JSON"
    bin.insert(bin.end(), js.begin(), js.end());
    put_u32(static_cast<std::uint32_t>(buf.size()));
    put_u32(0x004E4942u);  // "BIN\0"
    bin.insert(bin.end(), buf.begin(), buf.end());
    write_file(out, bin);
  }
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

// BRDF Explorer analytic file evaluating the source model itself (Phong or GGX), so no
// conversion is needed.
void export_brdf_explorer(const MaterialDoc& doc, const std::filesystem::path& out,
                          const ExportOptions& /*opts*/, ExportReport& rep) {
  const BrdfPtr src = make_brdf(doc);
  std::ostringstream os;
  os << "analytic\n\n";
  os << "# gonio " << GONIO_VERSION << ": " << describe_source(doc) << " material\n";
  os << "# f_r in 1/sr; L towards the light, V towards the viewer.\n\n";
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
  rep.conversion = conv;
}

void export_merl(const MaterialDoc& doc, const std::filesystem::path& out,
                 const ExportOptions& /*opts*/, ExportReport& rep) {
  const BrdfPtr src = make_brdf(doc);
  write_merl_table(out, *src);
  ConversionReport conv;
  conv.source = describe_source(doc);
  conv.target = "MERL table (90 x 90 x 180 cells, tabulated at cell centres)";
  conv.exact = true;
  rep.files.push_back(out);
  rep.conversion = conv;
}

}  // namespace

ExportReport export_material(const MaterialDoc& doc, ExportFormat format,
                             const std::filesystem::path& out, const ExportOptions& opts) {
  ExportReport rep;
  rep.format = format;
  if (opts.material_name.empty() ||
      opts.material_name.find_first_of(" \t\r\n\"<>&") != std::string::npos)
    throw UsageError("material name '" + opts.material_name +
                     "' must be non-empty without spaces, quotes or markup characters");
  if (opts.obj && format != ExportFormat::Mtl)
    throw UsageError("--obj is only meaningful with --to mtl");
  switch (format) {
    case ExportFormat::Mtl:
      export_mtl(doc, out, opts, rep);
      break;
    case ExportFormat::Mitsuba:
      export_mitsuba(doc, out, opts, rep);
      break;
    case ExportFormat::Mitsuba3:
      export_mitsuba3(doc, out, opts, rep);
      break;
    case ExportFormat::Pbrt:
      export_pbrt(doc, out, opts, rep);
      break;
    case ExportFormat::Gltf:
      export_gltf(doc, out, opts, rep);
      break;
    case ExportFormat::BrdfExplorer:
      export_brdf_explorer(doc, out, opts, rep);
      break;
    case ExportFormat::Merl:
      export_merl(doc, out, opts, rep);
      break;
  }
  return rep;
}

}  // namespace gonio::output
