// Sweep plans: the SPEC's grammar, sweeps of each family within the stages' limits with readings
// every STEP or finer, the arm's every isogrid geometry within half a STEP of a reading, the tilt
// sweeps covering the domain as the isogrid does, the planner's choice of family (tightened until
// it covers, or reported when it cannot), the time model and the plan file's record of the
// sweeps.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "gonio/acquisition/adaptive.hpp"
#include "gonio/acquisition/coverage.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/sweep.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::fit;
using namespace gonio::acquisition;

namespace gonio {
namespace {

using acquisition::make_sweep_plan;
using acquisition::parse_sweep_spec;
using acquisition::Sweep;
using acquisition::SweepOptions;

// The detector direction of a geometry in the frame where the light is at phi = 0, mirrored to
// y >= 0: what an isotropic material sees of it.
Vec3 canonical_wo(const DirectionPair& d) {
  DirectionPair c = d;
  double phi = wrap_phi(d.phi_o - d.phi_i);
  if (phi > kPi) phi = 2 * kPi - phi;
  c.phi_i = 0;
  c.phi_o = phi;
  return c.wo();
}

TEST(SweepPlan, SpecGrammar) {
  EXPECT_DOUBLE_EQ(parse_sweep_spec("sweep:5").step_deg, 5);
  const SweepOptions o = parse_sweep_spec("sweep:2.5,axis=delta,max_theta=60");
  EXPECT_DOUBLE_EQ(o.step_deg, 2.5);
  EXPECT_EQ(o.axis, Axis::Delta);
  EXPECT_DOUBLE_EQ(o.max_theta_deg, 60);
  EXPECT_EQ(parse_sweep_spec("sweep:5,axis=tau").axis, Axis::Tau);
  EXPECT_EQ(parse_sweep_spec("sweep:5,axis=omega").axis, Axis::Omega);
  EXPECT_FALSE(parse_sweep_spec("sweep:5").axis.has_value());
  for (const char* bad :
       {"sweep:", "sweep:0", "sweep:-1", "sweep:5,axis=foo", "sweep:5,axis=phi", "sweep:5,speed=3",
        "sweep:5,6", "sweep:5,max_theta=95", "sweep:5,adaptive=0", "sweep:5,adaptive=x"}) {
    try {
      parse_sweep_spec(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InvalidOption& e) {
      EXPECT_EQ(e.field(), "plan_spec") << bad;
    }
  }
  SweepOptions wrong;
  wrong.step_deg = 0;
  EXPECT_THROW(wrong.validate(), InvalidOption);
  SweepOptions spin;
  spin.axis = Axis::Phi;
  try {
    spin.validate();
    ADD_FAILURE() << "axis phi was accepted";
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "axis");
  }
}

TEST(SweepPlan, SweepsWithinLimitsReadingEveryStep) {
  const Rig rig = default_sim_rig();
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:5,axis=delta"), rig);
  ASSERT_FALSE(sp.sweeps.empty());
  // The arm's circles as designed do not cover as isogrid:5 does: tightened, they do, and the
  // rays go on 0.2 STEP beyond the domain's edge.
  EXPECT_TRUE(sp.covers);
  EXPECT_GT(sp.plan.extra.at("sweep_coverage").at("tightening").get<int>(), 0);
  const double edge =
      85 + (sp.plan.extra.at("sweep_coverage").at("tightening").get<int>() > 0 ? 1.0 : 0.0);
  ASSERT_EQ(sp.angles.size(), sp.plan.points.size());
  std::size_t next = 0, blind = 0;
  for (const Sweep& s : sp.sweeps) {
    EXPECT_EQ(s.first, next);
    next += s.points();
    EXPECT_EQ(s.axis, Axis::Delta);
    EXPECT_LE(s.velocity_deg_s, rig.axis(Axis::Delta).max_velocity_deg_s);
    EXPECT_LE(s.acceleration_deg_s2, rig.axis(Axis::Delta).acceleration_deg_s2);
    EXPECT_GE(std::abs(s.from_deg), rig.source.min_detector_separation_deg - 1e-9);
    EXPECT_GE(std::abs(s.to_deg), rig.source.min_detector_separation_deg - 1e-9);
    EXPECT_LE(std::abs(s.to_deg), 175 + 1e-9);
    // Readings back to back along the move but for its last 1% and 50 ms (the host's exchanges
    // between readings take some time), never more than STEP apart.
    const double read_for = 0.99 * s.duration_s() - 0.05;
    EXPECT_LE(static_cast<double>(s.readings) * s.reading_s, read_for + 1e-9);
    EXPECT_GT(static_cast<double>(s.readings + 1) * s.reading_s, read_for);
    std::optional<AxisAngles> last;
    for (std::size_t k = 0; k < s.readings; ++k) {
      const AxisAngles at = s.angles_at((static_cast<double>(k) + 0.5) * s.reading_s);
      if (last) {
        EXPECT_LE(std::abs(at.delta - last->delta), 5.0);
      }
      last = at;
      const auto point = s.point_of(k);
      // Only the readings with the arm in front of the source are not recorded.
      EXPECT_EQ(!point, std::abs(at.delta) < rig.source.min_detector_separation_deg - 1e-6);
      if (!point) {
        ++blind;
        continue;
      }
      const AxisAngles& a = sp.angles[*point];
      EXPECT_DOUBLE_EQ(a.delta, at.delta);
      EXPECT_DOUBLE_EQ(a.omega, s.held.omega);
      EXPECT_DOUBLE_EQ(a.tau, s.held.tau);
      EXPECT_DOUBLE_EQ(a.phi, 0.0);
      const DirectionPair& d = sp.plan.points[*point];
      EXPECT_LE(rad_to_deg(d.theta_o), edge + 1e-6);
      EXPECT_TRUE(check_reachable(rig, a).reachable);
    }
  }
  EXPECT_GT(blind, 0u);
  EXPECT_EQ(next, sp.plan.points.size());
}

// Sweeps of tau and of omega: the other axes held, light and detector a fixed delta apart (never
// in front of the source), readings within the domain and its reach and every STEP or finer.
TEST(SweepPlan, TiltAndTurnSweepsWithinLimitsReadingEveryStep) {
  const Rig rig = default_sim_rig();
  for (const char* spec : {"sweep:10,axis=tau", "sweep:10,axis=omega"}) {
    const auto sp = make_sweep_plan(parse_sweep_spec(spec), rig);
    const Axis axis = *parse_sweep_spec(spec).axis;
    EXPECT_EQ(sp.plan.extra.at("sweep_axis"), to_string(axis)) << spec;
    ASSERT_FALSE(sp.sweeps.empty()) << spec;
    std::size_t next = 0;
    for (const Sweep& s : sp.sweeps) {
      EXPECT_EQ(s.first, next);
      next += s.points();
      EXPECT_EQ(s.axis, axis) << spec;
      EXPECT_EQ(s.points(), s.readings) << spec << ": no reading is blind";
      EXPECT_LE(s.velocity_deg_s, rig.axis(axis).max_velocity_deg_s);
      EXPECT_LE(s.acceleration_deg_s2, rig.axis(axis).acceleration_deg_s2);
      EXPECT_GE(s.held.delta, rig.source.min_detector_separation_deg - 1e-9);
      std::optional<double> last;
      for (std::size_t k = 0; k < s.readings; ++k) {
        const AxisAngles at = s.angles_at((static_cast<double>(k) + 0.5) * s.reading_s);
        if (last) {
          EXPECT_LE(std::abs(at[axis] - *last), 10.0);
        }
        last = at[axis];
        const AxisAngles& a = sp.angles[s.first + k];
        EXPECT_DOUBLE_EQ(a[axis], at[axis]);
        for (Axis other : {Axis::Omega, Axis::Tau, Axis::Phi, Axis::Delta})
          if (other != axis) {
            EXPECT_DOUBLE_EQ(a[other], s.held[other]);
          }
        EXPECT_DOUBLE_EQ(a.phi, 0.0);
        const DirectionPair& d = sp.plan.points[s.first + k];
        // The domain (isogrid:10's polar angles reach 80) and 0.2 STEP beyond its edge.
        EXPECT_LE(rad_to_deg(d.theta_i), 82 + 1e-6) << spec;
        EXPECT_LE(rad_to_deg(d.theta_o), 82 + 1e-6) << spec;
        EXPECT_TRUE(check_reachable(rig, a).reachable) << spec;
      }
    }
    EXPECT_EQ(next, sp.plan.points.size());
  }
}

// "Covers the same directions as isogrid:STEP": no geometry of the domain farther from a reading
// than from isogrid:STEP's points, at worst and at the 99.9th percentile (coverage.hpp).
TEST(SweepPlan, TiltSweepsCoverTheDomainAsTheIsogridDoes) {
  const Rig rig = default_sim_rig();
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:10,axis=tau"), rig);
  const Plan grid = make_plan("isogrid:10");
  CoverageOptions co;
  co.max_theta_deg = 80;  // isogrid:10's largest polar angle
  co.samples = 40000;
  const Coverage swept = measure_coverage(sp.plan.points, rig, co);
  const Coverage gridded = measure_coverage(grid.points, rig, co);
  EXPECT_LE(swept.worst_deg, gridded.worst_deg);
  EXPECT_LE(swept.p999_deg, gridded.p999_deg);
  // And not by much: the sweeps are spaced for it.
  EXPECT_GT(swept.p999_deg, 0.9 * gridded.p999_deg);
}

TEST(SweepPlan, ArmSweepsCoverTheIsogridWithinHalfAStep) {
  const Rig rig = default_sim_rig();
  const double step = 10;
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:10,axis=delta"), rig);
  const RigPlan grid = make_rig_plan("isogrid:10", rig);
  ASSERT_FALSE(grid.plan.points.empty());
  double worst = 0;
  for (const DirectionPair& g : grid.plan.points) {
    // At the edge (theta_o = max_theta) rays nearly tangent to it are cut short: the interior.
    if (rad_to_deg(g.theta_o) > 80 - 0.5 * step + 1e-9) continue;
    const Vec3 wo = canonical_wo(g);
    double best = 1e9;
    for (const DirectionPair& p : sp.plan.points) {
      if (std::abs(p.theta_i - g.theta_i) > 1e-6) continue;
      best = std::min(best, rad_to_deg(std::acos(std::clamp(wo.dot(canonical_wo(p)), -1.0, 1.0))));
    }
    worst = std::max(worst, best);
  }
  // The rays are at most sqrt(2) STEP apart (the isogrid's own worst case: half the diagonal of
  // its cell); along a ray the readings are 0.5 degrees apart.
  EXPECT_LE(worst, step / std::sqrt(2.0) + 0.5);
  EXPECT_GT(worst, 0.25 * step);  // and not much finer than that
}

TEST(SweepPlan, EstimateHasTheRampsAndBeatsStopAndGo) {
  const Rig rig = default_sim_rig();
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:10"), rig);
  const TimeEstimate again = acquisition::estimate_sweeps(rig, sp.sweeps);
  EXPECT_DOUBLE_EQ(again.total_s(), sp.estimate.total_s());
  double sweeping = 0;
  for (const Sweep& s : sp.sweeps) {
    const double d = std::abs(s.to_deg - s.from_deg);
    // The ramps at both ends: d / v + v / a when the arm reaches full speed.
    const double v = s.velocity_deg_s, a = s.acceleration_deg_s2;
    sweeping += d >= v * v / a ? d / v + v / a : 2 * std::sqrt(d / a);
  }
  EXPECT_NEAR(sp.estimate.sweeping_s, sweeping, 1e-6);
  EXPECT_EQ(sp.estimate.samples, sp.plan.points.size());
  const RigPlan grid = make_rig_plan("isogrid:10", rig);
  EXPECT_LT(sp.estimate.total_s(), grid.estimate.total_s());
}

// Without axis= the planner builds every family and keeps the one with the shortest estimate
// among those that cover as the isogrid does.
TEST(SweepPlan, PlannerPicksTheFastestFamily) {
  const Rig rig = default_sim_rig();
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:5"), rig);
  const auto& estimates = sp.plan.extra.at("sweep_axis_estimates_s");
  ASSERT_EQ(estimates.size(), 3u);
  double fastest = 1e300;
  for (const auto& [axis, total] : estimates.items())
    fastest = std::min(fastest, total.get<double>());
  EXPECT_DOUBLE_EQ(sp.estimate.total_s(), fastest);
  EXPECT_EQ(sp.plan.extra.at("sweep_axis"), "tau");
  EXPECT_EQ(sp.sweeps.front().axis, Axis::Tau);
  EXPECT_LT(sp.estimate.total_s(), estimates.at("delta").get<double>());
  // The goal: at most a third of isogrid:5 stop-and-go (3 h 12 min 07 s on this rig).
  const double stop_and_go = make_rig_plan("isogrid:5", rig).estimate.total_s();
  EXPECT_NEAR(stop_and_go, 11527, 1);
  EXPECT_LE(sp.estimate.total_s(), stop_and_go / 3);
  EXPECT_TRUE(sp.covers);
  // The arm's lattice as designed is slower than the tilt's that covers: not checked, its
  // estimate a lower bound of what axis=delta plans (tightened until it covers).
  const auto& families = sp.plan.extra.at("sweep_coverage").at("families");
  EXPECT_FALSE(families.at("delta").at("checked").get<bool>());
  EXPECT_TRUE(families.at("tau").at("covers").get<bool>());
  EXPECT_EQ(families.at("tau").at("tightening"), 0);
  SweepOptions as_designed = parse_sweep_spec("sweep:5,axis=delta");
  as_designed.max_tightening = 0;
  const auto arm = make_sweep_plan(as_designed, rig);
  EXPECT_DOUBLE_EQ(arm.estimate.total_s(), estimates.at("delta").get<double>());
  EXPECT_FALSE(arm.plan.extra.contains("sweep_axis_estimates_s"));
}

// The promise kept where the lattice as designed misses it: with max_theta on the isogrid's
// edge the tilt's sweeps left the edge covered nearly but not quite as the isogrid's own points
// cover it (worst 11.5 against 11.3 degrees); the planner tightens them until they cover, and
// the plan records the figures measure_coverage() gives.
TEST(SweepPlan, PlannerTightensAFamilyUntilItCovers) {
  const Rig rig = default_sim_rig();
  const auto sp = make_sweep_plan(parse_sweep_spec("sweep:15,max_theta=60"), rig);
  ASSERT_TRUE(sp.covers);
  const auto& record = sp.plan.extra.at("sweep_coverage");
  EXPECT_GT(record.at("tightening").get<int>(), 0);
  EXPECT_EQ(record.at("isogrid").at("spec"), "isogrid:15,max_theta=60");
  CoverageOptions co;
  co.max_theta_deg = 60;
  const Coverage swept = measure_coverage(sp.plan.points, rig, co);
  const Coverage gridded = measure_coverage(make_plan("isogrid:15,max_theta=60").points, rig, co);
  EXPECT_LE(swept.worst_deg, gridded.worst_deg);
  EXPECT_LE(swept.p999_deg, gridded.p999_deg);
  EXPECT_NEAR(record.at("worst_deg").get<double>(), swept.worst_deg, 1e-6);
  EXPECT_NEAR(record.at("p999_deg").get<double>(), swept.p999_deg, 1e-6);
  EXPECT_NEAR(record.at("isogrid").at("worst_deg").get<double>(), gridded.worst_deg, 1e-6);
  EXPECT_DOUBLE_EQ(sp.coverage.worst_deg, swept.worst_deg);
  EXPECT_DOUBLE_EQ(sp.isogrid_coverage.p999_deg, gridded.p999_deg);
  // The lattice as designed does not cover: what the planner had to tighten.
  SweepOptions as_designed = parse_sweep_spec("sweep:15,max_theta=60,axis=tau");
  as_designed.max_tightening = 0;
  const auto loose = make_sweep_plan(as_designed, rig);
  EXPECT_FALSE(loose.covers);
  EXPECT_GT(loose.coverage.worst_deg, gridded.worst_deg);
}

// An axis= whose family cannot cover as the isogrid does within its tries is planned as
// designed, and the plan says so with the figures.
TEST(SweepPlan, AnExplicitFamilyThatCannotCoverIsReported) {
  const Rig rig = default_sim_rig();
  SweepOptions o = parse_sweep_spec("sweep:10,axis=delta");
  o.max_tightening = 0;  // no tightening: the arm's circles as designed miss the edge
  const auto sp = make_sweep_plan(o, rig);
  ASSERT_FALSE(sp.sweeps.empty());
  EXPECT_FALSE(sp.covers);
  EXPECT_EQ(sp.plan.extra.at("sweep_axis"), "delta");
  const auto& record = sp.plan.extra.at("sweep_coverage");
  EXPECT_FALSE(record.at("covers").get<bool>());
  EXPECT_FALSE(record.at("families").at("delta").at("covers").get<bool>());
  // worst 10.35 degrees against the isogrid's 7.62
  EXPECT_GT(record.at("worst_deg").get<double>(),
            record.at("isogrid").at("worst_deg").get<double>());
  EXPECT_NEAR(record.at("isogrid").at("worst_deg").get<double>(), 7.62, 0.01);
  EXPECT_NEAR(sp.coverage.worst_deg, 10.35, 0.01);
  // The record survives the plan file.
  const Plan back = plan_from_json(to_json(sp.plan), "test");
  EXPECT_FALSE(back.extra.at("sweep_coverage").at("covers").get<bool>());
  o.max_tightening = 21;
  EXPECT_THROW(make_sweep_plan(o, rig), InvalidOption);
}

TEST(SweepPlan, AdaptiveSweepsPassThroughTheAdaptiveGeometries) {
  const Rig rig = default_sim_rig();
  const auto base = make_sweep_plan(parse_sweep_spec("sweep:15"), rig);
  const auto with = make_sweep_plan(parse_sweep_spec("sweep:15,adaptive=12"), rig);
  EXPECT_EQ(with.plan.spec, "sweep:15,adaptive=12");
  ASSERT_GT(with.sweeps.size(), base.sweeps.size());
  EXPECT_EQ(acquisition::plan_sweeps(with.plan).size(), with.sweeps.size());
  for (std::size_t k = base.sweeps.size(); k < with.sweeps.size(); ++k)
    EXPECT_LE(std::abs(with.sweeps[k].to_deg - with.sweeps[k].from_deg), 4 * 15 + 1e-9);
  AdaptiveOptions ao;
  ao.budget = 12;
  ao.max_theta_deg = 80;
  Rig iso = rig;
  iso.isotropic_only = true;
  const Plan targets = make_adaptive_plan(ao, iso);
  std::size_t found = 0;
  for (const DirectionPair& t : targets.points) {
    if (!solve(iso, t).angles) continue;
    const Vec3 wo = canonical_wo(t);
    double best = 1e9;
    for (const DirectionPair& p : with.plan.points)
      if (std::abs(p.theta_i - t.theta_i) < 1e-6)
        best =
            std::min(best, rad_to_deg(std::acos(std::clamp(wo.dot(canonical_wo(p)), -1.0, 1.0))));
    // The sweep passes through the geometry: a reading within half a reading's spacing.
    EXPECT_LT(best, 0.3);
    ++found;
  }
  EXPECT_GT(found, 6u);
}

TEST(SweepPlan, PlanFileRecordsTheSweeps) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("sweep:15", rig);
  ASSERT_TRUE(acquisition::is_sweep_plan(rp.plan));
  const Plan back = plan_from_json(to_json(rp.plan), "test");
  const auto sweeps = acquisition::plan_sweeps(back);
  const auto direct = make_sweep_plan(parse_sweep_spec("sweep:15"), rig);
  ASSERT_EQ(sweeps.size(), direct.sweeps.size());
  for (std::size_t k = 0; k < sweeps.size(); ++k) {
    EXPECT_EQ(sweeps[k].first, direct.sweeps[k].first);
    EXPECT_EQ(sweeps[k].readings, direct.sweeps[k].readings);
    EXPECT_EQ(sweeps[k].blind_from, direct.sweeps[k].blind_from);
    EXPECT_DOUBLE_EQ(sweeps[k].from_deg, direct.sweeps[k].from_deg);
  }
  EXPECT_EQ(rp.plan.points.size(), direct.plan.points.size());
  EXPECT_DOUBLE_EQ(rp.estimate.total_s(), direct.estimate.total_s());
  // A plan whose sweeps do not match its points is refused.
  Plan broken = back;
  broken.points.pop_back();
  EXPECT_THROW(acquisition::plan_sweeps(broken), Error);
  EXPECT_NE(plan_kind_names().find("sweep"), std::string::npos);
}

}  // namespace
}  // namespace gonio
