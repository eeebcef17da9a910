// Material JSON: parsing, each validation rule, round trips, and the Brdf it makes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"

namespace gonio {
namespace {

using nlohmann::json;

json phong_json() {
  return json::parse(R"({
    "model": "phong", "variant": "classic",
    "channels": [{"name": "R", "wavelength_nm": 630}, {"name": "G", "wavelength_nm": 532},
                 {"name": "B", "wavelength_nm": 465}],
    "params": {"ka": [0.01, 0.01, 0.01], "kd": [0.5, 0.3, 0.2], "ks": [0.4, 0.4, 0.4], "ns": 40.0},
    "stddev": {"ka": [0.0001, 0.0001, 0.0001], "kd": [0.001, 0.001, 0.001], "ks": [0.002, 0.002, 0.002], "ns": 0.3},
    "fit": {"loss": "linear", "cost": 1.5, "rmse_y": 0.01, "samples": 10, "iterations": 7,
            "converged": true, "seconds": 0.25, "warnings": ["w"], "robust": "huber:1"}
  })");
}

void expect_rejected(const json& j, std::initializer_list<const char*> fragments) {
  try {
    (void)parse_material(j, "m.json");
    FAIL() << "accepted: " << j.dump();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("m.json: ", 0), 0u) << msg;
    for (const char* f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg;
  }
}

TEST(Material, ParsesTheConventionsExample) {
  const MaterialDoc doc = parse_material(phong_json(), "m.json");
  EXPECT_EQ(doc.model, "phong");
  EXPECT_EQ(doc.variant, "classic");
  ASSERT_EQ(doc.channels.size(), 3u);
  EXPECT_EQ(doc.channels[1], (Channel{"G", 532.0}));
  ASSERT_TRUE(doc.fit);
  EXPECT_EQ(doc.fit->iterations, 7);
  EXPECT_EQ(doc.fit->samples, 10u);
  EXPECT_EQ(doc.fit->warnings, std::vector<std::string>{"w"});
  EXPECT_EQ(doc.fit->extra["robust"], "huber:1");
  const PhongModel m = phong_from_material(doc);
  EXPECT_EQ(m.variant, PhongVariant::Classic);
  EXPECT_TRUE(m.shared_ns());
  EXPECT_EQ(m.ns[0], 40.0);
  EXPECT_EQ(m.kd[2], 0.2);
}

TEST(Material, JsonRoundTrip) {
  const MaterialDoc doc = parse_material(phong_json(), "m.json");
  const json again = to_json(doc);
  EXPECT_EQ(again, phong_json());
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_material.json";
  write_material(path, doc);
  const MaterialDoc back = read_material(path);
  EXPECT_EQ(to_json(back), again);
  std::filesystem::remove(path);
}

TEST(Material, VariantDefaultsToClassicAndNormalizedParses) {
  json j = phong_json();
  j.erase("variant");
  EXPECT_EQ(parse_material(j, "m").variant, "classic");
  j["variant"] = "normalized";
  EXPECT_EQ(phong_from_material(parse_material(j, "m")).variant, PhongVariant::Normalized);
  j["variant"] = "blinn";
  expect_rejected(j, {"variant", "blinn"});
}

// A misspelt key is an error naming the key and the file, never a silent default.
TEST(Material, UnknownKeysAreRefused) {
  json j = phong_json();
  j["params"]["Ks"] = j["params"]["ks"];
  expect_rejected(j, {"unknown key 'Ks'", "params"});
  j = phong_json();
  j["note"] = "kept?";
  expect_rejected(j, {"unknown key 'note'"});
  j = phong_json();
  j["stddev"]["alpha"] = 0.1;
  expect_rejected(j, {"unknown key 'alpha'", "stddev"});
  j = phong_json();
  j["channels"][0]["wavelength"] = 630;
  expect_rejected(j, {"unknown key 'wavelength'", "channels[0]"});
  j = phong_json();
  j["fit"]["iteration"] = 3;
  expect_rejected(j, {"unknown key 'iteration'", "'fit'"});
  j = json::parse(R"({"model": "ggx", "channels": ["Y"], "params": {"kd": [0.1], "alpha": 0.2,
                      "ns": 10}})");
  expect_rejected(j, {"unknown key 'ns'", "ggx"});
}

// Every key the fitter writes into a fit block reads back.
TEST(Material, FitBlockExtraKeysReadBack) {
  for (std::string_view key : fit_extra_keys()) {
    json j = phong_json();
    j["fit"][std::string(key)] = 1;
    EXPECT_EQ(parse_material(j, "m.json").fit->extra.at(std::string(key)), 1) << key;
  }
}

// The model table drives parsing and the Brdf factory.
TEST(Material, EveryModelOfTheTableMakesABrdf) {
  EXPECT_EQ(material_model_names(), "phong, blinn-phong, ggx, gltf, mitsuba3, pbrt, mtl");
  EXPECT_EQ(material_variants("phong"), (std::vector<std::string_view>{"classic", "normalized"}));
  for (const ReflectanceModel* m : reflectance_models()) {
    EXPECT_EQ(find_document_model(m->document_model(), m->document.variant), m);
    EXPECT_FALSE(m->description.empty());
  }
  const MaterialDoc doc = parse_material(phong_json(), "m.json");
  EXPECT_EQ(make_brdf(doc)->name(), "phong");
  EXPECT_EQ(find_document_model("cook-torrance"), nullptr);
}

