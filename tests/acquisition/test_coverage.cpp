// The coverage measure of a plan's readings: the isotropic embedding and distance (the same for a
// geometry turned about the normal or mirrored), the nearest reading found as by brute force, and
// the distances a regular grid leaves, the quick check against given figures.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "gonio/acquisition/coverage.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

DirectionPair deg(double ti, double pi, double to, double po) {
  return {deg_to_rad(ti), deg_to_rad(pi), deg_to_rad(to), deg_to_rad(po)};
}

TEST(Coverage, DistanceIgnoresTurnsAboutTheNormalAndTheMirror) {
  const auto a = isotropic_embedding(deg(30, 0, 50, 120));
  EXPECT_NEAR(isotropic_distance(a, isotropic_embedding(deg(30, 77, 50, 197))), 0, 1e-7);
  EXPECT_NEAR(isotropic_distance(a, isotropic_embedding(deg(30, 0, 50, -120))), 0, 1e-7);
  // A change of theta_o alone is what it is.
  EXPECT_NEAR(rad_to_deg(isotropic_distance(a, isotropic_embedding(deg(30, 0, 52, 120)))), 2, 1e-3);
  // At the pole the azimuth of the light means nothing: turning wo about the normal is free.
  EXPECT_NEAR(isotropic_distance(isotropic_embedding(deg(0, 0, 50, 40)),
                                 isotropic_embedding(deg(0, 0, 50, 130))),
              0, 1e-7);
  // Near it, the best turn shares the azimuth difference by sin^2 theta.
  const double d = rad_to_deg(isotropic_distance(isotropic_embedding(deg(3, 0, 60, 160)),
                                                 isotropic_embedding(deg(3, 0, 60, 180))));
  EXPECT_LT(d, 1.2);
  EXPECT_GT(d, 0.5);
}

TEST(Coverage, NearestReadingAsByBruteForce) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  auto random_geometry = [&] { return deg(85 * u(rng), 360 * u(rng), 85 * u(rng), 360 * u(rng)); };
  std::vector<DirectionPair> readings;
  for (int k = 0; k < 400; ++k) readings.push_back(random_geometry());
  const Rig rig = default_sim_rig();
  CoverageOptions o;
  o.samples = 300;
  const Coverage c = measure_coverage(readings, rig, o);
  // The worst sample's nearest reading, by brute force.
  double best = 1e9;
  const auto q = isotropic_embedding(c.worst_at);
  for (const DirectionPair& r : readings)
    best = std::min(best, isotropic_distance(q, isotropic_embedding(r)));
  EXPECT_NEAR(c.worst_deg, rad_to_deg(best), 1e-9);
  EXPECT_LE(c.p999_deg, c.worst_deg);
  EXPECT_LE(c.p99_deg, c.p999_deg);
  EXPECT_LE(c.mean_deg, c.p99_deg);
  EXPECT_EQ(c.samples, 300u);
  EXPECT_GT(c.mean_deg, 0);
  // One sample at a time (the worst is that sample): every one's nearest reading is the brute
  // force one.
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    CoverageOptions one;
    one.samples = 1;
    one.seed = seed;
    const Coverage s = measure_coverage(readings, rig, one);
    const auto e = isotropic_embedding(s.worst_at);
    double nearest = 1e9;
    for (const DirectionPair& r : readings)
      nearest = std::min(nearest, isotropic_distance(e, isotropic_embedding(r)));
    EXPECT_NEAR(s.worst_deg, rad_to_deg(nearest), 1e-9) << "seed " << seed;
  }
}

// The check gives the answer of the figures, whatever the thread count; so do the figures.
TEST(Coverage, CheckAgreesWithTheFiguresOnAnyThreadCount) {
  const Rig rig = default_sim_rig();
  CoverageOptions o;
  o.max_theta_deg = 80;
  o.samples = 20000;
  const std::vector<DirectionPair> samples = coverage_samples(rig, o);
  ASSERT_EQ(samples.size(), 20000u);
  const std::vector<DirectionPair> readings = make_plan("isogrid:10").points;
  const Coverage c = measure_coverage(readings, samples);
  const Coverage threaded = measure_coverage(readings, samples, 2);
  EXPECT_EQ(c.worst_deg, threaded.worst_deg);
  EXPECT_EQ(c.p999_deg, threaded.p999_deg);
  EXPECT_EQ(c.mean_deg, threaded.mean_deg);
  const Coverage direct = measure_coverage(readings, rig, o);
  EXPECT_EQ(c.worst_deg, direct.worst_deg);
  EXPECT_EQ(c.p999_deg, direct.p999_deg);
  for (int threads : {1, 2}) {
    EXPECT_TRUE(covers_within(readings, samples, c.worst_deg, c.p999_deg, threads));
    EXPECT_FALSE(covers_within(readings, samples, c.worst_deg - 1e-6, c.p999_deg, threads));
    EXPECT_FALSE(covers_within(readings, samples, c.worst_deg, c.p999_deg - 1e-6, threads));
    EXPECT_TRUE(covers_within(readings, samples, c.worst_deg + 1, c.p999_deg + 1e-6, threads));
  }
}

TEST(Coverage, AFinerGridCoversCloser) {
  const Rig rig = default_sim_rig();
  CoverageOptions o;
  o.max_theta_deg = 80;
  o.samples = 20000;
  const Coverage coarse = measure_coverage(make_plan("isogrid:20").points, rig, o);
  const Coverage fine = measure_coverage(make_plan("isogrid:10").points, rig, o);
  EXPECT_LT(fine.worst_deg, coarse.worst_deg);
  // A 10-degree cell's half diagonal in (theta_i, theta_o, phi_d) with the azimuth weighed by
  // at most 1 / sqrt(2): 5 sqrt(2.5) = 7.9 degrees at worst.
  EXPECT_LT(fine.worst_deg, 7.95);
  EXPECT_GT(fine.worst_deg, 6.0);
  CoverageOptions bad = o;
  bad.max_theta_deg = 95;
  EXPECT_THROW(measure_coverage(make_plan("isogrid:20").points, rig, bad), InvalidOption);
}

}  // namespace
}  // namespace gonio
