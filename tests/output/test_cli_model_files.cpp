// A fit of every model is a material file the other commands read, through the gonio executable:
// gonio fit --model NAME -o FIT.json, then gonio export FIT.json to the model's own target (the
// fitted parameters written as they are, E as the fit recorded it, no conversion) and to another
// (a conversion, with its note and cost), gonio render, and for one model plot and report.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gonio/core/ggx.hpp"

#include "output_test_util.hpp"

using namespace gonio;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  return test::output_temp_dir("gonio_cli_model_files_tests");
}
using test::CmdResult;
using test::q;
using test::slurp;

CmdResult run_gonio(const std::string& args) {
  return test::run_gonio_in(temp_dir(), args);
}

// An orange dielectric on a 6-degree grid within 84 degrees, as CSV.
fs::path data_file() {
  const fs::path p = temp_dir() / "orange.csv";
  if (fs::exists(p)) return p;
  GgxModel g;
  g.kd = {0.42, 0.18, 0.07};
  g.ks = {1, 1, 1};
  g.alpha = {0.2};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  std::ofstream os(p);
  os << "theta_i,phi_i,theta_o,phi_o,R,G,B\n";
  std::vector<double> fr(3);
  for (double ti = 0; ti <= 84; ti += 6)
    for (double to = 0; to <= 84; to += 6)
      for (double po = 0; po < 360; po += 15) {
        const DirectionPair d{deg_to_rad(ti), 0.0, deg_to_rad(to), deg_to_rad(po)};
        g.eval(d.wi(), d.wo(), fr);
        os << ti << ",0," << to << "," << po << "," << fr[0] << "," << fr[1] << "," << fr[2]
           << "\n";
      }
  return p;
}

struct ModelCase {
  std::string model;
  std::string own;    // the export format whose model it is ("" for none)
  std::string other;  // an export format of another model
};

double recorded_fidelity(const nlohmann::json& fit_json) {
  return fit_json["fit"]["fidelity"]["E"].get<double>();
}

}  // namespace

TEST(CliModelFiles, EveryModelsFitExportsToItsOwnTargetAndAnotherAndRenders) {
  const std::vector<ModelCase> cases = {
      {"phong", "", "mitsuba"},     {"phong-normalized", "mitsuba", "gltf"},
      {"blinn-phong", "", "mtl"},   {"ggx", "brdf-explorer", "pbrt"},
      {"gltf", "gltf", "mtl"},      {"mitsuba3", "mitsuba3", "gltf"},
      {"pbrt", "pbrt", "mitsuba3"}, {"mtl", "mtl", "gltf"},
  };
  const fs::path dir = temp_dir() / "models";
  fs::create_directories(dir);
  for (const ModelCase& c : cases) {
    SCOPED_TRACE(c.model);
    const fs::path fit = dir / (c.model + ".fit.json");
    const CmdResult f =
        run_gonio("fit " + q(data_file()) + " --model " + c.model + " -o " + q(fit) +
                  (c.model == "phong" || c.model == "phong-normalized" ? " --fix ka=0" : ""));
    ASSERT_EQ(f.status, 0) << f.err;
    const nlohmann::json fj = nlohmann::json::parse(slurp(fit));
    const double e = recorded_fidelity(fj);
    EXPECT_GT(e, 0.0);

    if (!c.own.empty()) {
      const fs::path out = dir / (c.model + "-own");
      const CmdResult x = run_gonio(
          "export " + q(fit) + " --to " + c.own + " --json -o " +
          q(out.string() + (c.own == "mitsuba" || c.own == "mitsuba3" ? ".xml" : "." + c.own)));
      ASSERT_EQ(x.status, 0) << x.err;
      const nlohmann::json rep = nlohmann::json::parse(x.out);
      EXPECT_TRUE(rep["conversion"]["exact"].get<bool>()) << rep.dump(2);
      EXPECT_FALSE(rep["conversion"].contains("note")) << rep.dump(2);
      EXPECT_EQ(x.err.find("a conversion from"), std::string::npos) << x.err;
      if (c.own != "brdf-explorer") {
        EXPECT_DOUBLE_EQ(rep["fidelity"]["E"].get<double>(), e);
        EXPECT_EQ(rep["fidelity"]["pairs"], fj["fit"]["fidelity"]["pairs"]);
        EXPECT_EQ(rep["fidelity"]["against"], "measured data");
      }
      if (c.own == "gltf") {
        const nlohmann::json g = nlohmann::json::parse(slurp(out.string() + ".gltf"));
        const auto& mat = g["materials"][0];
        for (int k = 0; k < 3; ++k)
          EXPECT_DOUBLE_EQ(mat["pbrMetallicRoughness"]["baseColorFactor"][k].get<double>(),
                           fj["params"]["base_color"][k].get<double>());
        EXPECT_DOUBLE_EQ(mat["pbrMetallicRoughness"]["roughnessFactor"].get<double>(),
                         fj["params"]["roughness"].get<double>());
        EXPECT_DOUBLE_EQ(mat["extensions"]["KHR_materials_ior"]["ior"].get<double>(),
                         fj["params"]["ior"].get<double>());
        EXPECT_DOUBLE_EQ(mat["extras"]["fidelity"]["E"].get<double>(), e);
      }
    }

    const fs::path other = dir / (c.model + "-other");
    const std::string other_file =
        other.string() + (c.other == "mitsuba" || c.other == "mitsuba3" ? ".xml" : "." + c.other);
    const CmdResult y =
        run_gonio("export " + q(fit) + " --to " + c.other + " --json -o " + q(other_file));
    ASSERT_EQ(y.status, 0) << y.err;
    const nlohmann::json rep = nlohmann::json::parse(y.out);
    EXPECT_FALSE(rep["conversion"]["exact"].get<bool>());
    const std::string note = rep["conversion"]["note"].get<std::string>();
    EXPECT_NE(note.find("a conversion from"), std::string::npos) << note;
    EXPECT_NE(note.find("exporting from the measured data does better"), std::string::npos) << note;
    EXPECT_GE(rep["conversion"]["fidelity"].get<double>(), 0.0);  // what it cost
    EXPECT_TRUE(fs::exists(other_file));

    const fs::path png = dir / (c.model + ".png");
    const CmdResult r = run_gonio("render " + q(fit) + " --size 48 -o " + q(png));
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_GT(fs::file_size(png), 100u);
  }
}

TEST(CliModelFiles, AGltfFitPlotsAndReports) {
  const fs::path dir = temp_dir() / "views";
  fs::create_directories(dir);
  const fs::path fit = dir / "gltf.fit.json";
  ASSERT_EQ(run_gonio("fit " + q(data_file()) + " --model gltf -o " + q(fit)).status, 0);
  const CmdResult p =
      run_gonio("plot " + q(data_file()) + " --fit " + q(fit) + " -o " + q(dir / "plot.svg"));
  ASSERT_EQ(p.status, 0) << p.err;
  EXPECT_NE(slurp(dir / "plot.svg").find("<svg"), std::string::npos);
  const CmdResult r =
      run_gonio("report " + q(data_file()) + " --fit " + q(fit) + " -o " + q(dir / "report.html"));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string html = slurp(dir / "report.html");
  EXPECT_NE(html.find("base_color"), std::string::npos);
  EXPECT_NE(html.find("<img"), std::string::npos);
}
