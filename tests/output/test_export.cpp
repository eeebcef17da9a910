// Export tests with real consumers: Assimp loads the MTL + OBJ, the Khronos glTF-Validator checks
// the glTF asset, expat parses the XML outputs, the .brdf file is checked against BRDF
// Explorer's grammar, the MERL table is read back by the store; the conversion fits are checked
// against known answers and against an independent recomputation of their error.
#include <assimp/cimport.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <expat.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/output/conversion.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/merl_export.hpp"
#include "gonio/store/merl.hpp"

#include "../test_tools.hpp"
#include "output_test_util.hpp"

using namespace gonio::store;

using namespace gonio;
using namespace gonio::output;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  return test::output_temp_dir("gonio_export_tests");
}
using test::slurp;

MaterialDoc phong_doc(PhongVariant v, double ns = 40) {
  PhongModel m(v, 3, true);
  m.ka = {0.01, 0.01, 0.01};
  m.kd = {0.5, 0.3, 0.2};
  m.ks = {0.4, 0.35, 0.3};
  m.ns = {ns};
  return material_from_phong(m, rgb_channels());
}

// A minimal DOM from expat: element name, attributes, children; throws on malformed XML.
struct XmlNode {
  std::string name;
  std::map<std::string, std::string> attrs;
  std::vector<std::unique_ptr<XmlNode>> children;
  const XmlNode* child(const std::string& n) const {
    for (const auto& c : children)
      if (c->name == n) return c.get();
    return nullptr;
  }
  // The child element with attribute name="...".
  const XmlNode* named(const std::string& n) const {
    for (const auto& c : children)
      if (c->attrs.count("name") && c->attrs.at("name") == n) return c.get();
    return nullptr;
  }
};

std::unique_ptr<XmlNode> parse_xml(const std::string& text) {
  struct State {
    std::unique_ptr<XmlNode> root;
    std::vector<XmlNode*> stack;
  } st;
  XML_Parser p = XML_ParserCreate("UTF-8");
  XML_SetUserData(p, &st);
  XML_SetElementHandler(
      p,
      [](void* ud, const XML_Char* name, const XML_Char** atts) {
        auto* s = static_cast<State*>(ud);
        auto node = std::make_unique<XmlNode>();
        node->name = name;
        for (int i = 0; atts[i]; i += 2) node->attrs[atts[i]] = atts[i + 1];
        XmlNode* raw = node.get();
        if (s->stack.empty())
          s->root = std::move(node);
        else
          s->stack.back()->children.push_back(std::move(node));
        s->stack.push_back(raw);
      },
      [](void* ud, const XML_Char*) { static_cast<State*>(ud)->stack.pop_back(); });
  const bool ok = XML_Parse(p, text.data(), static_cast<int>(text.size()), 1) != XML_STATUS_ERROR;
  std::string err = ok ? "" : XML_ErrorString(XML_GetErrorCode(p));
  XML_ParserFree(p);
  if (!ok) throw std::runtime_error("XML parse error: " + err);
  return std::move(st.root);
}

std::vector<double> numbers(const std::string& s) {
  std::vector<double> v;
  std::string t = s;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream is(t);
  for (double x; is >> x;) v.push_back(x);
  return v;
}

// The "RMS relative error X%" figure written into a comment.
double recorded_error(const std::string& text) {
  std::smatch m;
  const std::regex re("RMS relative error ([0-9.eE+-]+)%");
  if (!std::regex_search(text, m, re)) return -1;
  return std::stod(m[1]) / 100.0;
}

}  // namespace

TEST(Conversion, RecoversANormalizedPhongSourceExactly) {
  const auto src = make_brdf(phong_doc(PhongVariant::Normalized, 80));
  const auto stripped = without_ambient(src);
  ConversionReport rep;
  const PhongModel m = fit_phong_to(*stripped, PhongVariant::Normalized, true, rep);
  EXPECT_LT(rep.rms_relative, 1e-6);
  EXPECT_NEAR(m.ns[0], 80, 1e-3);
  EXPECT_NEAR(m.kd[0], 0.5, 1e-6);
  EXPECT_NEAR(m.ks[2], 0.3, 1e-6);
  EXPECT_GT(rep.samples, 1000u);
}

