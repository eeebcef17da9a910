// End to end: measured materials to RGL .bsdf files and back. A session on the simulated rig with
// a three-channel meter (plan, acquire, pack) exported with `gonio export --to rgl` and read by the
// test-only independent reader agrees with the measurement within its noise; `info`, `convert`
// and `fit` read .bsdf files; ASTM files convert both ways; hostile files exit 1 naming the file.
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "../store/rgl_reference_reader.hpp"
#include "cli_fixture.hpp"
#include "gonio/core/csv.hpp"

using namespace gonio;
using namespace gonio::test;
namespace fs = std::filesystem;

namespace {

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

class CliRgl : public CliTest {
 protected:
  // The simulated rig with an R, G, B meter.
  void write_rgb_rig(const std::string& name) const {
    nlohmann::json rig =
        nlohmann::json::parse(slurp(fs::path(GONIO_SOURCE_DIR) / "rigs" / "sim-rig.json"));
    rig["radiometer"]["channels"] = {{{"name", "R"}, {"wavelength_nm", 630.0}},
                                     {{"name", "G"}, {"wavelength_nm", 532.0}},
                                     {{"name", "B"}, {"wavelength_nm", 465.0}}};
    write(name, rig.dump(2));
  }
};

std::vector<uint8_t> bytes_of(const fs::path& p) {
  const std::string s = slurp(p);
  return {s.begin(), s.end()};
}

}  // namespace

TEST_F(CliRgl, SessionToRglFileAgreesWithTheMeasurementWithinItsNoise) {
  write_rgb_rig("rig3.json");
  const CliResult acq = gonio({"acquire", "--device", "sim:rig=rig3.json,seed=2,noise=20", "--plan",
                               "isogrid:7.5", "--session", "s", "-o", "packed.exr", "-q"});
  ASSERT_EQ(acq.status, 0) << acq.err;
  const CliResult exp =
      gonio({"export", "packed.exr", "--to", "rgl", "-o", "m_rgb.bsdf", "--json"});
  ASSERT_EQ(exp.status, 0) << exp.err;
  const nlohmann::json rep = nlohmann::json::parse(exp.out);
  EXPECT_GE(rep["resolution"], 48);
  EXPECT_EQ(rep["files"][0], "m_rgb.bsdf");
  // E as every export reports it, with the pairs it was estimated on; the warp the exporter chose.
  ASSERT_TRUE(rep["fidelity"].is_object()) << rep.dump();
  EXPECT_GT(rep["fidelity"]["E"].get<double>(), 0.0);
  EXPECT_LT(rep["fidelity"]["E"].get<double>(), 0.05);
  EXPECT_EQ(rep["fidelity"]["pairs"], 40000);
  EXPECT_EQ(rep["fidelity"]["max_theta_deg"], 80.0);
  const std::string warp = rep["warp"];
  EXPECT_TRUE(warp == "vndf-per-elevation" || warp == "shared-vndf" || warp == "data") << warp;
  EXPECT_TRUE(rep["fitted_values"].is_boolean());
  // The measured samples, and the file at their directions through the independent reader.
  ASSERT_EQ(gonio({"convert", "packed.exr", "samples.csv"}).status, 0);
  const SampleSet s = read_csv(path("samples.csv"));
  ASSERT_EQ(s.channel_count(), 3u);
  ASSERT_TRUE(s.has_sigma());
  const ReferenceRglReader reader(bytes_of(path("m_rgb.bsdf")));
  std::vector<double> fr(3);
  double chi2 = 0, n = 0, num = 0, den = 0, rel = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const DirectionPair d = s.direction(i);
    if (d.theta_i > deg_to_rad(70) || d.theta_o > deg_to_rad(70)) continue;
    reader.eval(d.wi(), d.wo(), fr);
    for (int c = 0; c < 3; ++c) {
      const double sigma = std::max(s.sigma(c)[i], 1e-3 * std::abs(s.value(c)[i]) + 1e-9);
      const double z = (fr[c] - s.value(c)[i]) / sigma;
      chi2 += z * z;
      n += 1;
      const double x = std::cbrt(d.wi().z() * fr[c]), y = std::cbrt(d.wi().z() * s.value(c)[i]);
      num += (x - y) * (x - y);
      den += y * y;
      rel += s.sigma(c)[i] / std::max(1e-12, std::abs(s.value(c)[i]));
    }
  }
  ASSERT_GT(n, 300);
  // Within its noise (1.3 % here): the residuals of the file against the measurement stay within
  // 3 sigma RMS (the file adds its interpolation between the measured directions, about 1.5 % at
  // this plan's 7.5-degree spacing), and E at the measured pairs within 0.01.
  EXPECT_LT(std::sqrt(num / den), 0.01);
  EXPECT_LT(chi2 / n, 9.0) << "reduced chi2 over " << n << " values; E " << std::sqrt(num / den)
                           << " mean relative sigma " << rel / n;
}

