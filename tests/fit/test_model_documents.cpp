// A fit of any model is a material: the FIT.json of every reflectance model (to_material) reads
// back through parse_material with its parameters, channels and variant exactly, evaluates through
// make_brdf as the fitted model does, and a document out of bounds is refused naming the file;
// E on the fixed number of pairs stands for E on every sample.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "fit_test_data.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/models.hpp"
#include "gonio/fit/model_fit.hpp"

namespace gonio {
namespace {

std::vector<Channel> rgb() {
  return {{"R", 610.0}, {"G", 550.0}, {"B", 465.0}};
}

// Samples of `truth` on a grid within 80 degrees.
SampleSet samples_of(const Brdf& truth) {
  SampleSet s(truth.channels(), false);
  std::vector<double> fr(truth.channels().size());
  for (const DirectionPair& d : test::grid_plan(10, 80)) {
    truth.eval(d.wi(), d.wo(), fr);
    s.push_back(d, fr);
  }
  return s;
}

// Values inside the bounds of every parameter, distinct per channel.
ModelValues some_values(const ReflectanceModel& m, std::size_t channels) {
  ModelValues v(m, channels);
  std::size_t at = 0;
  for (const ModelParam& p : m.params) {
    const std::size_t n = p.per_channel ? channels : 1;
    const double hi = std::min(p.upper, p.lower + (p.name == "ns" ? 60.0 : 1.0));
    for (std::size_t k = 0; k < n; ++k)
      v.values[at + k] = p.lower + (0.2 + 0.15 * static_cast<double>(k)) * (hi - p.lower);
    at += n;
  }
  return v;
}

TEST(ModelDocuments, TheFitOfEveryModelReadsBackExactly) {
  for (const ReflectanceModel* m : reflectance_models()) {
    SCOPED_TRACE(std::string(m->name));
    const ModelBrdf truth(some_values(*m, 3), rgb());
    fit::ModelFitOptions o;
    o.model = std::string(m->name);
    const fit::ModelFitResult r = fit::fit_model(samples_of(truth), o);
    const MaterialDoc doc = fit::to_material(r);
    EXPECT_EQ(doc.model, std::string(m->document_model()));
    EXPECT_EQ(doc.variant, std::string(m->document.variant));
    const MaterialDoc back = parse_material(nlohmann::json::parse(to_json(doc).dump(2)), "f.json");
    EXPECT_EQ(back.model, doc.model);
    EXPECT_EQ(back.variant, doc.variant);
    ASSERT_EQ(back.channels.size(), 3u);
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_EQ(back.channels[c].name, rgb()[c].name);
      EXPECT_EQ(back.channels[c].wavelength_nm, rgb()[c].wavelength_nm);
    }
    const std::optional<ModelValues> values = model_values(back);
    ASSERT_TRUE(values.has_value());
    EXPECT_EQ(values->model, m);
    EXPECT_EQ(values->values, r.model.values);  // bit for bit
    EXPECT_EQ(to_json(back), to_json(doc));
    // The document's Brdf (core's PhongBrdf / GgxBrdf for phong and ggx documents) is the model.
    const BrdfPtr b = make_brdf(back);
    const ModelBrdf fitted(r.model, rgb());
    std::vector<double> fa(3), fb(3);
    for (const DirectionPair& d : test::random_plan(200, 11)) {
      if (d.wi().z() < 0.05 || d.wo().z() < 0.05) continue;
      b->eval(d.wi(), d.wo(), fa);
      fitted.eval(d.wi(), d.wo(), fb);
      for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(fa[c], fb[c], 1e-9 * (1 + fb[c]));
    }
  }
}

TEST(ModelDocuments, EveryModelWritesAndReadsItsFile) {
  const auto dir = std::filesystem::temp_directory_path() / "gonio_model_documents";
  std::filesystem::create_directories(dir);
  for (const ReflectanceModel* m : reflectance_models()) {
    SCOPED_TRACE(std::string(m->name));
    const ModelValues v = some_values(*m, 3);
    std::vector<double> sd(v.size(), 0.01);
    sd[0] = std::numeric_limits<double>::infinity();  // undetermined: null
    const auto path = dir / (std::string(m->name) + ".json");
    write_material(path, material_from_values(v, rgb(), sd));
    const MaterialDoc back = read_material(path);
    EXPECT_EQ(model_values(back)->values, v.values);
    EXPECT_EQ(find_document_model(back.model, back.variant), m);
  }
  std::filesystem::remove_all(dir);
}

TEST(ModelDocuments, ADocumentOutsideTheModelIsRefusedNamingTheFile) {
  const ModelValues v = some_values(*find_reflectance_model("gltf"), 3);
  nlohmann::json j = to_json(material_from_values(v, rgb()));
  auto refused = [](const nlohmann::json& doc, const std::string& words) {
    try {
      (void)parse_material(doc, "bad.json");
      ADD_FAILURE() << "accepted " << doc.dump();
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("bad.json"), std::string::npos) << what;
      EXPECT_NE(what.find(words), std::string::npos) << what;
    }
  };
  nlohmann::json rough = j;
  rough["params"]["roughness"] = 2.0;
  refused(rough, "params.roughness must be in [0.03, 1]");
  nlohmann::json missing = j;
  missing["params"].erase("ior");
  refused(missing, "params.ior is missing");
  nlohmann::json extra = j;
  extra["params"]["kd"] = {0.1, 0.1, 0.1};
  refused(extra, "unknown key 'kd'");
  nlohmann::json colour = j;
  colour["params"]["base_color"] = {0.1, 0.2};
  refused(colour, "params.base_color must be an array with one number per channel");
  nlohmann::json variant = j;
  variant["variant"] = "classic";
  refused(variant, "has no variant");
  nlohmann::json unknown = j;
  unknown["model"] = "cook-torrance";
  refused(unknown, "known: phong, blinn-phong, ggx, gltf, mitsuba3, pbrt, mtl");
}

