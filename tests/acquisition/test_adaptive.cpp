// The adaptive plan: SPEC parsing, the offline plan, and the closed loop on synthetic Phong
// measurements (the fit recovers the material; refinement concentrates near the specular peak).
#include <gtest/gtest.h>

#include <cmath>

#include "gonio/acquisition/adaptive.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"

using namespace gonio::fit;
using namespace gonio::acquisition;

namespace gonio {
namespace {

PhongModel material(double kd, double ks, double ns) {
  PhongModel m(PhongVariant::Classic, 1, true);
  m.ka = {0.01};
  m.kd = {kd};
  m.ks = {ks};
  m.ns = {ns};
  return m;
}

// f_r of the model with 1% relative Gaussian noise, reproducible per call index.
struct SyntheticMeter {
  PhongModel model;
  double rel_noise = 0.01;
  std::uint64_t calls = 0;
  SampleSet operator()(const std::vector<DirectionPair>& batch) {
    const CounterRng rng(7, stream_id("test.adaptive.noise"));
    SampleSet s({Channel{"P", 532.0}}, true);
    for (const auto& d : batch) {
      const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
      const double fr = model.eval_fr(0, g);
      const double v = fr * (1 + rel_noise * rng.normal(calls++));
      const double sigma = rel_noise * fr + 1e-6;
      s.push_back(d, std::span<const double>(&v, 1), std::span<const double>(&sigma, 1));
    }
    return s;
  }
};

TEST(Adaptive, ParsesItsSpec) {
  const AdaptiveOptions o =
      parse_adaptive_spec("adaptive:120,coarse=30,batch=9,seed=5,max_theta=70");
  EXPECT_EQ(o.budget, 120u);
  EXPECT_EQ(o.coarse, 30u);
  EXPECT_EQ(o.batch, 9u);
  EXPECT_EQ(o.seed, 5u);
  EXPECT_DOUBLE_EQ(o.max_theta_deg, 70);
  EXPECT_THROW(parse_adaptive_spec("adaptive:0"), InvalidOption);
  EXPECT_THROW(parse_adaptive_spec("adaptive:50,coarse=60"), InvalidOption);
  EXPECT_THROW(parse_adaptive_spec("adaptive:50,speed=3"), InvalidOption);
  EXPECT_THROW(parse_adaptive_spec("adaptive:abc"), InvalidOption);
  try {
    (void)parse_adaptive_spec("adaptive:50,speed=3");
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "plan_spec");
  }
  AdaptiveOptions bad;
  bad.specular_share = 1.5;
  try {
    bad.validate();
    ADD_FAILURE() << "specular_share 1.5 accepted";
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "specular_share");
  }
  bad = AdaptiveOptions{};
  bad.budget = 0;
  EXPECT_THROW(AdaptivePlanner(default_sim_rig(), bad), InvalidOption);
}

TEST(Adaptive, OfflinePlanIsCoarsePassPlusStaticRefinement) {
  const Rig rig = default_sim_rig();
  const AdaptiveOptions o = parse_adaptive_spec("adaptive:90");
  const Plan p = make_adaptive_plan(o, rig);
  EXPECT_EQ(p.points.size(), 90u);
  int ridge = 0;
  for (const auto& d : p.points) {
    EXPECT_TRUE(solve(rig, d).angles.has_value());
    EXPECT_LE(d.theta_i, deg_to_rad(80) + 1e-9);
    EXPECT_LE(d.theta_o, deg_to_rad(80) + 1e-9);
    if (PhongGeometry::from(d.wi(), d.wo()).cos_r > std::cos(deg_to_rad(10))) ++ridge;
  }
  // Uniform random pairs put well under 2% within 10 degrees of the mirror direction.
  EXPECT_GT(ridge, 20);
  // Deterministic, and through the single planning function.
  EXPECT_EQ(to_json(make_adaptive_plan(o, rig)), to_json(p));
  const RigPlan rp = make_rig_plan("adaptive:90", rig);
  EXPECT_EQ(rp.plan.points.size() + rp.unreachable.size(), 90u);
  EXPECT_TRUE(rp.unreachable.empty());
}