TEST_F(CliRgl, InfoConvertAndFitReadBsdfFiles) {
  // A MERL-layout table written by convert (from CSV samples), then to .bsdf and back.
  std::string csv = "theta_i,phi_i,theta_o,phi_o,R,G,B\n";
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 3000; ++k) {
    const double ti = std::acos(u(rng)), to = std::acos(u(rng)), po = 360 * u(rng);
    const Vec3 wi = spherical_to_cartesian(ti, 0), wo = spherical_to_cartesian(to, deg_to_rad(po));
    const Vec3 h = (wi + wo).normalized();
    const double spec = 2.0 * std::pow(std::max(0.0, h.z()), 60);
    csv += std::to_string(rad_to_deg(ti)) + ",0," + std::to_string(rad_to_deg(to)) + "," +
           std::to_string(po) + "," + std::to_string(0.12 + spec) + "," +
           std::to_string(0.06 + spec) + "," + std::to_string(0.03 + spec) + "\n";
  }
  write("in.csv", csv);
  const CliResult exp = gonio({"export", "in.csv", "--to", "rgl", "-o", "."});
  ASSERT_EQ(exp.status, 0) << exp.err;
  EXPECT_TRUE(contains(exp.out, "material_rgb.bsdf")) << exp.out;
  EXPECT_TRUE(contains(exp.err, "fidelity E")) << exp.err;
  const CliResult info = gonio({"info", "material_rgb.bsdf"});
  ASSERT_EQ(info.status, 0) << info.err;
  EXPECT_TRUE(contains(info.out + info.err, "rgl")) << info.out;
  ASSERT_EQ(gonio({"convert", "material_rgb.bsdf", "back.binary"}).status, 0);
  const CliResult fit = gonio({"fit", "material_rgb.bsdf", "-o", "fit.json"});
  EXPECT_EQ(fit.status, 0) << fit.err;
  const CliResult render = gonio({"render", "material_rgb.bsdf", "-o", "r.png", "--size", "32"});
  EXPECT_EQ(render.status, 0) << render.err;
  const CliResult plot = gonio({"plot", "material_rgb.bsdf", "-o", "p.svg"});
  EXPECT_EQ(plot.status, 0) << plot.err;
  const CliResult spec = gonio({"export", "in.csv", "--to", "rgl-spectral", "-o", "m_spec.bsdf",
                                "--resolution", "32", "--incident-elevations", "8"});
  ASSERT_EQ(spec.status, 0) << spec.err;
  EXPECT_TRUE(contains(spec.err, "upsampled")) << spec.err;
  // ASTM both ways.
  ASSERT_EQ(gonio({"convert", "in.csv", "m.astm"}).status, 0);
  EXPECT_TRUE(contains(slurp(path("m.astm")), "VARS theta_i,phi_i,theta_s,phi_s,R,G,B"));
  const CliResult astm_info = gonio({"info", "m.astm"});
  EXPECT_EQ(astm_info.status, 0) << astm_info.err;
}

TEST_F(CliRgl, HostileFilesExitOneNamingTheFile) {
  std::string bad = std::string("tensor_file\0", 12) + std::string("\x01\x00\xff\xff\xff\xff", 6);
  write("bad.bsdf", bad);
  const CliResult r = gonio({"info", "bad.bsdf"});
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(contains(r.err, "bad.bsdf: RGL tensor file declares")) << r.err;
  write("bad.astm", "SAMPLE_NAME x\nVARS theta_i,phi_i,theta_s,phi_s,Y\n0.1,0,nan,0,1\n");
  const CliResult a = gonio({"info", "bad.astm"});
  EXPECT_EQ(a.status, 1);
  EXPECT_TRUE(contains(a.err, "bad.astm:3:")) << a.err;
  const CliResult o =
      gonio({"export", "bad.astm", "--to", "rgl", "-o", "x.bsdf", "--resolution", "4"});
  EXPECT_EQ(o.status, 2);
  EXPECT_TRUE(contains(o.err, "--resolution")) << o.err;
}