TEST(Material, UnknownModel) {
  json j = phong_json();
  j["model"] = "cook-torrance";
  expect_rejected(j, {"unknown model", "cook-torrance"});
  j.erase("model");
  expect_rejected(j, {"'model' is missing"});
}

TEST(Material, WrongChannelCount) {
  json j = phong_json();
  j["params"]["kd"] = {0.5, 0.3};
  expect_rejected(j, {"params.kd", "2 value(s) for 3 channel(s)"});
  j = phong_json();
  j["params"]["ns"] = {10, 20};
  expect_rejected(j, {"params.ns", "2 value(s)"});
}

TEST(Material, NegativeCoefficient) {
  for (const char* key : {"ka", "kd", "ks"}) {
    json j = phong_json();
    j["params"][key][1] = -0.1;
    expect_rejected(j, {key, "negative"});
  }
}

TEST(Material, NsNotPositive) {
  json j = phong_json();
  j["params"]["ns"] = 0.0;
  expect_rejected(j, {"params.ns", "> 0"});
  j["params"]["ns"] = {10, -1, 10};
  expect_rejected(j, {"params.ns", "> 0"});
}

TEST(Material, MissingAndMistypedFields) {
  json j = phong_json();
  j["params"].erase("ks");
  expect_rejected(j, {"params.ks is missing"});
  j = phong_json();
  j["params"]["kd"][0] = "half";
  expect_rejected(j, {"params.kd[0]", "number"});
  j = phong_json();
  j["channels"] = json::array();
  expect_rejected(j, {"channels"});
  j = phong_json();
  j["channels"][2]["name"] = "R";
  expect_rejected(j, {"'R' appears twice"});
  j = phong_json();
  j["fit"]["converged"] = "yes";
  expect_rejected(j, {"fit.converged"});
  expect_rejected(json::array(), {"object"});
}

TEST(Material, PerChannelNsAndFromPhong) {
  PhongModel m(PhongVariant::Normalized, 2, false);
  m.kd = {0.2, 0.3};
  m.ks = {0.1, 0.6};
  m.ns = {10, 2000};
  const MaterialDoc doc = material_from_phong(m, {{"A", std::nullopt}, {"B", 900.0}});
  EXPECT_TRUE(to_json(doc)["params"]["ns"].is_array());
  const PhongModel back = phong_from_material(parse_material(to_json(doc), "m"));
  EXPECT_EQ(back.ns, m.ns);
  EXPECT_EQ(back.ks, m.ks);
  EXPECT_EQ(back.variant, PhongVariant::Normalized);
  EXPECT_THROW(material_from_phong(m, {{"A", std::nullopt}}), Error);
}

TEST(Material, MakeBrdfEvaluatesPhong) {
  const BrdfPtr b = make_brdf(parse_material(phong_json(), "m"));
  EXPECT_EQ(b->name(), "phong");
  // Normal incidence, viewer at the mirror direction (the normal): cos_r = 1.
  double fr[3];
  b->eval(Vec3::UnitZ(), Vec3::UnitZ(), fr);
  EXPECT_NEAR(fr[0], (0.01 + 0.5 + 0.4) / kPi, 1e-15);
  EXPECT_NEAR(fr[2], (0.01 + 0.2 + 0.4) / kPi, 1e-15);
}

TEST(Material, GgxDocument) {
  json j = json::parse(R"({"model": "ggx", "channels": ["Y"],
                          "params": {"kd": [0.1], "alpha": 0.2, "f0": [0.04]}})");
  const MaterialDoc doc = parse_material(j, "g.json");
  const GgxModel m = ggx_from_material(doc);
  EXPECT_EQ(m.ks, std::vector<double>{1.0});  // default specular scale
  EXPECT_EQ(m.fresnel, FresnelKind::Schlick);
  EXPECT_EQ(make_brdf(doc)->name(), "ggx");
  const MaterialDoc back = parse_material(to_json(material_from_ggx(m, doc.channels)), "g");
  EXPECT_EQ(ggx_from_material(back).alpha, m.alpha);
  j["params"]["eta"] = 1.5;
  expect_rejected(j, {"exclusive"});
  j["params"].erase("f0");
  EXPECT_EQ(ggx_from_material(parse_material(j, "g")).fresnel, FresnelKind::Dielectric);
  j["params"]["alpha"] = 0;
  expect_rejected(j, {"params.alpha", "> 0"});
  j["params"]["alpha"] = 0.3;
  j["variant"] = "classic";
  expect_rejected(j, {"no variant"});
}

TEST(Material, ReadErrorsNameTheFile) {
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_bad_material.json";
  std::ofstream(path) << "{ not json";
  try {
    (void)read_material(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("not valid JSON"), std::string::npos);
  }
  std::filesystem::remove(path);
  EXPECT_THROW(read_material(path), Error);
}

}  // namespace
}  // namespace gonio
