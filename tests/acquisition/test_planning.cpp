// Plans on a rig: unreachable targets reported with reasons, recorded axis angles that
// reproduce each point, ordering against brute force on small instances, and the exact choice of
// solutions for a fixed order.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <set>
#include <tuple>

#include "gonio/acquisition/motion.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

double tour_time(const Rig& rig, const std::vector<AxisAngles>& seq) {
  return estimate_time(rig, seq).total_s();
}

std::vector<AxisAngles> random_angles(std::size_t n, std::uint64_t seed) {
  const CounterRng rng(seed, stream_id("test.angles"));
  std::vector<AxisAngles> out;
  for (std::size_t k = 0; k < n; ++k)
    out.push_back({-60 + 120 * rng.uniform(k, 0), -40 + 80 * rng.uniform(k, 1),
                   -90 + 180 * rng.uniform(k, 2), 20 + 100 * rng.uniform(k, 3)});
  return out;
}

TEST(Planning, OrderIsNearTheBruteForceOptimum) {
  const Rig rig = default_sim_rig();
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const auto pts = random_angles(8, seed);
    std::vector<std::vector<AxisAngles>> choices;
    for (const auto& p : pts) choices.push_back({p});
    std::vector<std::size_t> perm(pts.size());
    std::iota(perm.begin(), perm.end(), 0);
    double best = std::numeric_limits<double>::infinity();
    do {
      std::vector<AxisAngles> seq;
      for (std::size_t i : perm) seq.push_back(pts[i]);
      best = std::min(best, tour_time(rig, seq));
    } while (std::next_permutation(perm.begin(), perm.end()));
    const OrderResult r = order_for_time(rig, choices);
    ASSERT_EQ(r.order.size(), pts.size());
    std::set<std::size_t> seen(r.order.begin(), r.order.end());
    EXPECT_EQ(seen.size(), pts.size());
    EXPECT_LE(tour_time(rig, r.angles), best * 1.03) << "seed " << seed;
    EXPECT_GE(tour_time(rig, r.angles), best - 1e-9);
  }
}

TEST(Planning, OrderIsNearTheBruteForceOptimumWithAxesOfTheirOwnDynamics) {
  // A slow detector arm, a quick but slowly settling tilt: the move time is the slowest axis's.
  Rig rig = default_sim_rig();
  rig.axes[3].max_velocity_deg_s = 3;
  rig.axes[3].acceleration_deg_s2 = 2;
  rig.axes[1].max_velocity_deg_s = 25;
  rig.axes[1].acceleration_deg_s2 = 40;
  rig.axes[1].settle_s = 0.8;
  for (std::uint64_t seed = 21; seed <= 23; ++seed) {
    const auto pts = random_angles(8, seed);
    std::vector<std::vector<AxisAngles>> choices;
    for (const auto& p : pts) choices.push_back({p});
    std::vector<std::size_t> perm(pts.size());
    std::iota(perm.begin(), perm.end(), 0);
    double best = std::numeric_limits<double>::infinity();
    do {
      std::vector<AxisAngles> seq;
      for (std::size_t i : perm) seq.push_back(pts[i]);
      best = std::min(best, tour_time(rig, seq));
    } while (std::next_permutation(perm.begin(), perm.end()));
    const OrderResult r = order_for_time(rig, choices);
    EXPECT_LE(tour_time(rig, r.angles), best * 1.05) << "seed " << seed;
    EXPECT_GE(tour_time(rig, r.angles), best - 1e-9);
  }
}

