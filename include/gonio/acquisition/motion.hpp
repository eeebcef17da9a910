// Measurement order on a rig: a short-time tour through the targets given that the axes move
// concurrently (docs/kinematics.md, "Ordering"). Deterministic: the work budget counts steps,
// not wall-clock time.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "gonio/acquisition/estimate.hpp"
#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/rig.hpp"

namespace gonio::acquisition {

struct OrderOptions {
  // Neighbours per target considered by the local search.
  int neighbours = 8;
  // Upper bound on elementary steps (cost evaluations and array moves) of the local search;
  // 0 picks one from the number of targets.
  std::size_t work_budget = 0;

  // Throws InvalidOption naming the field out of its domain (neighbours in [1, 32]).
  // order_for_time calls it.
  void validate() const;
};

struct OrderResult {
  std::vector<std::size_t> order;  // indices into the targets, in measurement order
  std::vector<AxisAngles> angles;  // the chosen solution of each ordered target
  std::string method;              // what was done, for the plan file
};

// `choices[k]` holds the reachable axis solutions of target k (at least one each); the tour
// starts at `start`, visits every target once and picks one solution per target. The local
// search runs from a nearest-neighbour tour and from the order given (target 0, 1, ...); the
// result is never slower than visiting the targets in the order given with the best solution
// per target.
OrderResult order_for_time(const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
                           const AxisAngles& start = home_position(),
                           const OrderOptions& options = {});

// For a fixed visiting order, the solution per target that minimises the total move time
// (exact dynamic programme over the choices).
std::vector<AxisAngles> best_solutions_for_order(
    const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
    const std::vector<std::size_t>& order, const AxisAngles& start = home_position());

// A lower bound on the move time (motion and settling) of any order: every target is entered
// once, at best from its nearest other target (or the start). Exact as a bound when all axes
// share their velocity, acceleration and settling (neighbours are then found exactly); an
// estimate otherwise.
double nearest_neighbour_bound(const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
                               const AxisAngles& start = home_position());

}  // namespace gonio::acquisition