TEST(Adaptive, ClosedLoopRecoversAGlossyMaterial) {
  const Rig rig = default_sim_rig();
  AdaptiveOptions o = parse_adaptive_spec("adaptive:80");
  AdaptivePlanner planner(rig, o);
  SyntheticMeter meter{material(0.4, 0.3, 200.0)};
  const SampleSet all = run_adaptive(planner, [&](const auto& b) { return meter(b); });
  EXPECT_EQ(all.size(), 80u);
  EXPECT_EQ(planner.proposed(), 80u);
  EXPECT_TRUE(planner.next_batch(all).empty());
  fit::FitOptions fo;
  fo.print_warnings = false;
  fo.threads = 1;
  const FitResult fit = fit_phong(all, fo);
  EXPECT_NEAR(fit.model.kd[0], 0.4, 0.4 * 0.03);
  EXPECT_NEAR(fit.model.ks[0], 0.3, 0.3 * 0.05);
  EXPECT_NEAR(fit.model.ns[0], 200.0, 200.0 * 0.05);
  // Refinement spends measurements on the lobe: within 3 half-widths of the mirror direction.
  const double half = std::acos(std::pow(0.5, 1.0 / 200.0));
  int near_peak = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const DirectionPair d = all.direction(i);
    if (PhongGeometry::from(d.wi(), d.wo()).cos_r > std::cos(3 * half)) ++near_peak;
  }
  EXPECT_GT(near_peak, 15);
}

// adaptive:200 against a dense isotropic grid (thousands of samples), same noise: the fitted
// kd, ks and ns agree within 2%, and ka (a small offset) within 2% of the albedo, for a
// plastic-like and a glossy material.
TEST(Adaptive, TwoHundredMeasurementsMatchADenseGridFit) {
  const Rig rig = default_sim_rig();
  fit::FitOptions fo;
  fo.print_warnings = false;
  fo.threads = 1;
  std::vector<DirectionPair> dense_points;
  for (const auto& d : make_plan("isogrid:6").points)
    if (solve(rig, d).angles) dense_points.push_back(d);
  ASSERT_GT(dense_points.size(), 2000u);
  struct Case {
    const char* name;
    PhongModel truth;
  };
  PhongModel plastic = material(0.5, 0.05, 20.0), glossy = material(0.15, 0.6, 300.0);
  plastic.ka = {0.005};
  glossy.ka = {0.005};
  for (const Case& c : {Case{"plastic", plastic}, Case{"glossy", glossy}}) {
    SyntheticMeter dense_meter{c.truth};
    const FitResult dense = fit_phong(dense_meter(dense_points), fo);
    AdaptivePlanner planner(rig, parse_adaptive_spec("adaptive:200"));
    SyntheticMeter meter{c.truth};
    meter.calls = 1u << 20;  // noise independent of the dense run
    const SampleSet all = run_adaptive(planner, [&](const auto& b) { return meter(b); });
    ASSERT_EQ(all.size(), 200u) << c.name;
    const FitResult fit = fit_phong(all, fo);
    const double albedo = dense.model.ka[0] + dense.model.kd[0] + dense.model.ks[0];
    EXPECT_NEAR(fit.model.kd[0], dense.model.kd[0], 0.02 * dense.model.kd[0]) << c.name;
    EXPECT_NEAR(fit.model.ks[0], dense.model.ks[0], 0.02 * dense.model.ks[0]) << c.name;
    EXPECT_NEAR(fit.model.ns[0], dense.model.ns[0], 0.02 * dense.model.ns[0]) << c.name;
    EXPECT_NEAR(fit.model.ka[0], dense.model.ka[0], 0.02 * albedo) << c.name;
  }
}

}  // namespace
}  // namespace gonio