// E on a fixed number of stratified pairs (fidelity_pairs) stands for E on every sample, and the
// FIT.json says on how many pairs it was computed.
TEST(ModelDocuments, FidelityOnTheFixedPairsIsCloseToFidelityOnEverySample) {
  GgxModel g;
  g.kd = {0.4, 0.2, 0.1};
  g.ks = {1, 1, 1};
  g.alpha = {0.15};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  const GgxBrdf truth(g, rgb());
  SampleSet data(rgb(), false);
  std::vector<double> fr(3);
  for (const DirectionPair& d : test::grid_plan(3, 80)) {  // a table-like grid of 87480 pairs
    truth.eval(d.wi(), d.wo(), fr);
    data.push_back(d, fr);
  }
  fit::ModelFitOptions o;
  o.model = "phong-normalized";  // not the truth's model: E is well above 0
  o.fidelity_pairs = 20000;
  const fit::ModelFitResult r = fit::fit_model(data, o);
  EXPECT_EQ(r.fidelity_pairs, 20000u);
  EXPECT_EQ(fit::to_material(r).fit->extra["fidelity"]["pairs"], 20000u);
  const double everywhere = fit::fidelity(data, r.model);
  EXPECT_GT(everywhere, 0.02);
  EXPECT_NEAR(r.fidelity, everywhere, 0.03 * everywhere);
  o.fidelity_pairs = 0;  // every usable sample
  EXPECT_GT(fit::fit_model(data, o).fidelity_pairs, 20000u);
}

TEST(ModelDocuments, PhongAndGgxDocumentsHoldTheFamilysModelOnlyWhenExact) {
  PhongModel p(PhongVariant::Normalized, 3, false);
  p.ka = {0, 0, 0};
  p.kd = {0.3, 0.2, 0.1};
  p.ks = {0.1, 0.1, 0.1};
  p.ns = {20, 30, 40};
  EXPECT_FALSE(model_values(material_from_phong(p, rgb())).has_value());  // an ns per channel
  p.ns = {20};
  const auto v = model_values(material_from_phong(p, rgb()));
  ASSERT_TRUE(v.has_value());
  EXPECT_EQ(v->model->name, "phong-normalized");
  EXPECT_EQ(v->per_channel("kd"), p.kd);
  GgxModel g;
  g.kd = {0.3, 0.2, 0.1};
  g.ks = {1, 1, 1};
  g.alpha = {0.2};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  EXPECT_FALSE(model_values(material_from_ggx(g, rgb())).has_value());  // a dielectric eta
  g.fresnel = FresnelKind::Schlick;
  g.f0 = {0.04, 0.04, 0.04};
  EXPECT_EQ(model_values(material_from_ggx(g, rgb()))->model->name, "ggx");
}

}  // namespace
}  // namespace gonio