TEST(Conversion, RecoversAGgxSourceAndReportsTheSameErrorAsAnIndependentCheck) {
  GgxModel g;
  g.kd = {0.4, 0.3, 0.2};
  g.ks = {1, 1, 1};
  g.f0 = {0.05, 0.04, 0.03};
  g.alpha = {0.15};
  const GgxBrdf src(g, rgb_channels());
  ConversionReport rep;
  const GgxModel m = fit_ggx_to(src, rep);
  EXPECT_LT(rep.rms_relative, 1e-5);
  EXPECT_NEAR(m.alpha[0], 0.15, 1e-4);
  EXPECT_NEAR(m.f0[0], 0.05, 1e-4);
  EXPECT_NEAR(m.kd[2], 0.2, 1e-4);

  // Phong -> GGX: the reported error equals relative_rms between source and result.
  const auto ph = without_ambient(make_brdf(phong_doc(PhongVariant::Classic)));
  ConversionReport r2;
  const GgxModel fitted = fit_ggx_to(*ph, r2);
  const GgxBrdf fb(fitted, rgb_channels());
  EXPECT_NEAR(relative_rms(*ph, fb, hemisphere_sampling()), r2.rms_relative, 1e-9);
  EXPECT_GT(r2.rms_relative, 0.001);  // Phong is not GGX
  EXPECT_LT(r2.rms_relative, 0.5);
  // It beats Walter et al.'s closed form alpha = sqrt(2 / (ns + 2)) at the fitted kd and f0.
  GgxModel walter = fitted;
  walter.alpha = {std::sqrt(2.0 / 42.0)};
  EXPECT_LT(r2.rms_relative,
            relative_rms(*ph, GgxBrdf(walter, rgb_channels()), hemisphere_sampling()));
}

TEST(ExportMtl, AssimpLoadsMaterialAndSphere) {
  const auto dir = temp_dir();
  const MaterialDoc doc = phong_doc(PhongVariant::Classic, 40);
  ExportOptions opts;
  opts.obj = dir / "sphere.obj";
  const ExportReport rep = export_material(doc, ExportFormat::Mtl, dir / "mat.mtl", opts);
  ASSERT_TRUE(rep.conversion);
  EXPECT_FALSE(rep.conversion->exact);  // MTL's consumers render Lambert + Blinn-Phong
  ASSERT_EQ(rep.files.size(), 2u);

  const aiScene* scene =
      aiImportFile((dir / "sphere.obj").c_str(), aiProcess_ValidateDataStructure);
  ASSERT_NE(scene, nullptr) << aiGetErrorString();
  ASSERT_GE(scene->mNumMeshes, 1u);
  EXPECT_GT(scene->mMeshes[0]->mNumFaces, 1000u);
  EXPECT_TRUE(scene->mMeshes[0]->HasNormals());
  const aiMaterial* mat = scene->mMaterials[scene->mMeshes[0]->mMaterialIndex];
  aiString name;
  ASSERT_EQ(mat->Get(AI_MATKEY_NAME, name), AI_SUCCESS);
  EXPECT_STREQ(name.C_Str(), "gonio_material");
  aiColor3D kd, ks, ka;
  float shininess = 0;
  int model = 0;
  ASSERT_EQ(mat->Get(AI_MATKEY_COLOR_DIFFUSE, kd), AI_SUCCESS);
  ASSERT_EQ(mat->Get(AI_MATKEY_COLOR_SPECULAR, ks), AI_SUCCESS);
  ASSERT_EQ(mat->Get(AI_MATKEY_COLOR_AMBIENT, ka), AI_SUCCESS);
  ASSERT_EQ(mat->Get(AI_MATKEY_SHININESS, shininess), AI_SUCCESS);
  ASSERT_EQ(mat->Get(AI_MATKEY_SHADING_MODEL, model), AI_SUCCESS);
  // The hue of the source's diffuse colour, within [0, 1]; no ambient; Ns in MTL's range.
  EXPECT_GT(kd.r, kd.g);
  EXPECT_GT(kd.g, kd.b);
  EXPECT_GT(kd.b, 0.1f);
  EXPECT_LE(kd.r, 1.0f);
  EXPECT_LE(ks.r, 1.0f);
  EXPECT_GE(ks.b, 0.0f);
  EXPECT_FLOAT_EQ(ka.g, 0.0f);
  EXPECT_GE(shininess, 1.0f);
  EXPECT_LE(shininess, 1000.0f);
  EXPECT_EQ(model, aiShadingMode_Phong);  // illum 2
  aiReleaseImport(scene);
}

