// The output commands through the gonio executable: `export`, `render`, `plot` and `report`
// succeed on good input and, on bad input (a missing file, a file of the wrong kind, an unknown
// --to, an unwritable output), exit non-zero with one line naming the file and what is wrong,
// without leaving a partial output behind.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gonio/core/material.hpp"
#include "gonio/store/material_file.hpp"

#include "output_test_util.hpp"

using namespace gonio::store;

using namespace gonio;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  return test::output_temp_dir("gonio_cli_output_tests");
}
using test::slurp;

using test::CmdResult;
using test::q;

CmdResult run_gonio(const std::string& args) {
  return test::run_gonio_in(temp_dir(), args);
}

fs::path fit_file() {
  const fs::path p = temp_dir() / "fit.json";
  if (!fs::exists(p)) {
    PhongModel m(PhongVariant::Classic, 3, true);
    m.ka = {0.01, 0.01, 0.01};
    m.kd = {0.5, 0.3, 0.2};
    m.ks = {0.4, 0.35, 0.3};
    m.ns = {40};
    write_material(p, material_from_phong(m, rgb_channels()));
  }
  return p;
}

// A small in-plane CSV of the fit's model (the CSV contract of conventions.md).
fs::path data_file() {
  const fs::path p = temp_dir() / "data.csv";
  if (!fs::exists(p)) {
    const BrdfPtr b = make_brdf(read_material(fit_file()));
    std::ofstream os(p);
    os << "theta_i,phi_i,theta_o,phi_o,R,G,B\n";
    std::vector<double> fr(3);
    for (double ti : {0.0, 30.0, 60.0})
      for (double to = 0; to <= 80; to += 10)
        for (double po : {0.0, 180.0}) {
          const DirectionPair d{deg_to_rad(ti), 0.0, deg_to_rad(to), deg_to_rad(po)};
          b->eval(d.wi(), d.wo(), fr);
          os << ti << ",0," << to << "," << po << "," << fr[0] << "," << fr[1] << "," << fr[2]
             << "\n";
        }
  }
  return p;
}

// One line on stderr, prefixed "gonio: ", mentioning `needle`.
void expect_one_line_error(const CmdResult& r, const std::string& needle) {
  EXPECT_EQ(r.err.rfind("gonio: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(needle), std::string::npos)
      << "stderr does not mention '" << needle << "': " << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
}

}  // namespace

TEST(CliOutput, GoodInputSucceeds) {
  const auto dir = temp_dir();
  CmdResult r = run_gonio("export " + q(fit_file()) + " --to mitsuba -o " + q(dir / "m.xml"));
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("m.xml"), std::string::npos);
  EXPECT_NE(r.err.find("RMS relative error"), std::string::npos) << "conversion error printed";
  // -o naming a folder writes the format's default file name there.
  fs::create_directories(dir / "exports");
  for (const char* f : {"mitsuba", "mitsuba3"}) {
    r = run_gonio("export " + q(fit_file()) + " --to " + f + " -o " + q(dir / "exports"));
    EXPECT_EQ(r.status, 0) << r.err;
  }
  EXPECT_TRUE(fs::exists(dir / "exports" / "material-mitsuba.xml"));
  EXPECT_TRUE(fs::exists(dir / "exports" / "material-mitsuba3.xml"));
  r = run_gonio("render " + q(fit_file()) + " --size 32 -o " + q(dir / "r.png"));
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_GT(fs::file_size(dir / "r.png"), 50u);
  // An OBJ mesh: the sphere written with the MTL export, rendered to OpenEXR.
  r = run_gonio("export " + q(fit_file()) + " --to mtl -o " + q(dir / "m.mtl") + " --obj " +
                q(dir / "sphere.obj"));
  EXPECT_EQ(r.status, 0) << r.err;
  r = run_gonio("render " + q(fit_file()) + " --size 32 --shading gouraud --mesh " +
                q(dir / "sphere.obj") + " -o " + q(dir / "obj.exr"));
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(dir / "obj.exr").substr(0, 4), std::string("\x76\x2f\x31\x01", 4));
  r = run_gonio("plot " + q(data_file()) + " --fit " + q(fit_file()) + " -o " + q(dir / "p.svg"));
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(dir / "p.svg").rfind("<svg", 0), 0u);
  r = run_gonio("report " + q(data_file()) + " --fit " + q(fit_file()) + " -o " +
                q(dir / "r.html"));
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(slurp(dir / "r.html").find("<html"), std::string::npos);
}

