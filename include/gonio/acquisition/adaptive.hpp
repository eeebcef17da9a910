// The adaptive plan adaptive:N: at most N measurements placed where a Phong fit is least certain.
// A coarse pass (the specular ridge and a spread over the hemispheres), then batches chosen from
// candidate geometries by the fit's predictive variance J Sigma J^T, updated after each pick as if
// the point had been measured (sequential D-optimal design), with part of each batch kept near
// the specular peak. docs/kinematics.md ("Adaptive plans") describes it.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string_view>
#include <vector>

#include "gonio/acquisition/rig.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/fit.hpp"

namespace gonio::acquisition {

struct AdaptiveOptions {
  std::size_t budget = 200;       // N: measurements in total
  std::size_t coarse = 0;         // size of the coarse pass; 0: 40% of N (at least 12)
  std::size_t batch = 0;          // refinement batch size; 0: 5% of N (at least 4)
  double max_theta_deg = 80;      // candidates keep both directions within this
  std::size_t candidates = 3000;  // random candidate geometries scored per batch
  double specular_share = 0.3;    // share of each batch drawn from near the specular peak
  PhongVariant variant = PhongVariant::Classic;
  std::uint64_t seed = 0;

  // Throws InvalidOption naming the field (budget > 0, max_theta_deg in (5, 90], specular_share
  // in [0, 1]); the planner calls it.
  void validate() const;
};

// "adaptive:N" with options coarse=, batch=, max_theta=, candidates=, seed=, variant=classic|
// normalized. Throws InvalidOption (field "plan_spec") for a malformed SPEC.
AdaptiveOptions parse_adaptive_spec(std::string_view spec, std::uint64_t seed = 0);

// The callback-driven planner a session runs: ask for the next batch given every sample measured
// so far; an empty batch means the budget is spent. Only geometries the rig can reach are
// proposed.
class AdaptivePlanner {
 public:
  AdaptivePlanner(Rig rig, AdaptiveOptions options);

  // The next geometries to measure. The first call (no samples needed) returns the coarse pass.
  std::vector<DirectionPair> next_batch(const SampleSet& measured);

  // Without measurements: the next `count` geometries chosen against a prior model (its
  // covariance from the Fisher information of everything proposed so far, at relative noise
  // `rel_noise`). The offline plan uses this for its static refinement.
  std::vector<DirectionPair> next_batch_for_prior(const PhongModel& prior, double rel_noise,
                                                  std::size_t count);

  std::size_t proposed() const { return proposed_; }
  std::size_t budget() const { return options_.budget; }
  const AdaptiveOptions& options() const { return options_; }
  // The fit the last batch was chosen from (none before the first refinement).
  const std::optional<fit::FitResult>& last_fit() const { return last_fit_; }

 private:
  std::vector<DirectionPair> coarse_pass() const;
  std::vector<DirectionPair> accept(std::vector<DirectionPair> batch);
  std::vector<DirectionPair> refine(const PhongModel& model,
                                    const std::vector<std::vector<double>>& covariance,
                                    const std::vector<DirectionPair>& already, double rel_noise,
                                    std::size_t count, std::uint64_t round) const;

  Rig rig_;
  AdaptiveOptions options_;
  std::size_t proposed_ = 0;
  std::size_t round_ = 0;
  std::vector<DirectionPair> history_;
  std::optional<fit::FitResult> last_fit_;
};

// Offline form for `gonio plan adaptive:N`, when nothing has been measured yet: the coarse pass
// plus a static refinement chosen the same way against prior Phong models with lobes from broad
// (ns 10) to sharp (ns 1000).
Plan make_adaptive_plan(const AdaptiveOptions& options, const Rig& rig);

// Runs the planner in a closed loop: measure(batch) returns the samples for a batch. Returns
// every sample measured.
SampleSet run_adaptive(AdaptivePlanner& planner,
                       const std::function<SampleSet(const std::vector<DirectionPair>&)>& measure);

}  // namespace gonio::acquisition
