// `gonio fit --model NAME --fix NAME=VALUE` and `gonio export DATA --to FORMAT` through the gonio
// executable: every model fits, held parameters stay held, the ka-takes-diffuse warning names
// --fix ka=0, exports from data record E in the file and in --json, exports from a FIT.json say
// that they converted, and bad requests exit 2 or 1 naming what is wrong, writing nothing.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gonio/core/material.hpp"

#include "output_test_util.hpp"

using namespace gonio;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  return test::output_temp_dir("gonio_cli_fidelity_tests");
}
using test::slurp;

using test::CmdResult;
using test::q;

CmdResult run_gonio(const std::string& args) {
  return test::run_gonio_in(temp_dir(), args);
}

// A coloured material with a rise towards grazing angles (which a constant ka mimics), sampled
// on a grid within 85 degrees, as CSV.
fs::path data_file() {
  const fs::path p = temp_dir() / "red.csv";
  if (fs::exists(p)) return p;
  GgxModel g;
  g.kd = {0.42, 0.18, 0.07};
  g.ks = {1, 1, 1};
  g.alpha = {0.15};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.5;
  std::ofstream os(p);
  os << "theta_i,phi_i,theta_o,phi_o,R,G,B\n";
  std::vector<double> fr(3);
  for (double ti = 0; ti <= 85; ti += 5)
    for (double to = 0; to <= 85; to += 5)
      for (double po = 0; po < 360; po += 15) {
        const DirectionPair d{deg_to_rad(ti), 0.0, deg_to_rad(to), deg_to_rad(po)};
        g.eval(d.wi(), d.wo(), fr);
        const double rise = 1 + 1.5 * std::pow(1 - std::cos(d.theta_o), 2);
        os << ti << ",0," << to << "," << po << "," << fr[0] * rise << "," << fr[1] * rise << ","
           << fr[2] * rise << "\n";
      }
  return p;
}

}  // namespace

TEST(CliFidelity, EveryModelFitsAndFixHoldsItsParameter) {
  const fs::path dir = temp_dir();
  for (const char* model :
       {"phong", "phong-normalized", "blinn-phong", "ggx", "gltf", "mitsuba3", "pbrt", "mtl"}) {
    SCOPED_TRACE(model);
    const fs::path out = dir / (std::string(model) + ".json");
    const CmdResult r = run_gonio("fit " + q(data_file()) + " --model " + model + " -o " + q(out) +
                                  (std::string(model) == "phong" ? " --fix ka=0" : ""));
    ASSERT_EQ(r.status, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(slurp(out));
    EXPECT_GT(j["fit"]["goodness"]["fidelity"].get<double>(), 0.0);
    EXPECT_LT(j["fit"]["goodness"]["fidelity"].get<double>(), 0.3);
    if (std::string(model) == "phong") {
      EXPECT_EQ(j["params"]["ka"], nlohmann::json({0.0, 0.0, 0.0}));
    }
    EXPECT_NE(r.err.find("fidelity E"), std::string::npos) << r.err;
  }
  // The held-fit phong result reads back as a material and exports.
  const CmdResult e =
      run_gonio("export " + q(dir / "phong.json") + " --to gltf -o " + q(dir / "from-fit.gltf"));
  EXPECT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.err.find("exporting from the measured data does better"), std::string::npos) << e.err;
}

TEST(CliFidelity, ThePhongFitWarnsWhenKaTakesTheDiffuseColour) {
  const CmdResult r =
      run_gonio("fit " + q(data_file()) + " --max-theta 85 -o " + q(temp_dir() / "classic.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(slurp(temp_dir() / "classic.json"));
  const auto ka = j["params"]["ka"].get<std::vector<double>>();
  const auto kd = j["params"]["kd"].get<std::vector<double>>();
  if (ka[0] + ka[1] + ka[2] > 0.5 * (kd[0] + kd[1] + kd[2])) {
    EXPECT_NE(r.err.find("--fix ka=0"), std::string::npos) << r.err;
  } else {
    EXPECT_EQ(r.err.find("--fix ka=0"), std::string::npos) << r.err;
  }
}

TEST(CliFidelity, ExportFromDataRecordsFidelityInTheFileAndTheJson) {
  const fs::path dir = temp_dir() / "exports";
  fs::create_directories(dir);
  const CmdResult r =
      run_gonio("export " + q(data_file()) + " --to gltf --json -o " + q(dir / "red.gltf"));
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json rep = nlohmann::json::parse(r.out);
  const double e = rep["fidelity"]["E"].get<double>();
  EXPECT_GT(e, 0.0);
  EXPECT_TRUE(rep["conversion"]["from_data"].get<bool>());
  const nlohmann::json g = nlohmann::json::parse(slurp(dir / "red.gltf"));
  EXPECT_DOUBLE_EQ(g["materials"][0]["extras"]["fidelity"]["E"].get<double>(), e);
  const auto base = g["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"];
  EXPECT_GT(base[0].get<double>(), base[1].get<double>());
  EXPECT_GT(base[1].get<double>(), base[2].get<double>());
  // Several inputs into one folder, one file each.
  fs::copy_file(data_file(), dir / "second.csv", fs::copy_options::overwrite_existing);
  const CmdResult many = run_gonio("export " + q(data_file()) + " " + q(dir / "second.csv") +
                                   " --to mtl -o " + q(dir / "mtl"));
  ASSERT_EQ(many.status, 0) << many.err;
  EXPECT_TRUE(fs::exists(dir / "mtl" / "red.mtl"));
  EXPECT_TRUE(fs::exists(dir / "mtl" / "second.mtl"));
}

TEST(CliFidelity, BadRequestsNameWhatIsWrongAndWriteNothing) {
  const fs::path dir = temp_dir();
  const fs::path out = dir / "never.json";
  CmdResult r = run_gonio("fit " + q(data_file()) + " --model nope -o " + q(out));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("nope"), std::string::npos) << r.err;
  r = run_gonio("fit " + q(data_file()) + " --model ggx --fix beta=1 -o " + q(out));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--fix"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("beta"), std::string::npos) << r.err;
  r = run_gonio("fit " + q(data_file()) + " --model ggx --fix alpha=7 -o " + q(out));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("alpha"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // Data without usable samples: every sample beyond 80 degrees.
  const fs::path grazing = dir / "grazing.csv";
  std::ofstream(grazing) << "theta_i,phi_i,theta_o,phi_o,R,G,B\n85,0,85,180,0.1,0.1,0.1\n";
  r = run_gonio("export " + q(grazing) + " --to gltf -o " + q(dir / "never.gltf"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no valid samples"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "never.gltf"));
}
