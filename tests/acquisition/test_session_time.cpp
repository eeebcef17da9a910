// The rig time a simulated session reports against the plan's estimate (the same motion profile,
// concurrent axes, settling and integration), and the plan's reachability against the session's
// for targets on the boundary of the detector-source separation.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "gonio/acquisition/estimate.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("gonio_session_time_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

SessionResult acquire(const Plan& plan, const Rig& rig, const fs::path& dir, SessionOptions& opts) {
  SimulationConfig sim;
  sim.material = load_sim_material("plastic");
  sim.seed = 3;
  RigDevices dev = make_simulated_rig(rig, sim);
  opts.dir = dir;
  opts.device_uri = "sim:seed=3";
  opts.calibration.dark_readings = 4;
  opts.calibration.reference_readings = 4;
  return run_session(plan, rig, dev, opts);
}

// The session waits for the slowest axis of every move (all axes move at once), settles, reads:
// what the estimate adds up. What it adds beyond that is the polling of the stages (the host
// sees a completion at the next 2 ms latency tick), so the agreement is stated at 1%.
void expect_rig_time_matches_estimate(const std::string& spec, std::uint64_t seed) {
  const Rig rig = default_sim_rig();
  PlanningOptions po;
  po.seed = seed;
  const RigPlan rp = make_rig_plan(spec, rig, po);
  ASSERT_GT(rp.plan.points.size(), 20u) << spec;
  const fs::path dir = fresh_dir("estimate");
  SessionOptions opts;
  const SessionResult r = acquire(rp.plan, rig, dir, opts);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  ASSERT_EQ(r.summary.measured, rp.plan.points.size()) << spec;
  EXPECT_EQ(r.summary.unreachable, 0u) << spec;

  const double measuring = r.summary.rig_seconds - r.summary.setup_rig_seconds;
  const double predicted = rp.estimate.total_s();
  EXPECT_NEAR(measuring, predicted, 0.01 * predicted) << spec;
  // The session is never faster than the model: nothing it does is free.
  EXPECT_GE(measuring, predicted * (1 - 1e-4)) << spec;

  // The set-up: the calibration readings (darks on the ranges the meter has, the reference).
  const double setup =
      setup_time(rig, opts.calibration.ranges_w.size(), opts.calibration.dark_readings,
                 opts.calibration.reference_readings);
  EXPECT_GT(r.summary.setup_rig_seconds, 0.0);
  EXPECT_LE(r.summary.setup_rig_seconds, 1.2 * setup + 0.5) << spec;
  EXPECT_NEAR(r.summary.rig_seconds, predicted + setup, 0.02 * (predicted + setup)) << spec;
  fs::remove_all(dir);
}

TEST(SessionTime, RandomPlanRigTimeMatchesTheEstimate) {
  expect_rig_time_matches_estimate("random:40", 5);
}

TEST(SessionTime, IsotropicGridRigTimeMatchesTheEstimate) {
  // The planner holds phi and picks each target's solution for its order; the session has to
  // drive those same solutions, not solve the points again on its own.
  expect_rig_time_matches_estimate("isogrid:30", 0);
}

// Targets whose detector is exactly min_detector_separation_deg from the source: the plan and
// the session (which reads the plan back from its file) must agree on every one of them.
TEST(SessionTime, PlanAndSessionAgreeOnTargetsAtTheSeparationLimit) {
  const Rig rig = default_sim_rig();
  const double sep = deg_to_rad(rig.source.min_detector_separation_deg);
  Plan plan;
  plan.spec = "separation boundary";
  for (int k = 0; k < 12; ++k) {
    const double ti = deg_to_rad(2.5 * k);
    // In the plane of incidence on the same side: the angle between wi and wo is |ti - to|.
    plan.points.push_back({ti, 0.0, ti + sep, 0.0});
    if (ti >= sep) plan.points.push_back({ti, 0.0, ti - sep, 0.0});
    // Off the plane: wo at the separation angle from wi, rotated about it.
    const Vec3 wi = spherical_to_cartesian(ti + 0.3, 0.0);
    const Vec3 axis = wi.cross(Vec3::UnitY()).normalized();
    const Vec3 wo = std::cos(sep) * wi + std::sin(sep) * axis.cross(wi);
    plan.points.push_back(DirectionPair::from_vectors(wi, wo));
  }
  const RigPlan rp = plan_on_rig(plan, rig);
  EXPECT_TRUE(rp.unreachable.empty())
      << rp.unreachable.size() << " unreachable, e.g. " << rp.unreachable.front().reason;

  // Through the plan file (degrees, rounded) as a session reads it.
  const fs::path dir = fresh_dir("boundary");
  fs::create_directories(dir);
  write_plan(dir / "plan.json", rp.plan);
  const Plan back = read_plan(dir / "plan.json");
  const auto angles = plan_axis_angles(back, rig);
  for (std::size_t k = 0; k < angles.size(); ++k) {
    ASSERT_TRUE(angles[k].has_value()) << "point " << k;
    // The same point solved again from its rounded degrees is reachable too.
    EXPECT_TRUE(solve(rig, back.points[k]).angles.has_value())
        << "point " << k << ": " << solve(rig, back.points[k]).reason;
  }
  fs::remove_all(dir);

  SessionOptions opts;
  const fs::path sdir = fresh_dir("boundary_session");
  const SessionResult r = acquire(back, rig, sdir, opts);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_EQ(r.summary.unreachable, rp.unreachable.size());
  EXPECT_EQ(r.summary.measured, back.points.size());
  fs::remove_all(sdir);
}

// A dense isotropic grid has many targets on the separation limit (theta_o = theta_i +/- 5 deg
// in the plane): the plan file read back keeps every planned point reachable, both with the
// recorded axes and solved again.
TEST(SessionTime, IsotropicGridPointsStayReachableThroughThePlanFile) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("isogrid:5", rig);
  const fs::path dir = fresh_dir("isogrid5");
  fs::create_directories(dir);
  write_plan(dir / "plan.json", rp.plan);
  const Plan back = read_plan(dir / "plan.json");
  fs::remove_all(dir);
  ASSERT_EQ(back.points.size(), rp.plan.points.size());
  std::size_t at_limit = 0, lost_axes = 0, lost_solve = 0;
  const auto angles = plan_axis_angles(back, rig);
  for (std::size_t k = 0; k < back.points.size(); ++k) {
    const double d =
        std::abs(std::abs(rp.angles[k].delta) - rig.source.min_detector_separation_deg);
    if (d < 1e-6) ++at_limit;
    if (!angles[k]) ++lost_axes;
    if (!solve(rig, back.points[k]).angles) ++lost_solve;
  }
  EXPECT_GT(at_limit, 10u);  // the case this is about is there
  EXPECT_EQ(lost_axes, 0u);
  EXPECT_EQ(lost_solve, 0u);
}

}  // namespace
}  // namespace gonio
