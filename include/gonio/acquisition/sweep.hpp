// Sweep plans (docs/sessions.md, "Sweeps"): the geometries of an isogrid covered by sweeps, each
// holding three axes while one moves at constant velocity and the meter reads back to back. A
// sweep plan's points are the nominal geometries of its readings (the commanded profile at the
// middle of each reading's integration window); "sweeps" in the plan file says which points each
// sweep measures and how it moves. The time model of a sweep is the trapezoidal profile of its
// move (the ramps at its ends included); the readings take place during it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/acquisition/coverage.hpp"
#include "gonio/acquisition/estimate.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/core/plan.hpp"

namespace gonio::acquisition {

// One sweep: every axis held at `held` except `axis`, which moves from `from_deg` to `to_deg`
// (rig degrees) with a trapezoidal profile of `velocity_deg_s` and `acceleration_deg_s2`, from
// rest to rest. `readings` back-to-back readings of `reading_s` each start with the move; reading
// k measures plan point first + k.
struct Sweep {
  Axis axis = Axis::Delta;
  AxisAngles held;  // the moving axis's entry is from_deg
  double from_deg = 0, to_deg = 0;
  double velocity_deg_s = 0, acceleration_deg_s2 = 0;
  double reading_s = 0;
  std::size_t first = 0, readings = 0;
  // Readings [blind_from, blind_to) are taken while the arm passes the source and not recorded;
  // the others measure points first, first + 1, ... in turn.
  std::size_t blind_from = 0, blind_to = 0;
  std::size_t points() const { return readings - (blind_to - blind_from); }
  // The plan point reading `k` measures, or none for a blind reading.
  std::optional<std::size_t> point_of(std::size_t k) const;

  AxisAngles start() const;
  // Seconds from the start of the move to its end (axis_move_time with this sweep's profile).
  double duration_s() const;
  // The moving axis's commanded position `t` seconds after the move started.
  double position_at(double t) const;
  // The axis angles at `t` seconds into the move.
  AxisAngles angles_at(double t) const;
};

// The commanded trapezoidal profile of a move from `from` to `to` from rest to rest: the position
// `t` seconds after it started (from before 0, to after its end).
double profile_position(double from, double to, double velocity, double acceleration, double t);

// What a sweep SPEC asks for: "sweep:STEP[,axis=NAME][,adaptive=N][,max_theta=DEG]".
struct SweepOptions {
  double step_deg = 5;
  std::optional<Axis> axis;  // unset: the planner picks
  double max_theta_deg = 90;
  // N > 0: also a short sweep through each geometry of adaptive:N (where a Phong fit is least
  // certain: mostly the specular lobe).
  std::size_t adaptive = 0;
  // How many times a family's lattice that does not cover as isogrid:STEP does may be tightened
  // (its spacings shrunk by 8% each time, the arm's rays taken beyond the domain's edge) before
  // it counts as unable to.
  int max_tightening = 5;

  // Throws InvalidOption naming the field out of its domain (step_deg in (0, 90], max_theta_deg
  // in (0, 90], axis omega, tau or delta: phi only spins the sample about its normal,
  // max_tightening in [0, 20]).
  void validate() const;
};
// Throws InvalidOption (field "plan_spec") for a malformed SPEC.
SweepOptions parse_sweep_spec(std::string_view spec);

struct SweepPlan {
  Plan plan;  // points in measurement order; extra: "sweeps", "axes", "estimate", ...
  std::vector<Sweep> sweeps;
  std::vector<AxisAngles> angles;  // nominal axis angles of every point
  TimeEstimate estimate;
  // The coverage of the family's sweeps (adaptive ones aside) and of isogrid:STEP at the same
  // random geometries; `covers` when the sweeps' is no larger at worst and at the 99.9th
  // percentile (the plan records them under "sweep_coverage").
  Coverage coverage, isogrid_coverage;
  bool covers = false;
};

// The sweeps covering the geometries of isogrid:STEP on the rig (docs/sessions.md, "Sweeps":
// as measured by coverage.hpp), ordered for the shortest rig time, with their velocities within
// the stages' limits (readings every STEP degrees or finer). Each family's lattice is tightened
// until it covers as the isogrid does (at most options.max_tightening times). The moving axis is
// options.axis, or when unset that of the family (delta, tau or omega) with the shortest estimate
// among those that cover (of all when none does); the plan records it under "sweep_axis", the
// candidates' estimates under "sweep_axis_estimates_s" and the coverage of the plan, of the
// isogrid and of each family under "sweep_coverage". An options.axis that cannot cover is
// planned as designed with `covers` false.
SweepPlan make_sweep_plan(const SweepOptions& options, const Rig& rig);

// The rig time of a sequence of sweeps from `start`: the moves between them (motion, settling) and
// the sweeps themselves (with their ramps), readings included.
TimeEstimate estimate_sweeps(const Rig& rig, const std::vector<Sweep>& sweeps,
                             const AxisAngles& start = home_position());

nlohmann::json to_json(const Sweep& s);
// The sweeps a plan records under "sweeps" (empty when it has none); throws Error naming the
// plan when they do not match its points.
std::vector<Sweep> plan_sweeps(const Plan& plan);
bool is_sweep_plan(const Plan& plan);

}  // namespace gonio::acquisition