TEST(ExportMtl, NormalizedSourceIsFittedAndTheErrorRecorded) {
  const auto dir = temp_dir();
  const MaterialDoc doc = phong_doc(PhongVariant::Normalized, 60);
  const ExportReport rep = export_material(doc, ExportFormat::Mtl, dir / "n.mtl");
  ASSERT_TRUE(rep.conversion);
  EXPECT_FALSE(rep.conversion->exact);
  const std::string text = slurp(dir / "n.mtl");
  const double recorded = recorded_error(text);
  EXPECT_NEAR(recorded, rep.conversion->rms_relative, 1e-3 * rep.conversion->rms_relative + 1e-9);
  EXPECT_GT(recorded, 0.0);
}

TEST(ExportMitsuba, NormalizedIsExactAndParses) {
  const auto dir = temp_dir();
  MaterialDoc doc = phong_doc(PhongVariant::Normalized, 55);
  doc.params["ka"] = {0.0, 0.0, 0.0};  // no ambient term: exactly Mitsuba 0.6's phong
  const ExportReport rep = export_material(doc, ExportFormat::Mitsuba, dir / "m.xml");
  EXPECT_TRUE(rep.conversion->exact);
  const auto root = parse_xml(slurp(dir / "m.xml"));
  EXPECT_EQ(root->name, "scene");
  EXPECT_EQ(root->attrs.at("version"), "0.6.0");
  const XmlNode* bsdf = root->child("bsdf");
  ASSERT_NE(bsdf, nullptr);
  EXPECT_EQ(bsdf->attrs.at("type"), "phong");
  ASSERT_NE(bsdf->named("diffuseReflectance"), nullptr);
  EXPECT_EQ(numbers(bsdf->named("diffuseReflectance")->attrs.at("value")),
            (std::vector<double>{0.5, 0.3, 0.2}));
  EXPECT_EQ(numbers(bsdf->named("specularReflectance")->attrs.at("value")),
            (std::vector<double>{0.4, 0.35, 0.3}));
  EXPECT_EQ(bsdf->named("exponent")->name, "float");
  EXPECT_EQ(std::stod(bsdf->named("exponent")->attrs.at("value")), 55.0);
}

TEST(ExportMitsuba, ClassicIsFittedAndTheRecordedErrorMatchesARecomputation) {
  const auto dir = temp_dir();
  const MaterialDoc doc = phong_doc(PhongVariant::Classic, 40);
  export_material(doc, ExportFormat::Mitsuba, dir / "c.xml");
  const std::string text = slurp(dir / "c.xml");
  const auto root = parse_xml(text);
  const XmlNode* bsdf = root->child("bsdf");
  ASSERT_NE(bsdf, nullptr);
  PhongModel m(PhongVariant::Normalized, 3, true);
  m.kd = numbers(bsdf->named("diffuseReflectance")->attrs.at("value"));
  m.ks = numbers(bsdf->named("specularReflectance")->attrs.at("value"));
  m.ns = {std::stod(bsdf->named("exponent")->attrs.at("value"))};
  const PhongBrdf parsed(m, rgb_channels());
  // The source with its ambient term: the fit takes the light ka stands for into kd.
  const auto src = make_brdf(doc);
  const double recomputed = relative_rms(*src, parsed, hemisphere_sampling());
  const double recorded = recorded_error(text);
  ASSERT_GT(recorded, 0);
  EXPECT_NEAR(recomputed, recorded, 0.01 * recorded + 1e-4);
  EXPECT_LT(recorded, 0.3);
  EXPECT_NE(text.find("ambient term ka went into the fit"), std::string::npos);
  EXPECT_NE(text.find("exporting from the measured data does better"), std::string::npos);
  EXPECT_NE(text.find("fidelity E"), std::string::npos);
}

TEST(ExportMitsuba3, BlendOfDiffuseAndRoughConductorParses) {
  const auto dir = temp_dir();
  const ExportReport rep =
      export_material(phong_doc(PhongVariant::Classic), ExportFormat::Mitsuba3, dir / "m3.xml");
  const auto root = parse_xml(slurp(dir / "m3.xml"));
  EXPECT_EQ(root->attrs.at("version"), "3.0.0");
  const XmlNode* bsdf = root->child("bsdf");
  ASSERT_NE(bsdf, nullptr);
  EXPECT_EQ(bsdf->attrs.at("type"), "blendbsdf");
  const double weight = std::stod(bsdf->named("weight")->attrs.at("value"));
  EXPECT_GE(weight, 0.0);
  EXPECT_LE(weight, 1.0);
  ASSERT_EQ(bsdf->children.size(), 3u);  // weight, diffuse, roughconductor
  const XmlNode* diffuse = bsdf->children[1].get();
  const XmlNode* conductor = bsdf->children[2].get();
  EXPECT_EQ(diffuse->attrs.at("type"), "diffuse");
  EXPECT_EQ(conductor->attrs.at("type"), "roughconductor");
  EXPECT_EQ(conductor->named("distribution")->attrs.at("value"), "ggx");
  const double alpha = std::stod(conductor->named("alpha")->attrs.at("value"));
  EXPECT_GT(alpha, 0.05);
  EXPECT_LT(alpha, 0.5);
  EXPECT_GT(std::stod(conductor->named("eta")->attrs.at("value")), 1.0);
  const auto kd = numbers(diffuse->named("reflectance")->attrs.at("value"));
  ASSERT_EQ(kd.size(), 3u);
  EXPECT_GT(kd[0], kd[1]);
  EXPECT_GT(kd[1], kd[2]);
  for (double v : kd) EXPECT_LE(v, 1.0);
  EXPECT_FALSE(rep.conversion->exact);
  EXPECT_GT(recorded_error(slurp(dir / "m3.xml")), 0);
}

