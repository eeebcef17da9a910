// End-to-end tests of the gonio executable: the exit-status contract (0 success, 1 a failure the
// user can act on, 2 bad usage), one-line errors that name the file, nothing written on failure,
// deterministic output, and whole pipelines (synth -> fit, convert round trips, plan -> acquire ->
// pack -> fit -> export) run exactly as a user runs them.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_fixture.hpp"

namespace {

using gonio::test::slurp;

namespace fs = std::filesystem;

using Result = gonio::test::CliResult;
class Cli : public gonio::test::CliTest {};

std::string source_file(const std::string& rel) {
  return std::string(GONIO_SOURCE_DIR) + "/" + rel;
}

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST_F(Cli, VersionAndHelpOfEverySubcommand) {
  const Result v = gonio({"--version"});
  EXPECT_EQ(v.status, 0);
  EXPECT_EQ(v.out.rfind("gonio ", 0), 0u) << v.out;
  for (const char* sub : {"demo", "synth", "plan", "acquire", "pack", "devices", "stage", "sensor",
                          "info", "convert", "fit", "export", "render", "plot", "report"}) {
    SCOPED_TRACE(sub);
    const Result h = gonio({sub, "--help"});
    EXPECT_EQ(h.status, 0) << h.err;
    EXPECT_NE(h.out.find("Usage"), std::string::npos) << h.out;
  }
}

TEST_F(Cli, BadUsageExitsWithTwo) {
  EXPECT_EQ(gonio({}).status, 2);
  EXPECT_EQ(gonio({"no-such-command"}).status, 2);
  EXPECT_EQ(gonio({"fit", "--no-such-option"}).status, 2);
  EXPECT_EQ(gonio({"synth", "--plan", "random:10", "-o", "x.csv"}).status, 2);  // no --material
  EXPECT_FALSE(fs::exists(path("x.csv")));
}

TEST_F(Cli, MissingInputIsOneLineNamingTheFile) {
  const Result r = gonio({"fit", "absent.csv", "--model", "phong", "-o", "fit.json"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("absent.csv"), std::string::npos) << r.err;
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  EXPECT_FALSE(fs::exists(path("fit.json")));
  const Result info = gonio({"info", "absent.exr"});
  EXPECT_EQ(info.status, 1);
  EXPECT_NE(info.err.find("absent.exr"), std::string::npos) << info.err;
}

TEST_F(Cli, MalformedCsvNamesFileAndLine) {
  write("bad.csv",
        "theta_i,phi_i,theta_o,phi_o,R\n"
        "10,0,20,180,0.1\n"
        "10,0,20,oops,0.1\n");
  const Result r = gonio({"fit", "bad.csv", "--model", "phong", "-o", "fit.json"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bad.csv:3"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("fit.json")));
}

TEST_F(Cli, SynthIsDeterministicPerSeed) {
  const std::string m = source_file("data_synthetic/plastic.json");
  ASSERT_EQ(gonio({"synth", "--material", m, "--plan", "random:500", "--noise", "0.01", "--seed",
                   "7", "-o", "a.csv"})
                .status,
            0);
  ASSERT_EQ(gonio({"synth", "--material", m, "--plan", "random:500", "--noise", "0.01", "--seed",
                   "7", "-o", "b.csv"})
                .status,
            0);
  ASSERT_EQ(gonio({"synth", "--material", m, "--plan", "random:500", "--noise", "0.01", "--seed",
                   "8", "-o", "c.csv"})
                .status,
            0);
  EXPECT_EQ(slurp(path("a.csv")), slurp(path("b.csv")));
  EXPECT_NE(slurp(path("a.csv")), slurp(path("c.csv")));
}

TEST_F(Cli, SynthThenFitRecoversTheMaterial) {
  const std::string m = source_file("data_synthetic/plastic.json");
  ASSERT_EQ(gonio({"synth", "--material", m, "--plan", "random:3000", "--noise", "0.01", "--seed",
                   "3", "-o", "s.csv"})
                .status,
            0);
  const Result r = gonio({"fit", "s.csv", "--model", "phong", "-o", "fit.json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto truth = nlohmann::json::parse(slurp(m));
  const auto fit = nlohmann::json::parse(slurp(path("fit.json")));
  EXPECT_EQ(fit.at("model"), "phong");
  EXPECT_TRUE(fit.at("fit").at("converged").get<bool>());
  const double ns = fit["params"]["ns"].get<double>();
  EXPECT_NEAR(ns, truth["params"]["ns"].get<double>(),
              5 * fit["stddev"]["ns"].get<double>() + 1e-9);
  for (const char* k : {"kd", "ks"}) {
    for (int c = 0; c < 3; ++c) {
      const double est = fit["params"][k][c].get<double>();
      const double sd = fit["stddev"][k][c].get<double>();
      EXPECT_NEAR(est, truth["params"][k][c].get<double>(), 5 * sd + 1e-9) << k << c;
      EXPECT_GT(sd, 0);
    }
  }
}

TEST_F(Cli, BatchFitWritesOneResultPerFileIdenticalToSingleFits) {
  for (const char* name : {"plastic", "ambient-heavy"}) {
    fs::copy_file(source_file(std::string("data_synthetic/") + name + ".csv"),
                  path(std::string(name) + ".csv"));
  }
  const Result batch =
      gonio({"fit", "plastic.csv", "ambient-heavy.csv", "--model", "phong", "--out-dir", "fits"});
  ASSERT_EQ(batch.status, 0) << batch.err;
  const Result single = gonio({"fit", "plastic.csv", "--model", "phong", "-o", "one.json"});
  ASSERT_EQ(single.status, 0) << single.err;
  std::vector<fs::path> written;
  for (const auto& e : fs::directory_iterator(path("fits"))) written.push_back(e.path());
  ASSERT_EQ(written.size(), 2u);
  fs::path plastic;
  for (const auto& p : written)
    if (p.filename().string().find("plastic") != std::string::npos) plastic = p;
  ASSERT_FALSE(plastic.empty());
  const auto a = nlohmann::json::parse(slurp(plastic));
  const auto b = nlohmann::json::parse(slurp(path("one.json")));
  EXPECT_EQ(a["params"], b["params"]);
  EXPECT_EQ(a["stddev"], b["stddev"]);
}

TEST_F(Cli, ConvertRoundTripAndInfo) {
  fs::copy_file(source_file("data_synthetic/plastic.csv"), path("p.csv"));
  ASSERT_EQ(gonio({"convert", "p.csv", "p.exr"}).status, 0);
  ASSERT_EQ(gonio({"convert", "p.exr", "back.csv"}).status, 0);
  const Result info = gonio({"info", "p.exr", "--json"});
  ASSERT_EQ(info.status, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j.at("samples").get<long>(), 1200);
  EXPECT_EQ(j.at("channels").size(), 3u);
  // Every value of the round trip within its quarter-sigma quantisation step.
  const Result f1 = gonio({"fit", "p.csv", "--model", "phong", "-o", "f1.json"});
  const Result f2 = gonio({"fit", "back.csv", "--model", "phong", "-o", "f2.json"});
  ASSERT_EQ(f1.status, 0);
  ASSERT_EQ(f2.status, 0);
  const auto a = nlohmann::json::parse(slurp(path("f1.json")));
  const auto b = nlohmann::json::parse(slurp(path("f2.json")));
  EXPECT_NEAR(a["params"]["ns"].get<double>(), b["params"]["ns"].get<double>(),
              0.1 * a["stddev"]["ns"].get<double>());
}

TEST_F(Cli, TruncatedStoreIsAnErrorAndConvertWritesNothing) {
  fs::copy_file(source_file("data_synthetic/plastic.csv"), path("p.csv"));
  ASSERT_EQ(gonio({"convert", "p.csv", "p.exr"}).status, 0);
  const std::string bytes = slurp(path("p.exr"));
  write("cut.exr", bytes.substr(0, bytes.size() / 2));
  const Result info = gonio({"info", "cut.exr"});
  EXPECT_EQ(info.status, 1);
  EXPECT_NE(info.err.find("cut.exr"), std::string::npos) << info.err;
  const Result conv = gonio({"convert", "cut.exr", "out.csv"});
  EXPECT_EQ(conv.status, 1);
  EXPECT_FALSE(fs::exists(path("out.csv")));
  const Result fit = gonio({"fit", "cut.exr", "--model", "phong", "-o", "fit.json"});
  EXPECT_EQ(fit.status, 1);
  EXPECT_FALSE(fs::exists(path("fit.json")));
}

TEST_F(Cli, PlanAcquirePackFitExport) {
  const Result plan = gonio({"plan", "isogrid:15", "-o", "plan.json"});
  ASSERT_EQ(plan.status, 0) << plan.err;
  const auto p = nlohmann::json::parse(slurp(path("plan.json")));
  EXPECT_TRUE(p.contains("unreachable"));

  const Result acq = gonio({"acquire", "--device", "sim:material=plastic,seed=5", "--plan",
                            "plan.json", "--session", "session", "-q", "-o", "samples.exr"});
  ASSERT_EQ(acq.status, 0) << acq.err;
  ASSERT_TRUE(fs::exists(path("samples.exr")));

  // Resuming a complete session measures nothing and packs the same samples.
  const Result again = gonio({"acquire", "--device", "sim:material=plastic,seed=5", "--session",
                              "session", "--resume", "-q", "-o", "again.exr"});
  ASSERT_EQ(again.status, 0) << again.err;
  const Result pack = gonio({"pack", "session", "-o", "packed.exr"});
  ASSERT_EQ(pack.status, 0) << pack.err;
  EXPECT_EQ(slurp(path("samples.exr")), slurp(path("packed.exr")));
  EXPECT_EQ(slurp(path("again.exr")), slurp(path("packed.exr")));

  const Result fit =
      gonio({"fit", "samples.exr", "--model", "phong", "--max-theta", "80", "-o", "fit.json"});
  ASSERT_EQ(fit.status, 0) << fit.err;
  const auto f = nlohmann::json::parse(slurp(path("fit.json")));
  EXPECT_GT(f["params"]["ns"].get<double>(), 1.0);

  for (const char* to : {"mtl", "mitsuba", "mitsuba3", "pbrt", "gltf", "brdf-explorer", "merl"}) {
    SCOPED_TRACE(to);
    const std::string out = std::string("out-") + to;
    const Result e = gonio({"export", "fit.json", "--to", to, "-o", out});
    EXPECT_EQ(e.status, 0) << e.err;
    EXPECT_TRUE(fs::exists(path(out)));
    EXPECT_GT(fs::file_size(path(out)), 0u);
  }
  const Result bad = gonio({"export", "fit.json", "--to", "no-such-format", "-o", "x"});
  EXPECT_NE(bad.status, 0);
  EXPECT_FALSE(fs::exists(path("x")));
}

TEST_F(Cli, PackOfAFolderThatIsNoSessionFails) {
  fs::create_directories(path("empty"));
  const Result r = gonio({"pack", "empty", "-o", "out.exr"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("empty"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("out.exr")));
}

TEST_F(Cli, StageOnAMissingSerialFailsClearly) {
  // No such controller on this machine's USB bus: a device error, exit 1, the serial named.
  const Result r = gonio({"stage", "--serial", "00000000", "status"});
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("00000000"), std::string::npos) << r.err;
}

}  // namespace

TEST_F(Cli, DemoRefusesAFolderItDidNotWrite) {
  fs::create_directories(path("lab/session"));
  write("lab/session/notes.txt", "my notes\n");
  const Result r = gonio({"demo", "-q", "--out", "lab"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("did not write"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(path("lab/session/notes.txt")), "my notes\n");
  write("afile", "x");
  const Result f = gonio({"demo", "-q", "--out", "afile"});
  EXPECT_EQ(f.status, 1);
  EXPECT_NE(f.err.find("not a folder"), std::string::npos) << f.err;
}

TEST_F(Cli, TinyGridStepsAreRefusedBeforeListingDirections) {
  // Each would list far more directions than memory holds; the size is estimated first.
  for (const char* spec : {"grid:0.0001", "isogrid:0.001", "inplane:0.0001", "grid:1e-300"}) {
    const Result r = gonio({"plan", spec, "-o", "p.json"});
    EXPECT_EQ(r.status, 2) << spec << ": " << r.err;
    EXPECT_NE(r.err.find("more than the limit"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(path("p.json")));
  }
}

TEST_F(Cli, SynthTakesAnAdaptivePlan) {
  const Result r = gonio({"synth", "--material", source_file("data_synthetic/plastic.json"),
                          "--plan", "adaptive:40", "-o", "a.csv"});
  ASSERT_EQ(r.status, 0) << r.err;
  const int rows = count_lines(slurp(path("a.csv")));
  EXPECT_GT(rows, 10);
  EXPECT_LE(rows, 40 + 5);  // at most N measurements, plus the header and comments
}

TEST_F(Cli, AFailedWriteLeavesTheEarlierFile) {
  // The output's folder disappears under it: the old file stays, no partial file appears.
  const Result a = gonio({"plan", "random:5", "-o", "p.json"});
  ASSERT_EQ(a.status, 0) << a.err;
  const std::string before = slurp(path("p.json"));
  fs::create_directories(path("p2.json"));  // a folder where the file should go
  const Result b = gonio({"plan", "random:7", "-o", "p2.json"});
  EXPECT_EQ(b.status, 1);
  EXPECT_NE(b.err.find("is a folder"), std::string::npos) << b.err;
  const Result c = gonio({"convert", source_file("data_synthetic/plastic.csv"), "nodir/x.csv"});
  EXPECT_EQ(c.status, 1);
  EXPECT_NE(c.err.find("the folder 'nodir' does not exist"), std::string::npos) << c.err;
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
  EXPECT_EQ(slurp(path("p.json")), before);
}

TEST_F(Cli, ConvertToMerlSaysWhatItChanged) {
  write("one.csv", "theta_i,phi_i,theta_o,phi_o,P\n20,0,25,180,0.3\n30,0,35,180,0.2\n");
  const Result r = gonio({"convert", "one.csv", "one.binary"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("2 scattered samples averaged into 2 MERL cells"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("channel P written as R, G and B"), std::string::npos) << r.err;
  write("none.csv", "theta_i,phi_i,theta_o,phi_o,P\n");
  const Result n = gonio({"convert", "none.csv", "none.binary"});
  EXPECT_EQ(n.status, 1);
  EXPECT_NE(n.err.find("no samples to tabulate"), std::string::npos) << n.err;
  EXPECT_FALSE(fs::exists(path("none.binary")));
}

TEST_F(Cli, ConvertTakesUpperCaseExtensionsAndChecksThePrecisionRange) {
  write("a.csv", "theta_i,phi_i,theta_o,phi_o,P\n20,0,25,180,0.3\n");
  const Result up = gonio({"convert", "a.csv", "A.EXR"});
  ASSERT_EQ(up.status, 0) << up.err;
  EXPECT_EQ(gonio({"info", "A.EXR"}).status, 0);
  const Result fine = gonio({"convert", "a.csv", "b.exr", "--precision", "1e-9"});
  EXPECT_EQ(fine.status, 2);
  EXPECT_NE(fine.err.find("[1e-7, 0.5]"), std::string::npos) << fine.err;
}

TEST_F(Cli, NumbersThatMeanNothingAreUsageErrors) {
  const std::string m = source_file("data_synthetic/plastic.json");
  const std::string d = source_file("data_synthetic/plastic.csv");
  const std::vector<std::vector<std::string>> bad = {
      {"synth", "--material", m, "--plan", "random:5", "-o", "x.csv", "--noise", "nan"},
      {"synth", "--material", m, "--plan", "random:5", "-o", "x.csv", "--floor", "nan"},
      {"synth", "--material", m, "--plan", "random:5", "-o", "x.csv", "--seed", "-5"},
      {"render", m, "-o", "x.png", "--exposure", "nan"},
      {"render", m, "-o", "x.png", "--ambient", "-1"},
      {"render", m, "-o", "x.png", "--yaw", "nan"},
      {"render", m, "-o", "x.png", "--light", "point:1,1,1,-5"},
      {"plot", d, "-o", "x.svg", "--theta-i", "100"},
      {"plot", d, "-o", "x.svg", "--theta-i", "0,10,20,30,40,50,60"},
      {"fit", d, "--model", "phong", "-o", "f.json", "--threads", "-1"},
      {"bogus"},
  };
  for (const auto& args : bad) {
    const Result r = gonio(args);
    EXPECT_EQ(r.status, 2) << args[0] << " " << args.back() << ": " << r.err;
  }
  EXPECT_NE(gonio({"bogus"}).err.find("unknown command 'bogus'"), std::string::npos);
  EXPECT_FALSE(fs::exists(path("x.csv")));
  EXPECT_FALSE(fs::exists(path("x.png")));
}

TEST_F(Cli, ReportRefusesAFolderThatIsNoSession) {
  fs::create_directories(path("empty"));
  const Result r = gonio({"report", "empty", "-o", "r.html"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not a gonio session folder"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("r.html")));
}

TEST_F(Cli, PlanJsonPrintsTheEstimate) {
  const Result r = gonio({"plan", "random:5", "-o", "p.json", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_TRUE(j.is_object()) << r.out;
  EXPECT_EQ(j.value("rig", std::string()), "simulated") << r.out;
  EXPECT_GT(j.value("motion_s", 0.0), 0.0) << r.out;
}

// A sweep plan says how well it covers the directions of its isogrid, in --json and --estimate,
// and the planner's choice does cover them.
TEST_F(Cli, SweepPlanReportsItsCoverageAgainstTheIsogrid) {
  const Result r = gonio({"plan", "sweep:15,max_theta=60", "-o", "p.json", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_TRUE(j.is_object()) << r.out;
  ASSERT_TRUE(j.contains("sweep_coverage")) << r.out;
  const auto& c = j["sweep_coverage"];
  EXPECT_TRUE(c.value("covers", false)) << c.dump();
  const auto grid = c.value("isogrid", nlohmann::json::object());
  EXPECT_LE(c.value("worst_deg", 1e9), grid.value("worst_deg", 0.0)) << c.dump();
  EXPECT_LE(c.value("p999_deg", 1e9), grid.value("p999_deg", 0.0)) << c.dump();
  EXPECT_GT(c.value("worst_deg", 0.0), 0.0) << c.dump();
  const Result e = gonio({"plan", "sweep:15,max_theta=60", "-o", "p.json", "--estimate"});
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("coverage: worst"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("(covers) against isogrid:15,max_theta=60"), std::string::npos) << e.out;
}

// Rows an ALTA reader leaves out are never silent: info, convert, fit and plot say how many and
// which is the first, and keep the rest.
TEST_F(Cli, AltaRowsBelowTheHorizonAreCountedAndNamed) {
  write("t.alta",
        "#DIM 6 1\n#PARAM_IN CARTESIAN\n0 0 1  0 0 1  0.3\n0 0 1  1 0 -0.5  0.1\n"
        "0 0.6 0.8  0 0 1  0.2\n0 0 1  0.6 0 0.8  0.25\n");
  const Result info = gonio({"info", "t.alta"});
  ASSERT_EQ(info.status, 0) << info.err;
  EXPECT_NE(info.err.find("note: "), std::string::npos) << info.err;
  EXPECT_NE(info.err.find("1 row of 4 skipped"), std::string::npos) << info.err;
  EXPECT_NE(info.err.find("t.alta:4"), std::string::npos) << info.err;
  const Result conv = gonio({"convert", "t.alta", "t.csv"});
  ASSERT_EQ(conv.status, 0) << conv.err;
  EXPECT_NE(conv.err.find("t.alta:4"), std::string::npos) << conv.err;
  const Result fit = gonio({"fit", "t.alta", "-o", "fit.json"});
  EXPECT_NE(fit.err.find("t.alta:4"), std::string::npos) << fit.err;
}