TEST(Planning, SolutionChoiceIsExactForAFixedOrder) {
  const Rig rig = default_sim_rig();
  const auto a = random_angles(6, 11), b = random_angles(6, 12);
  std::vector<std::vector<AxisAngles>> choices;
  for (std::size_t k = 0; k < a.size(); ++k) choices.push_back({a[k], b[k]});
  std::vector<std::size_t> order(a.size());
  std::iota(order.begin(), order.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  for (unsigned mask = 0; mask < (1u << a.size()); ++mask) {
    std::vector<AxisAngles> seq;
    for (std::size_t k = 0; k < a.size(); ++k) seq.push_back((mask >> k) & 1 ? b[k] : a[k]);
    best = std::min(best, tour_time(rig, seq));
  }
  EXPECT_NEAR(tour_time(rig, best_solutions_for_order(rig, choices, order)), best, 1e-9);
}

TEST(Planning, UnreachableTargetsAreReportedNotDropped) {
  const Rig rig = default_sim_rig();
  PlanningOptions exact;
  exact.isotropic = false;  // keep the requested 4D geometries
  const RigPlan rp = make_rig_plan("isogrid:15", rig, exact);
  const Plan raw = make_plan("isogrid:15");
  EXPECT_EQ(rp.plan.points.size() + rp.unreachable.size(), raw.points.size());
  EXPECT_EQ(rp.plan.extra.at("requested").get<std::size_t>(), raw.points.size());
  ASSERT_FALSE(rp.unreachable.empty());
  // Retro-reflection (theta_i = theta_o, phi_o = phi_i) is among them, blocked by the source.
  bool retro = false;
  for (const auto& u : rp.unreachable) {
    EXPECT_FALSE(u.reason.empty());
    if (std::abs(u.target.theta_i - u.target.theta_o) < 1e-9 && u.target.theta_i > 0.1 &&
        std::abs(std::sin(u.target.phi_o - u.target.phi_i)) < 1e-9 &&
        std::cos(u.target.phi_o - u.target.phi_i) > 0) {
      retro = true;
      EXPECT_NE(u.reason.find("source"), std::string::npos) << u.reason;
    }
  }
  EXPECT_TRUE(retro);
  EXPECT_EQ(rp.plan.extra.at("unreachable").size(), rp.unreachable.size());
  const std::string text = format_unreachable(rp.unreachable, 3);
  EXPECT_NE(text.find(std::to_string(rp.unreachable.size()) + " target(s) unreachable"),
            std::string::npos);
  // Every requested point is either planned or reported.
  std::size_t matched = 0;
  for (const auto& q : raw.points)
    for (const auto& p : rp.plan.points)
      if ((p.wi() - q.wi()).norm() < 1e-12 && (p.wo() - q.wo()).norm() < 1e-12) {
        ++matched;
        break;
      }
  EXPECT_EQ(matched, rp.plan.points.size());
}

TEST(Planning, RecordedAxesReproduceThePointsAndSurviveTheFile) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("random:300,seed=4", rig);
  ASSERT_EQ(rp.angles.size(), rp.plan.points.size());
  for (std::size_t k = 0; k < rp.angles.size(); ++k) {
    EXPECT_TRUE(check_reachable(rig, rp.angles[k]).reachable);
    const DirectionPair f = forward_kinematics(rp.angles[k]);
    EXPECT_LT((f.wi() - rp.plan.points[k].wi()).norm(), 1e-9);
    EXPECT_LT((f.wo() - rp.plan.points[k].wo()).norm(), 1e-9);
  }
  // Through JSON and back: the session gets the same angles.
  const Plan back = plan_from_json(to_json(rp.plan), "plan.json");
  const auto angles = plan_axis_angles(back, rig);
  ASSERT_EQ(angles.size(), rp.angles.size());
  for (std::size_t k = 0; k < angles.size(); ++k) {
    ASSERT_TRUE(angles[k]);
    EXPECT_NEAR(angles[k]->omega, rp.angles[k].omega, 1e-6);
    EXPECT_NEAR(angles[k]->delta, rp.angles[k].delta, 1e-6);
  }
  // The estimate in the plan file matches a recomputation from the recorded angles.
  EXPECT_NEAR(rp.plan.extra.at("estimate").at("total_s").get<double>(), tour_time(rig, rp.angles),
              1e-6);
}