TEST(ExportPbrt, MixOfDiffuseAndConductorStatements) {
  const auto dir = temp_dir();
  export_material(phong_doc(PhongVariant::Classic), ExportFormat::Pbrt, dir / "m.pbrt");
  const std::string text = slurp(dir / "m.pbrt");
  // Every non-comment line: a MakeNamedMaterial statement, then "type name" [ values ].
  std::istringstream is(text);
  std::string line, current;
  std::map<std::string, std::map<std::string, std::string>> materials;
  const std::regex statement("^MakeNamedMaterial \"(\\w+)\"$");
  const std::regex param("^\\s+\"(\\w+) ([\\w.]+)\" \\[ (.+) \\]$");
  while (std::getline(is, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::smatch m;
    if (std::regex_match(line, m, statement)) {
      current = m[1];
      continue;
    }
    ASSERT_TRUE(std::regex_match(line, m, param)) << line;
    ASSERT_FALSE(current.empty()) << line;
    materials[current][m[1].str() + " " + m[2].str()] = m[3];
  }
  ASSERT_EQ(materials.size(), 3u);
  auto& mix = materials["gonio_material"];
  EXPECT_EQ(mix["string type"], "\"mix\"");
  EXPECT_EQ(mix["string materials"], "\"gonio_material_diffuse\" \"gonio_material_conductor\"");
  const double amount = numbers(mix["float amount"]).at(0);
  EXPECT_GE(amount, 0.0);
  EXPECT_LE(amount, 1.0);
  auto& diffuse = materials["gonio_material_diffuse"];
  EXPECT_EQ(diffuse["string type"], "\"diffuse\"");
  const auto kd = numbers(diffuse["rgb reflectance"]);
  ASSERT_EQ(kd.size(), 3u);
  EXPECT_GT(kd[0], kd[2]);
  auto& conductor = materials["gonio_material_conductor"];
  EXPECT_EQ(conductor["string type"], "\"conductor\"");
  EXPECT_EQ(conductor["bool remaproughness"], "false");
  EXPECT_GT(numbers(conductor["float roughness"]).at(0), 0.0);
  for (double r : numbers(conductor["rgb reflectance"])) EXPECT_LE(r, 1.0);
}

namespace {

// Runs the Khronos glTF-Validator on a file and returns its report (JSON); throws, naming the
// Debian package or the set-up step, when node or the validator is missing.
nlohmann::json validate_gltf(const fs::path& file) {
  if (!test::have_command("node")) throw std::runtime_error(test::missing_tool_message("node"));
  const fs::path tools = GONIO_JS_TOOLS;
  if (!fs::exists(tools / "node_modules" / "gltf-validator" / "package.json"))
    throw std::runtime_error(test::missing_tool_message("gltf-validator") +
                             "; scripts/setup-js installs it into tools/js");
  const fs::path script = temp_dir() / "validate.js";
  {
    std::ofstream s(script);
    s << "const validator = require(process.argv[2]);\n"
         "const fs = require('fs');\n"
         "const data = new Uint8Array(fs.readFileSync(process.argv[3]));\n"
         "validator.validateBytes(data, {maxIssues: 100})\n"
         "  .then((r) => { console.log(JSON.stringify(r)); })\n"
         "  .catch((e) => { console.error(String(e)); process.exit(2); });\n";
  }
  const fs::path out = temp_dir() / "validate.out";
  const std::string cmd = "node '" + script.string() + "' '" +
                          (tools / "node_modules" / "gltf-validator").string() + "' '" +
                          file.string() + "' > '" + out.string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string text = slurp(out);
  if (rc != 0)
    throw std::runtime_error("glTF-Validator failed to run (run scripts/setup-js): " + text);
  return nlohmann::json::parse(text);
}

}  // namespace

TEST(ExportGltf, KhronosValidatorReportsNoErrors) {
  const auto dir = temp_dir();
  for (const char* name : {"m.gltf", "m.glb"}) {
    const ExportReport rep =
        export_material(phong_doc(PhongVariant::Classic), ExportFormat::Gltf, dir / name);
    const nlohmann::json r = validate_gltf(dir / name);
    ASSERT_TRUE(r.is_object());
    EXPECT_EQ(r["issues"]["numErrors"], 0) << r["issues"].dump(2);
    EXPECT_EQ(r["issues"]["numWarnings"], 0) << r["issues"].dump(2);
    EXPECT_EQ(r["info"]["version"], "2.0");
    EXPECT_FALSE(rep.conversion->exact);
  }
  const nlohmann::json g = nlohmann::json::parse(slurp(dir / "m.gltf"));
  const auto& mat = g["materials"][0];
  EXPECT_GE(mat["pbrMetallicRoughness"]["metallicFactor"].get<double>(), 0.0);
  EXPECT_LE(mat["pbrMetallicRoughness"]["metallicFactor"].get<double>(), 1.0);
  EXPECT_TRUE(mat["extensions"].contains("KHR_materials_specular"));
  EXPECT_TRUE(mat["extensions"].contains("KHR_materials_ior"));
  EXPECT_GT(mat["extras"]["gonio_conversion"]["rms_relative"].get<double>(), 0.0);
  EXPECT_GT(mat["extras"]["fidelity"]["E"].get<double>(), 0.0);
  // The red-orange source stays red-orange.
  const auto base = mat["pbrMetallicRoughness"]["baseColorFactor"];
  EXPECT_GT(base[0].get<double>(), base[1].get<double>());
  EXPECT_GT(base[1].get<double>(), base[2].get<double>());
  // The validator must also catch a broken asset: an accessor past the end of its buffer.
  nlohmann::json bad = g;
  bad["accessors"][0]["count"] = 1000000;
  std::ofstream(dir / "bad.gltf") << bad.dump();
  const nlohmann::json rb = validate_gltf(dir / "bad.gltf");
  EXPECT_GT(rb["issues"]["numErrors"].get<int>(), 0);
}

namespace {

// BRDF Explorer's analytic grammar: "analytic" first, a parameters block of float / bool /
// color lines, a shader block defining vec3 BRDF(vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y).
void check_brdf_grammar(const std::string& text, std::map<std::string, std::vector<double>>& params,
                        std::string& shader) {
  std::istringstream is(text);
  std::string line;
  ASSERT_TRUE(std::getline(is, line));
  ASSERT_EQ(line, "analytic");
  enum { Outside, Params, Shader } state = Outside;
  int blocks = 0;
  const std::string num = "-?[0-9]+(\\.[0-9]*)?([eE][-+]?[0-9]+)?";
  const std::regex fl("^float (\\w+) (" + num + ") (" + num + ") (" + num + ")$");
  const std::regex bo("^bool (\\w+) ([01])$");
  const std::regex co("^color (\\w+) (" + num + ") (" + num + ") (" + num + ")$");
  while (std::getline(is, line)) {
    if (state != Shader && (line.empty() || line[0] == '#')) continue;
    if (line == "::begin parameters") {
      ASSERT_EQ(state, Outside);
      state = Params;
    } else if (line == "::end parameters") {
      ASSERT_EQ(state, Params);
      state = Outside;
      ++blocks;
    } else if (line == "::begin shader") {
      ASSERT_EQ(state, Outside);
      state = Shader;
    } else if (line == "::end shader") {
      ASSERT_EQ(state, Shader);
      state = Outside;
      ++blocks;
    } else if (state == Params) {
      std::smatch m;
      if (std::regex_match(line, m, fl)) {
        const double lo = std::stod(m[2]), hi = std::stod(m[5]), def = std::stod(m[8]);
        EXPECT_LE(lo, def) << line;
        EXPECT_LE(def, hi) << line;
        params[m[1]] = {def};
      } else if (std::regex_match(line, m, bo)) {
        params[m[1]] = {std::stod(m[2])};
      } else if (std::regex_match(line, m, co)) {
        params[m[1]] = {std::stod(m[2]), std::stod(m[5]), std::stod(m[8])};
      } else {
        ADD_FAILURE() << "not a parameter line: " << line;
      }
    } else if (state == Shader) {
      shader += line + "\n";
    } else {
      ADD_FAILURE() << "text outside the blocks: " << line;
    }
  }
  EXPECT_EQ(state, Outside);
  EXPECT_EQ(blocks, 2);
  EXPECT_TRUE(std::regex_search(
      shader, std::regex("vec3\\s+BRDF\\s*\\(\\s*vec3\\s+L\\s*,\\s*vec3\\s+V\\s*,\\s*vec3\\s+N\\s*,"
                         "\\s*vec3\\s+X\\s*,\\s*vec3\\s+Y\\s*\\)")));
  int depth = 0;
  for (char c : shader) {
    depth += c == '{' ? 1 : c == '}' ? -1 : 0;
    ASSERT_GE(depth, 0);
  }
  EXPECT_EQ(depth, 0);
  for (const auto& [name, v] : params)
    EXPECT_TRUE(std::regex_search(shader, std::regex("\\b" + name + "\\b"))) << name << " unused";
}

}  // namespace

TEST(ExportBrdfExplorer, PhongAndGgxFilesFollowTheGrammar) {
  const auto dir = temp_dir();
  export_material(phong_doc(PhongVariant::Classic, 40), ExportFormat::BrdfExplorer, dir / "p.brdf");
  std::map<std::string, std::vector<double>> params;
  std::string shader;
  check_brdf_grammar(slurp(dir / "p.brdf"), params, shader);
  EXPECT_EQ(params["kd"], (std::vector<double>{0.5, 0.3, 0.2}));
  EXPECT_EQ(params["ns"], (std::vector<double>{40}));
  EXPECT_EQ(params["normalized"], (std::vector<double>{0}));

  GgxModel g;
  g.kd = {0.4, 0.3, 0.2};
  g.ks = {1, 1, 1};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  g.alpha = {0.2};
  export_material(material_from_ggx(g, rgb_channels()), ExportFormat::BrdfExplorer, dir / "g.brdf");
  params.clear();
  shader.clear();
  check_brdf_grammar(slurp(dir / "g.brdf"), params, shader);
  EXPECT_EQ(params["eta"], (std::vector<double>{1.5}));
  EXPECT_EQ(params["alpha_g"], (std::vector<double>{0.2}));
}

TEST(ExportMerl, TableReadsBackThroughTheStore) {
  const auto dir = temp_dir();
  const MaterialDoc doc = phong_doc(PhongVariant::Normalized, 30);
  export_material(doc, ExportFormat::Merl, dir / "m.binary");
  EXPECT_EQ(fs::file_size(dir / "m.binary"), kMerlFileSize);
  const IsotropicTable t = read_merl(dir / "m.binary");
  ASSERT_TRUE(t.is_merl_layout());
  const auto src = make_brdf(doc);
  std::vector<double> fr(3);
  int checked = 0;
  for (int h : {0, 5, 40, 89})
    for (int d : {0, 30, 60})
      for (int p : {0, 45, 90, 179}) {
        Vec3 wi, wo;
        const std::size_t idx = t.index(h, d, p);
        if (!t.cell_directions(h, d, p, wi, wo)) {
          EXPECT_FALSE(cell_valid(t.values[0][idx]));
          continue;
        }
        src->eval(wi, wo, fr);
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(t.values[static_cast<std::size_t>(c)][idx], fr[static_cast<std::size_t>(c)],
                      1e-9 * fr[static_cast<std::size_t>(c)]);
        ++checked;
      }
  EXPECT_GT(checked, 20);
}

TEST(Export, RejectsBadRequests) {
  const auto dir = temp_dir();
  EXPECT_THROW(parse_export_format("obj"), InvalidOption);
  ExportOptions o;
  o.obj = dir / "x.obj";
  EXPECT_THROW(
      export_material(phong_doc(PhongVariant::Classic), ExportFormat::Mitsuba, dir / "x.xml", o),
      InvalidOption);
  ExportOptions bad;
  bad.material_name = "a b";
  EXPECT_THROW(
      export_material(phong_doc(PhongVariant::Classic), ExportFormat::Mtl, dir / "x.mtl", bad),
      InvalidOption);
  EXPECT_THROW(export_material(phong_doc(PhongVariant::Classic), ExportFormat::Mtl,
                               dir / "no" / "such" / "dir.mtl"),
               Error);
  PhongModel two(PhongVariant::Classic, 2, true);
  two.kd = {0.1, 0.2};
  two.ks = {0.1, 0.1};
  std::vector<Channel> ch = {{"A", 500.0}, {"B2", 600.0}};
  EXPECT_THROW(export_material(material_from_phong(two, ch), ExportFormat::Mtl, dir / "x.mtl"),
               Error);
}

TEST(Export, EveryFormatHasADistinctDefaultFileName) {
  // Every format written into one folder under its default name: no file overwrites another.
  std::set<std::string> names;
  for (ExportFormat f : kAllExportFormats) {
    const std::string n = default_file_name(f);
    EXPECT_EQ(fs::path(n).extension().string(), default_extension(f)) << n;
    EXPECT_EQ(n.rfind("material", 0), 0u) << n;
    names.insert(n);
  }
  EXPECT_EQ(names.size(), std::size(kAllExportFormats));
  EXPECT_EQ(default_file_name(ExportFormat::Mitsuba), "material-mitsuba.xml");
  EXPECT_EQ(default_file_name(ExportFormat::Mitsuba3), "material-mitsuba3.xml");
  EXPECT_EQ(default_file_name(ExportFormat::Mtl, "fit"), "fit.mtl");

  const auto dir = temp_dir() / "all";
  fs::create_directories(dir);
  const MaterialDoc doc = phong_doc(PhongVariant::Classic, 40);
  for (ExportFormat f : kAllExportFormats) {
    if (f == ExportFormat::Merl) continue;  // 35 MB; covered by its own test
    export_material(doc, f, dir / default_file_name(f));
  }
  const auto m06 = parse_xml(slurp(dir / "material-mitsuba.xml"));
  const auto m3 = parse_xml(slurp(dir / "material-mitsuba3.xml"));
  EXPECT_EQ(m06->attrs.at("version"), "0.6.0");
  EXPECT_EQ(m3->attrs.at("version"), "3.0.0");
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, std::size(kAllExportFormats) - 1);
}

