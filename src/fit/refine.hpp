// Refinement with Ceres on all samples through one cost function whose residual vector is the
// compressed form of the per-sample residuals (see docs/fitting.md).
#pragma once

#include <optional>
#include <string>

#include "gonio/core/phong.hpp"
#include "prepared.hpp"

namespace gonio::fit::detail {

struct RefineResult {
  PhongModel model;
  double cost = 0;
  int iterations = 0;
  bool converged = false;
  std::string message;
  // The cost, gradient and Gauss-Newton matrix at `model`, when the last Jacobian evaluation
  // was there (empty otherwise).
  std::optional<NormalEquations> at_solution;
};

// `seed`, when given, holds the Gauss-Newton quantities at `start` (used instead of the first
// pass over the data if the start needs no projection onto the bounds).
RefineResult refine(const PreparedData& d, const PhongModel& start, const FitOptions& opts,
                    int threads, const NormalEquations* seed = nullptr);

}  // namespace gonio::fit::detail