TEST(CliOutput, ExportRejectsBadInput) {
  const auto dir = temp_dir();
  // Unknown --to: bad usage (2), the known formats listed, nothing written.
  CmdResult r = run_gonio("export " + q(fit_file()) + " --to obj -o " + q(dir / "x.obj"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "unknown export format 'obj'");
  EXPECT_NE(r.err.find("brdf-explorer"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "x.obj"));
  // Missing file.
  r = run_gonio("export " + q(dir / "missing.json") + " --to mtl -o " + q(dir / "x.mtl"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "missing.json");
  EXPECT_FALSE(fs::exists(dir / "x.mtl"));
  // A file of the wrong kind: neither a material JSON nor a sample file (a CSV of samples is
  // measured data, which export fits the format's model to).
  { std::ofstream(dir / "notes.txt") << "not samples\n"; }
  r = run_gonio("export " + q(dir / "notes.txt") + " --to mtl -o " + q(dir / "x.mtl"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "notes.txt");
  EXPECT_FALSE(fs::exists(dir / "x.mtl"));
  // An output folder that does not exist.
  r = run_gonio("export " + q(fit_file()) + " --to pbrt -o " + q(dir / "no" / "such" / "x.pbrt"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "x.pbrt");
  // Missing required options: usage.
  r = run_gonio("export " + q(fit_file()) + " -o " + q(dir / "x.mtl"));
  EXPECT_EQ(r.status, 2);
}

TEST(CliOutput, RenderRejectsBadInput) {
  const auto dir = temp_dir();
  CmdResult r = run_gonio("render " + q(dir / "missing.json") + " -o " + q(dir / "x.png"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "missing.json");
  // Image type checked before any rendering.
  r = run_gonio("render " + q(fit_file()) + " -o " + q(dir / "x.bmp"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "x.bmp");
  EXPECT_FALSE(fs::exists(dir / "x.bmp"));
  r = run_gonio("render " + q(fit_file()) + " --shading smooth -o " + q(dir / "x.png"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "smooth");
  r = run_gonio("render " + q(fit_file()) + " --mesh " + q(dir / "missing.obj") + " -o " +
                q(dir / "x.png"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "missing.obj");
  { std::ofstream(dir / "bad.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 7\n"; }
  r = run_gonio("render " + q(fit_file()) + " --mesh " + q(dir / "bad.obj") + " -o " +
                q(dir / "x.png"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "bad.obj");
  r = run_gonio("render " + q(fit_file()) + " --light spot:1,2,3 -o " + q(dir / "x.png"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "spot");
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

TEST(CliOutput, PlotAndReportRejectBadInput) {
  const auto dir = temp_dir();
  CmdResult r = run_gonio("plot " + q(dir / "missing.csv") + " -o " + q(dir / "x.svg"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "missing.csv");
  r = run_gonio("plot " + q(data_file()) + " -o " + q(dir / "x.pdf"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "x.pdf");
  // A material JSON where sample data is expected.
  r = run_gonio("plot " + q(fit_file()) + " -o " + q(dir / "x.svg"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "fit.json");
  r = run_gonio("plot " + q(data_file()) + " --fit " + q(dir / "nofit.json") + " -o " +
                q(dir / "x.svg"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "nofit.json");
  EXPECT_FALSE(fs::exists(dir / "x.svg"));

  r = run_gonio("report " + q(dir / "missing.csv") + " -o " + q(dir / "x.html"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "missing.csv");
  r = run_gonio("report " + q(data_file()) + " --fit " + q(data_file()) + " -o " +
                q(dir / "x.html"));
  EXPECT_EQ(r.status, 1);
  expect_one_line_error(r, "data.csv");
  r = run_gonio("report " + q(data_file()) + " -o " + q(dir / "x.pdf"));
  EXPECT_EQ(r.status, 2);
  expect_one_line_error(r, "x.pdf");
  EXPECT_FALSE(fs::exists(dir / "x.html"));
  EXPECT_FALSE(fs::exists(dir / "x.pdf"));
}

TEST(CliOutput, OptionErrorsOfTheLibraryAreReportedUnderTheirFlags) {
  // The output layer names its options' fields; the command line prints the flag that sets each.
  const auto dir = temp_dir() / "flags";
  fs::create_directories(dir);
  struct Case {
    std::string args, flag, detail;
  };
  const std::string fit = q(fit_file()), data = q(data_file());
  for (const Case& c : std::vector<Case>{
           {"export " + fit + " --to pbrt --obj " + q(dir / "s.obj") + " -o " + q(dir / "x.pbrt"),
            "--obj", "only meaningful for the mtl format"},
           {"export " + fit + " --to mtl --name 'a b' -o " + q(dir / "x.mtl"), "--name", "'a b'"},
           {"export " + fit + " --to obj -o " + q(dir / "x.obj"), "--to", "known: mtl,"},
           {"render " + fit + " --light spot:1,2,3 -o " + q(dir / "x.png"), "--light", "spot"},
           {"render " + fit + " --shading smooth -o " + q(dir / "x.png"), "--shading", "gouraud"},
           {"render " + fit + " --ambient -1 -o " + q(dir / "x.png"), "--ambient", "got -1"},
           {"render " + fit + " --exposure 0 -o " + q(dir / "x.png"), "--exposure", "> 0"},
           {"render " + fit + " --yaw nan -o " + q(dir / "x.png"), "--yaw", "got nan"},
           {"render " + fit + " --pitch inf -o " + q(dir / "x.png"), "--pitch", "got inf"},
           {"render " + fit + " -o " + q(dir / "x.bmp"), "-o", "(use .png or .exr)"},
           {"plot " + data + " --theta-i 100 -o " + q(dir / "x.svg"), "--theta-i", "[0, 90)"},
           {"plot " + data + " -o " + q(dir / "x.pdf"), "-o", "(use .svg or .png)"},
           {"report " + data + " -o " + q(dir / "x.pdf"), "-o", "(use .html or .htm)"},
       }) {
    SCOPED_TRACE(c.args);
    const CmdResult r = run_gonio(c.args);
    EXPECT_EQ(r.status, 2);
    expect_one_line_error(r, "gonio: " + c.flag + " ");
    EXPECT_NE(r.err.find(c.detail), std::string::npos) << r.err;
  }
  EXPECT_TRUE(fs::is_empty(dir));
}