TEST(Export, MetalLikeSourcesBecomeConductors) {
  // No diffuse term: the Mitsuba 3 blend all roughconductor, the pbrt-v4 mix all conductor, a
  // glTF metal; the fitted roughness is the GGX source's own.
  GgxModel g;
  g.kd = {0, 0, 0};
  g.ks = {1, 1, 1};
  g.f0 = {0.9, 0.6, 0.3};
  g.alpha = {0.2};
  const MaterialDoc doc = material_from_ggx(g, rgb_channels());
  const auto dir = temp_dir();
  export_material(doc, ExportFormat::Mitsuba3, dir / "metal.xml");
  const auto root = parse_xml(slurp(dir / "metal.xml"));
  const XmlNode* bsdf = root->child("bsdf");
  ASSERT_NE(bsdf, nullptr);
  EXPECT_GT(std::stod(bsdf->named("weight")->attrs.at("value")), 0.95);
  const XmlNode* conductor = bsdf->children.at(2).get();
  EXPECT_NEAR(std::stod(conductor->named("alpha")->attrs.at("value")), 0.2, 0.03);

  export_material(doc, ExportFormat::Pbrt, dir / "metal.pbrt");
  const std::string pbrt = slurp(dir / "metal.pbrt");
  const std::regex amount("\"float amount\" \\[ ([0-9.e-]+) \\]");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(pbrt, m, amount)) << pbrt;
  EXPECT_GT(std::stod(m[1]), 0.8) << pbrt;  // amount and reflectance trade off without diffuse

  const ExportReport rep = export_material(doc, ExportFormat::Gltf, dir / "metal.gltf");
  const nlohmann::json gl = nlohmann::json::parse(slurp(dir / "metal.gltf"));
  const auto& pbr = gl["materials"][0]["pbrMetallicRoughness"];
  EXPECT_NEAR(pbr["metallicFactor"].get<double>(), 1.0, 1e-3);
  EXPECT_NEAR(pbr["baseColorFactor"][0].get<double>(), 0.9, 1e-3);
  EXPECT_NEAR(pbr["baseColorFactor"][2].get<double>(), 0.3, 1e-3);
  EXPECT_NEAR(pbr["roughnessFactor"].get<double>(), std::sqrt(0.2), 1e-3);
  EXPECT_LT(rep.conversion->fidelity, 1e-3);  // glTF's metal is this GGX exactly
  const nlohmann::json r = validate_gltf(dir / "metal.gltf");
  EXPECT_EQ(r["issues"]["numErrors"], 0) << r["issues"].dump(2);
}

