// The simulated rig end to end: device URIs and fault lists, and an acquisition whose calibrated
// f_r recovers the ground-truth material (noiseless: to the meter's number formatting; noisy:
// within the propagated sigma, checked against the scatter of the values).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

TEST(DeviceUri, ParsesSchemesAndPairs) {
  const DeviceUri a = parse_device_uri("sim");
  EXPECT_EQ(a.scheme, "sim");
  EXPECT_TRUE(a.params.empty());
  const DeviceUri b =
      parse_device_uri("sim:material=glossy,noise=0.5,seed=3,faults=timeout:20+saturate");
  EXPECT_EQ(b.params.at("material"), "glossy");
  EXPECT_EQ(b.params.at("noise"), "0.5");
  EXPECT_EQ(b.params.at("faults"), "timeout:20+saturate");
  EXPECT_EQ(parse_device_uri("usb:rig=my.json").params.at("rig"), "my.json");
  EXPECT_THROW(parse_device_uri("serial:x"), InvalidOption);
  EXPECT_THROW(parse_device_uri("sim:colour=red"), InvalidOption);
  EXPECT_THROW(parse_device_uri("sim:seed"), InvalidOption);
  EXPECT_THROW(parse_device_uri("sim:seed=1,seed=2"), InvalidOption);
  EXPECT_THROW(parse_device_uri("usb:material=x"), InvalidOption);
}

TEST(DeviceUri, ParsesFaultLists) {
  const SimFaults f =
      parse_sim_faults("timeout:20+disconnect:300+saturate+limit:tau@-30.5+stall:omega@7");
  EXPECT_EQ(f.timeout_every, 20u);
  EXPECT_EQ(f.disconnect_after, 300u);
  EXPECT_TRUE(f.saturate);
  EXPECT_EQ(f.limit_axis, "tau");
  EXPECT_DOUBLE_EQ(f.limit_deg, -30.5);
  EXPECT_EQ(f.stall_axis, "omega");
  EXPECT_EQ(f.stall_from_sample, 7u);
  EXPECT_EQ(parse_sim_faults("timeout").timeout_every, 50u);
  EXPECT_EQ(parse_sim_faults("").timeout_every, 0u);
  for (const char* bad : {"explode", "timeout:x", "timeout:1", "limit:zeta@3", "limit:tau",
                          "stall:omega@-1", "saturate:3", "limit:tau@abc", "disconnect:0"})
    EXPECT_THROW(parse_sim_faults(bad), InvalidOption) << bad;
  // The unknown-kind message lists every kind of the table, as written.
  try {
    (void)parse_sim_faults("explode");
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "sim:faults");
    for (const auto& kind : kSimFaultKinds)
      EXPECT_NE(std::string(e.what()).find(std::string(kind.form)), std::string::npos) << e.what();
  }
}

TEST(SimulatedMaterial, BuiltinsAndFiles) {
  for (const auto& name : builtin_material_names()) EXPECT_NE(load_sim_material(name), nullptr);
  EXPECT_THROW(load_sim_material("no-such-material"), InvalidOption);
}

SampleSet acquire(const std::string& material, double noise, const fs::path& dir,
                  const Plan& plan) {
  const Rig rig = default_sim_rig();
  SimulationConfig sim;
  sim.material = load_sim_material(material);
  sim.noise = noise;
  sim.seed = 3;
  RigDevices dev = make_simulated_rig(rig, sim);
  SessionOptions o;
  o.dir = dir;
  o.device_uri = "sim";
  const SessionResult r = run_session(plan, rig, dev, o);
  EXPECT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  return pack_session(dir);
}

