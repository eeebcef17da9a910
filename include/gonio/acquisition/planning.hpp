// Scan plans on a rig: the table of plan kinds made for a rig (adaptive:N), merged with core's
// geometric kinds for the command line's lists; every plan SPEC goes through make_rig_plan, which
// solves the kinematics of each target, reports the unreachable ones, orders the rest for the
// shortest rig time and records the estimate.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/acquisition/estimate.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/motion.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/core/plan.hpp"

namespace gonio::acquisition {

struct UnreachableTarget {
  std::size_t index = 0;  // position in the plan as generated
  DirectionPair target;
  std::string reason;
};

struct PlanningOptions {
  std::uint64_t seed = 0;
  bool optimise_order = true;  // false keeps the order the plan was generated in
  // Treat geometries that differ by a rotation about the sample normal as equal (an isotropic
  // material): phi is held at 0 and each point is recorded as the geometry actually measured,
  // with the same theta_i, theta_o and phi_o - phi_i. Unset: on for isogrid plans.
  std::optional<bool> isotropic;
  OrderOptions order;
};

struct RigPlan {
  // Reachable targets in measurement order. plan.extra records: "rig", "requested",
  // "unreachable" (each with its point and reason), "order", "estimate" and "axes" (the axis
  // angles chosen for each point, in order).
  Plan plan;
  std::vector<AxisAngles> angles;  // one per plan point
  std::vector<UnreachableTarget> unreachable;
  TimeEstimate estimate;            // in measurement order
  TimeEstimate generated_estimate;  // in the order generated, first solution per target
};

// The reachable axis solutions of a geometry: solve()'s choice first, then the equivalent ones
// (other delta sign, other Euler branch, +/-360 degree turns within the limits). Empty when the
// rig cannot reach it.
std::vector<AxisAngles> reachable_solutions(const Rig& rig, const DirectionPair& d,
                                            std::size_t max_choices = 8);

// Solves, reports unreachable targets, orders and estimates a plan that has already been made.
RigPlan plan_on_rig(const Plan& plan, const Rig& rig, const PlanningOptions& options = {});

// A kind of plan SPEC made for a rig (core's plan kinds cannot know rigs). How to add one: its
// factory and a line in kRigPlanKinds (src/acquisition/planning.cpp); make_rig_plan and the
// lists below follow.
struct RigPlanKind {
  std::string_view name;
  std::string_view grammar;
  std::string_view description;
  Plan (*make)(std::string_view spec, const Rig& rig, std::uint64_t seed);
};
std::span<const RigPlanKind> rig_plan_kinds();

// Every kind of plan SPEC: core's geometric kinds (plan_kinds()), then those made for a rig.
struct PlanKindInfo {
  std::string_view name, grammar, description;
  bool needs_rig = false;
};
std::vector<PlanKindInfo> all_plan_kinds();
// "random, grid, isogrid, inplane, rusinkiewicz, adaptive".
std::string plan_kind_names();
// The grammars, "random:N, grid:STEP, ..., adaptive:N".
std::string plan_kind_grammars();
// One line per kind, "  random:N  description", for help texts.
std::string plan_kinds_help();
// Whether a SPEC is of a kind made for a rig (make_rig_plan must make it; load_plan cannot).
bool plan_needs_rig(std::string_view path_or_spec);

// The single entry point for `gonio plan`: a SPEC of any kind of all_plan_kinds() or a plan
// file. Throws InvalidOption (field "plan_spec") for a SPEC of no kind.
RigPlan make_rig_plan(std::string_view path_or_spec, const Rig& rig,
                      const PlanningOptions& options = {});

// The plan of a SPEC or plan file without planning it on the rig (`gonio synth`): a kind made for
// a rig through make_rig_plan, any other through load_plan; a SPEC of no kind is refused naming
// every kind.
Plan load_plan_for_rig(std::string_view path_or_spec, const Rig& rig,
                       const PlanningOptions& options = {});

// The axis angles to drive for each point of a plan: those recorded by make_rig_plan when
// present (and matching the points and the rig's limits), else solve() per point. Points the rig
// cannot reach give std::nullopt.
std::vector<std::optional<AxisAngles>> plan_axis_angles(const Plan& plan, const Rig& rig);

// A few lines for stderr: how many targets are unreachable and why, with examples.
std::string format_unreachable(const std::vector<UnreachableTarget>& unreachable,
                               std::size_t max_examples = 10);

}  // namespace gonio::acquisition