TEST(Planning, OptimisedOrderBeatsTheGeneratedOrder) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("isogrid:10", rig);
  PlanningOptions keep;
  keep.optimise_order = false;
  const RigPlan kept = make_rig_plan("isogrid:10", rig, keep);
  EXPECT_EQ(kept.estimate.total_s(), kept.generated_estimate.total_s());
  // The grid comes swept axis by axis, already within 30% of the nearest-neighbour bound, so the
  // gain is modest; a fifth is out of reach (the bound alone leaves less than that).
  EXPECT_LT(rp.estimate.total_s(), 0.9 * kept.estimate.total_s());
  std::vector<std::vector<AxisAngles>> choices;
  for (const auto& d : make_plan("isogrid:10").points) {
    Rig iso = rig;
    iso.isotropic_only = true;
    auto sols = reachable_solutions(iso, d);
    if (!sols.empty()) choices.push_back(std::move(sols));
  }
  const double bound = nearest_neighbour_bound(rig, choices);
  EXPECT_LT(rp.estimate.motion_s + rp.estimate.settle_s, 1.1 * bound);
  // Same samples, same reading time: only motion and settling differ.
  EXPECT_EQ(rp.estimate.samples, kept.estimate.samples);
  EXPECT_NEAR(rp.estimate.integration_s, kept.estimate.integration_s, 1e-9);
  // Deterministic.
  const RigPlan again = make_rig_plan("isogrid:10", rig);
  EXPECT_EQ(to_json(again.plan), to_json(rp.plan));
}

TEST(Planning, OrderIsNeverSlowerThanTheOrderGiven) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("isogrid:10", rig);
  // An order that is already good, given with one solution per target: the optimiser may only
  // improve on it.
  std::vector<std::vector<AxisAngles>> choices;
  for (const auto& a : rp.angles) choices.push_back({a});
  const double given = tour_time(rig, rp.angles);
  const OrderResult r = order_for_time(rig, choices);
  ASSERT_EQ(r.order.size(), choices.size());
  EXPECT_LE(tour_time(rig, r.angles), given + 1e-9);
  // Also with a tiny search budget, which cannot reach such an order from scratch.
  OrderOptions tiny;
  tiny.work_budget = 1000;
  EXPECT_LE(tour_time(rig, order_for_time(rig, choices, home_position(), tiny).angles),
            given + 1e-9);
  // Re-planning an optimised plan file never makes it slower.
  const RigPlan again = plan_on_rig(rp.plan, rig);
  EXPECT_EQ(again.plan.points.size(), rp.plan.points.size());
  EXPECT_LE(again.estimate.total_s(), rp.estimate.total_s() + 1e-6);
  // A shuffled plan is ordered about as well as the grid.
  Plan shuffled = make_plan("isogrid:10");
  const CounterRng rng(5, stream_id("test.shuffle"));
  for (std::size_t k = shuffled.points.size(); k > 1; --k)
    std::swap(
        shuffled.points[k - 1],
        shuffled.points[static_cast<std::size_t>(rng.uniform(k, 0) * static_cast<double>(k))]);
  const RigPlan from_shuffled = plan_on_rig(shuffled, rig);
  EXPECT_LT(from_shuffled.estimate.total_s(), 0.5 * from_shuffled.generated_estimate.total_s());
  EXPECT_LT(from_shuffled.estimate.total_s(), 1.1 * rp.estimate.total_s());
}