namespace {

// Measured-like data: a coloured Lambert + GGX with a dielectric Fresnel and a rise towards
// grazing angles, on a plan uniform in solid angle.
SampleSet red_plastic(std::size_t n) {
  GgxModel g;
  g.kd = {0.42, 0.18, 0.07};
  g.ks = {1, 1, 1};
  g.alpha = {0.1};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  SampleSet s(rgb_channels(), false);
  std::vector<double> fr(3);
  std::uint64_t state = 12345;
  auto uniform = [&] {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) * 0x1.0p-53;
  };
  for (std::size_t k = 0; k < n; ++k) {
    const DirectionPair d{std::acos(uniform()), 2 * kPi * uniform(), std::acos(uniform()),
                          2 * kPi * uniform()};
    g.eval(d.wi(), d.wo(), fr);
    const double rise = 0.3 * std::pow(1 - std::cos(d.theta_o), 3);
    for (std::size_t c = 0; c < 3; ++c) fr[c] *= 1 + rise;
    s.push_back(d, fr);
  }
  return s;
}

}  // namespace

TEST(ExportFromData, EveryFormatFitsItsModelKeepsTheHueAndRecordsE) {
  const auto dir = temp_dir() / "data";
  fs::create_directories(dir);
  const SampleSet data = red_plastic(20000);
  for (ExportFormat f : kAllExportFormats) {
    SCOPED_TRACE(to_string(f));
    const fs::path out = dir / default_file_name(f);
    if (f == ExportFormat::Merl) {
      EXPECT_THROW(export_data(data, "red.csv", f, out), Error);
      EXPECT_FALSE(fs::exists(out));
      continue;
    }
    const ExportReport rep = export_data(data, "red.csv", f, out);
    ASSERT_TRUE(rep.conversion);
    EXPECT_TRUE(rep.conversion->from_data);
    EXPECT_GT(rep.conversion->fidelity, 0.0);
    EXPECT_LT(rep.conversion->fidelity, 0.25);
    EXPECT_EQ(rep.to_json()["fidelity"]["E"].get<double>(), rep.conversion->fidelity);
    EXPECT_EQ(rep.to_json()["fidelity"]["max_theta_deg"].get<double>(), 80.0);
    EXPECT_GT(rep.to_json()["fidelity"]["pairs"].get<std::size_t>(), 0u);
    const std::string text = slurp(out);
    EXPECT_NE(text.find(f == ExportFormat::Gltf ? "\"fidelity\"" : "fidelity E"),
              std::string::npos);
    EXPECT_NE(text.find("measured data red.csv"), std::string::npos);
  }
  const nlohmann::json g = nlohmann::json::parse(slurp(dir / "material.gltf"));
  const auto& pbr = g["materials"][0]["pbrMetallicRoughness"];
  const auto base = pbr["baseColorFactor"];
  EXPECT_GT(base[0].get<double>(), base[1].get<double>());
  EXPECT_GT(base[1].get<double>(), base[2].get<double>());
  EXPECT_GT(base[0].get<double>(), 0.3);  // not the dark grey of a Phong detour
  EXPECT_LT(pbr["metallicFactor"].get<double>(), 0.2);
  EXPECT_GT(g["materials"][0]["extras"]["fidelity"]["E"].get<double>(), 0.0);
  const nlohmann::json r = validate_gltf(dir / "material.gltf");
  EXPECT_EQ(r["issues"]["numErrors"], 0) << r["issues"].dump(2);

  // MTL: colours within [0, 1] in the measured order, Ns in range.
  std::istringstream is(slurp(dir / "material.mtl"));
  std::string line;
  std::map<std::string, std::vector<double>> keys;
  while (std::getline(is, line)) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    double v;
    while (ls >> v) keys[key].push_back(v);
  }
  ASSERT_EQ(keys["Kd"].size(), 3u);
  EXPECT_GT(keys["Kd"][0], keys["Kd"][1]);
  EXPECT_GT(keys["Kd"][1], keys["Kd"][2]);
  for (const char* k : {"Kd", "Ks", "Ka"})
    for (double v : keys[k]) {
      EXPECT_GE(v, 0.0) << k;
      EXPECT_LE(v, 1.0) << k;
    }
  EXPECT_LE(keys["Ns"].at(0), 1000.0);
  EXPECT_GE(keys["Ns"].at(0), 1.0);

  SampleSet empty(rgb_channels(), false);
  EXPECT_THROW(export_data(empty, "empty.csv", ExportFormat::Gltf, dir / "e.gltf"), Error);
  EXPECT_FALSE(fs::exists(dir / "e.gltf"));
}