TEST(SimulatedRig, NoiselessAcquisitionRecoversTheMaterial) {
  const fs::path dir =
      fs::temp_directory_path() / ("gonio_simrig_exact_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const Plan plan = make_plan("random:25", 4);
  const SampleSet s = acquire("plastic", 0.0, dir, plan);
  ASSERT_GT(s.size(), 15u);
  // The meter (532 nm) sees the G channel of the material at the measured geometry.
  const BrdfPtr truth = load_sim_material("plastic");
  std::vector<double> fr(3);
  for (std::size_t i = 0; i < s.size(); ++i) {
    const DirectionPair d = s.direction(i);
    truth->eval(d.wi(), d.wo(), fr);
    EXPECT_NEAR(s.value(0)[i], fr[1], 1e-5 * fr[1] + 1e-9) << i;
  }
  fs::remove_all(dir);
}

TEST(SimulatedRig, NoisyValuesScatterAsTheirSigmaSays) {
  const fs::path dir =
      fs::temp_directory_path() / ("gonio_simrig_noisy_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const Plan plan = make_plan("random:120", 6);
  const SampleSet s = acquire("matte", 30.0, dir, plan);  // strong noise to see it
  ASSERT_GT(s.size(), 80u);
  // Lambertian: f_r = kd / pi everywhere; the normalised residuals have unit variance.
  const double want = 0.8 / kPi;
  double chi2 = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double z = (s.value(0)[i] - want) / s.sigma(0)[i];
    chi2 += z * z;
  }
  const double reduced = chi2 / static_cast<double>(s.size());
  EXPECT_GT(reduced, 0.6);
  EXPECT_LT(reduced, 1.6);
  fs::remove_all(dir);
}

// A pure Lambertian surface of albedo kd has f_r = kd / pi at every geometry, so pi f_r recovers
// the albedo of the channel the meter sees (532 nm: G of an R, G, B material) within its
// uncertainty: the reading noise averaged over the samples plus the calibration's common error.
// A lost or doubled diffuse level (a dark or stray level subtracted wrongly, a wrong reference or
// solid angle, f_r confused with y) or a channel mix-up fails it.
TEST(SimulatedRig, LambertianAcquisitionRecoversTheAlbedoWithinItsSigma) {
  const fs::path dir =
      fs::temp_directory_path() / ("gonio_simrig_lambert_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path material = dir / "lambert.json";
  {
    std::ofstream out(material);
    out << R"({"model": "phong", "variant": "classic",
      "channels": [{"name": "R", "wavelength_nm": 630}, {"name": "G", "wavelength_nm": 532},
                   {"name": "B", "wavelength_nm": 465}],
      "params": {"ka": [0, 0, 0], "kd": [0.7, 0.5, 0.3], "ks": [0, 0, 0], "ns": 1}})";
  }
  const fs::path session = dir / "session";
  const SampleSet s = acquire(material.string(), 1.0, session, make_plan("random:150", 8));
  ASSERT_GT(s.size(), 100u);
  double sum_w = 0, sum_wx = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double kd = kPi * s.value(0)[i], sigma = kPi * s.sigma(0)[i];
    ASSERT_GT(sigma, 0.0);
    sum_w += 1 / (sigma * sigma);
    sum_wx += kd / (sigma * sigma);
  }
  const double kd = sum_wx / sum_w;
  const double statistical = 1 / std::sqrt(sum_w);
  // The calibration's error is common to the samples: its mean over them, not reduced by their
  // number.
  const SessionContents stored = read_session(session);
  ASSERT_TRUE(stored.calibration);
  double systematic = 0;
  for (const auto& r : stored.journal.records) {
    const double cos_o = std::cos(forward_kinematics(r.encoder).theta_o);
    systematic +=
        kPi * calibrate(*stored.calibration, 0, r.reading_w[0], r.range_w[0], cos_o).systematic;
  }
  systematic /= static_cast<double>(stored.journal.records.size());
  const double sigma = std::hypot(statistical, systematic);
  EXPECT_NEAR(kd, 0.5, 4 * sigma) << "statistical " << statistical << ", systematic " << systematic;
  EXPECT_LT(sigma, 1e-3);  // the check is sharp: 0.2% of the albedo
  // The 1 mW beam is read on the 1 mW range, not on the next one with ten times its read noise.
  EXPECT_NEAR(stored.calibration->channels[0].reference_range_w, 1e-3, 1e-12);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
