// The virtual optical bench and the simulated detector: the absolute-method radiometry recovers
// the ground-truth BRDF, stray / ambient light and the shutter, noise that depends on the seed
// and the geometry but not on the reading order, noise statistics against the configured sigma,
// dark drift and integration time on the virtual clock.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "gonio/core/phong.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "test_pm100_rig.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

BrdfPtr phong_sample() {
  PhongModel m(PhongVariant::Normalized, 1, true);
  m.kd = {0.4};
  m.ks = {0.3};
  m.ka = {0.0};
  m.ns = {20};
  return std::make_shared<PhongBrdf>(m, std::vector<Channel>{{"Y", 550.0}});
}

TEST(OpticalBench, AbsoluteMethodRecoversTheBrdf) {
  DirectionPair g{deg_to_rad(25), deg_to_rad(10), deg_to_rad(35), deg_to_rad(200)};
  OpticalBenchConfig optics;
  optics.source_power_w = {2e-3};
  optics.detector_solid_angle_sr = 2 * kPi * (1 - 250 / std::sqrt(250.0 * 250 + 2.5 * 2.5));
  const auto sample = phong_sample();
  OpticalBench bench(optics, sample, [&] { return g; });
  for (const double theta_o : {0.0, 20.0, 45.0, 70.0}) {
    g.theta_o = deg_to_rad(theta_o);
    const double vs = bench.detector_power(0);
    double fr = 0;
    sample->eval(g.wi(), g.wo(), std::span(&fr, 1));
    // f_r = V_s / (V_i Omega_d cos theta_o) with V_i the source power read directly.
    const double recovered =
        vs / (bench.source_power(0) * optics.detector_solid_angle_sr * std::cos(g.theta_o));
    EXPECT_NEAR(recovered, fr, 1e-12 * fr) << theta_o;
  }
  g.theta_o = deg_to_rad(100);
  EXPECT_EQ(bench.detector_power(0), 0.0);
}

TEST(OpticalBench, StrayAndAmbientLightAndTheShutter) {
  DirectionPair g{0, 0, deg_to_rad(60), 0};
  OpticalBenchConfig optics;
  optics.stray_fraction = 1e-5;
  optics.ambient_w = 3e-9;
  auto sample = std::make_shared<test::LambertBrdf>(std::vector<double>{kPi},
                                                    std::vector<Channel>{{"Y", {}}});
  OpticalBench bench(optics, sample, [&] { return g; });
  // f_r = 1: signal = 1e-3 * 1 * 0.5 * 1e-3.
  EXPECT_NEAR(bench.signal_power(0), 5e-7, 1e-20);
  EXPECT_NEAR(bench.detector_power(0), 5e-7 + 1e-8 + 3e-9, 1e-20);
  bench.set_shutter_open(false);
  EXPECT_NEAR(bench.detector_power(0), 3e-9, 1e-24);
  EXPECT_THROW(OpticalBench(OpticalBenchConfig{{-1.0}, 1e-3, 0, 0}, sample, [&] { return g; }),
               Error);
  EXPECT_THROW(OpticalBench(optics, nullptr, [&] { return g; }), Error);
}

TEST(OpticalBench, WavelengthPicksTheNearestChannel) {
  test::MeterRig rig;
  EXPECT_EQ(rig.bench->channel_for_wavelength(640, 2), 0u);
  EXPECT_EQ(rig.bench->channel_for_wavelength(540, 0), 1u);
  EXPECT_EQ(rig.bench->channel_for_wavelength(300, 0), 2u);
}

struct NoisyRig {
  test::MeterRig rig;
  SimulatedBus bus{rig.clock};
  std::unique_ptr<Pm100Radiometer> meter;
  NoisyRig(std::uint64_t seed, double read_noise_rel, double shot_noise_w, int averaging = 1)
      : rig(config(seed, read_noise_rel, shot_noise_w)) {
    bus.add(rig.meter);
    meter = Pm100Radiometer::open(bus, "P0000001", {}, rig.clock);
    meter->set_range(0, 1e-6);
    if (averaging > 1) meter->set_averaging(0, averaging);
  }
  static Pm100SimConfig config(std::uint64_t seed, double read_noise_rel, double shot_noise_w) {
    auto c = test::meter_config("P0000001");
    c.seed = seed;
    c.read_noise_rel = read_noise_rel;
    c.shot_noise_w = shot_noise_w;
    return c;
  }
  double read_at(double phi_o_deg) {
    rig.set_geometry(30, 0, 40, phi_o_deg);
    return meter->read_power(0);
  }
};