TEST(Planning, IsotropicPlansHoldPhiAndKeepTheIsotropicAngles) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("isogrid:15", rig);  // isotropic by default
  ASSERT_TRUE(rp.plan.extra.contains("isotropic"));
  const Plan raw = make_plan("isogrid:15");
  EXPECT_EQ(rp.plan.points.size() + rp.unreachable.size(), raw.points.size());
  for (std::size_t k = 0; k < rp.angles.size(); ++k) {
    EXPECT_EQ(rp.angles[k].phi, 0.0);
    // The point recorded is the geometry the angles measure.
    const DirectionPair f = forward_kinematics(rp.angles[k]);
    EXPECT_LT((f.wi() - rp.plan.points[k].wi()).norm(), 1e-12);
    EXPECT_LT((f.wo() - rp.plan.points[k].wo()).norm(), 1e-12);
  }
  // Every requested geometry appears with the same (theta_i, theta_o, |phi_o - phi_i|).
  auto key = [](const DirectionPair& d) {
    const IsotropicAngles a = isotropic_reduce(d);
    return std::make_tuple(std::lround(rad_to_deg(a.theta_i) * 1e6),
                           std::lround(rad_to_deg(a.theta_o) * 1e6),
                           std::lround(std::abs(rad_to_deg(std::acos(std::cos(a.dphi)))) * 1e6));
  };
  std::multiset<std::tuple<long, long, long>> want, got;
  for (const auto& d : raw.points) want.insert(key(d));
  for (const auto& u : rp.unreachable) want.erase(want.find(key(u.target)));
  for (const auto& d : rp.plan.points) got.insert(key(d));
  // The pole (theta = 0) has no defined azimuth difference: compare the rest.
  auto strip = [](std::multiset<std::tuple<long, long, long>>& s) {
    for (auto it = s.begin(); it != s.end();)
      it = (std::get<0>(*it) == 0 || std::get<1>(*it) == 0) ? s.erase(it) : std::next(it);
  };
  strip(want);
  strip(got);
  EXPECT_EQ(got, want);
}

TEST(Planning, OrderIsAboveTheNearestNeighbourBound) {
  const Rig rig = default_sim_rig();
  const RigPlan rp = make_rig_plan("isogrid:15", rig);
  std::vector<std::vector<AxisAngles>> choices;
  for (const auto& a : rp.angles) choices.push_back({a});
  const double bound = nearest_neighbour_bound(rig, choices);
  const double moves = rp.estimate.motion_s + rp.estimate.settle_s;
  EXPECT_GT(bound, 0);
  EXPECT_LE(bound, moves + 1e-9);
  EXPECT_LT(moves, 1.6 * bound);
}

TEST(Planning, EveryCoreKindPlansOnTheRig) {
  const Rig rig = default_sim_rig();
  for (const char* spec :
       {"random:50", "grid:30", "isogrid:20", "inplane:10", "rusinkiewicz:4,4,4"}) {
    const RigPlan rp = make_rig_plan(spec, rig);
    EXPECT_FALSE(rp.plan.points.empty()) << spec;
    EXPECT_EQ(rp.plan.spec, spec);
    EXPECT_GT(rp.estimate.total_s(), 0) << spec;
  }
}

// The merged table names every kind, core's and those made for a rig, and make_rig_plan makes a
// plan of each (or names them all for a SPEC of no kind).
TEST(Planning, EveryKindOfTheMergedTableIsPlanned) {
  EXPECT_EQ(plan_kind_names(), "random, grid, isogrid, inplane, rusinkiewicz, adaptive");
  EXPECT_EQ(plan_kind_grammars(),
            "random:N, grid:STEP, isogrid:STEP, inplane:STEP, rusinkiewicz:NH,ND,NP, adaptive:N");
  EXPECT_TRUE(plan_needs_rig("adaptive:20"));
  EXPECT_FALSE(plan_needs_rig("random:20"));
  EXPECT_FALSE(plan_needs_rig("adaptive.json"));
  const Rig rig = default_sim_rig();
  for (const char* spec :
       {"random:20", "grid:45", "isogrid:30", "inplane:30", "rusinkiewicz:3,3,3", "adaptive:20"})
    EXPECT_FALSE(make_rig_plan(spec, rig).plan.points.empty()) << spec;
  try {
    (void)make_rig_plan("spiral:4", rig);
    FAIL();
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "plan_spec");
    EXPECT_NE(std::string(e.what()).find("(known: " + plan_kind_names() + ")"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace gonio