TEST(SimulatedDetector, NoiseDependsOnSeedAndGeometryNotOnOrder) {
  NoisyRig a(7, 1e-3, 1e-12), b(7, 1e-3, 1e-12), c(8, 1e-3, 1e-12);
  const std::vector<double> phis = {100, 120, 140, 160, 180};
  std::map<double, double> forward, backward;
  for (const double p : phis) forward[p] = a.read_at(p);
  for (auto it = phis.rbegin(); it != phis.rend(); ++it) backward[*it] = b.read_at(*it);
  const double truth = a.rig.meter->expected_reading(0);
  for (const double p : phis) {
    EXPECT_EQ(forward[p], backward[p]) << p;
    EXPECT_NE(forward[p], truth);              // noise is there
    EXPECT_NE(c.read_at(p), forward[p]) << p;  // another seed, other noise
  }
  // Repeated readings at one geometry differ from each other, identically in both rigs; a run
  // of readings at a geometry restarts its count when the geometry changes.
  a.read_at(200);
  b.read_at(200);
  const double a1 = a.read_at(100), a2 = a.read_at(100);
  const double b1 = b.read_at(100), b2 = b.read_at(100);
  EXPECT_EQ(a1, forward[100]);
  EXPECT_NE(a1, a2);
  EXPECT_EQ(a1, b1);
  EXPECT_EQ(a2, b2);
}

// Sample mean and standard deviation of n readings at distinct geometries of equal truth.
std::pair<double, double> stats(NoisyRig& r, int n) {
  double sum = 0, sum2 = 0;
  for (int i = 0; i < n; ++i) {
    const double v = r.read_at(90 + 0.01 * i);  // same Lambertian value, distinct keys
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  return {mean, std::sqrt((sum2 - n * mean * mean) / (n - 1))};
}

TEST(SimulatedDetector, NoiseMatchesTheConfiguredSigma) {
  const int n = 4000;
  const double truth = 1e-3 * 0.8 / kPi * std::cos(deg_to_rad(40)) * 1e-3;
  {
    NoisyRig r(3, 1e-3, 0);  // read noise: sigma = 1e-3 * 1e-6 W range
    const auto [mean, sd] = stats(r, n);
    EXPECT_NEAR(sd, 1e-9, 0.05e-9);
    EXPECT_NEAR(mean, truth, 4 * 1e-9 / std::sqrt(n));
  }
  {
    NoisyRig r(3, 0, 1e-12);  // shot noise: sigma = sqrt(1e-12 * P)
    const auto [mean, sd] = stats(r, n);
    EXPECT_NEAR(sd, std::sqrt(1e-12 * truth), 0.05 * std::sqrt(1e-12 * truth));
  }
  {
    NoisyRig r(3, 1e-3, 0, 16);  // averaging 16 samples: sigma / 4
    const auto [mean, sd] = stats(r, n);
    EXPECT_NEAR(sd, 0.25e-9, 0.0125e-9);
  }
}

TEST(SimulatedDetector, DarkDriftAndIntegrationTimeFollowTheClock) {
  auto config = test::meter_config("P0000001");
  config.dark_offset_w = 1e-9;
  config.dark_drift_w_per_s = 2e-10;
  config.sample_time = 1ms;
  test::MeterRig rig(config);
  SimulatedBus bus(rig.clock);
  bus.add(rig.meter);
  auto meter = Pm100Radiometer::open(bus, "P0000001", {}, rig.clock);
  meter->set_averaging(0, 10);
  const double signal = 1e-3 * 0.8 / kPi * std::cos(deg_to_rad(40)) * 1e-3;
  const auto t0 = rig.clock->now();
  const double first = meter->read_power(0);
  const auto t1 = rig.clock->now();
  EXPECT_EQ(t1 - t0, 10ms);  // 10 samples of 1 ms
  const double t1_s = std::chrono::duration<double>(t1).count();
  EXPECT_NEAR(first, signal + 1e-9 + 2e-10 * t1_s, 1e-17);
  rig.clock->advance(std::chrono::seconds(100));
  const double later = meter->read_power(0);
  EXPECT_NEAR(later - first, 2e-10 * 100.01, 1e-16);
}

}  // namespace
}  // namespace gonio
