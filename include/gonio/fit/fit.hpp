// Fitting the Phong model (classic or normalized) to BRDF samples with Ceres: losses, bounds, an
// initialisation that needs no starting values, uncertainties and goodness of fit.
// docs/fitting.md describes the method; docs/conventions.md the model and the loss definitions.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/material.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::fit {

// A robust loss applied to the squared residual s = r^2 (Ceres's definitions):
//   huber:  rho(s) = s for s <= a^2, else 2 a sqrt(s) - a^2
//   cauchy: rho(s) = a^2 log(1 + s / a^2)
struct RobustLoss {
  enum class Kind { Huber, Cauchy };
  Kind kind = Kind::Huber;
  double scale = 1.0;  // a > 0, in residual units
};

// "huber:S" or "cauchy:S"; throws InvalidOption (field "robust") otherwise.
RobustLoss parse_robust_loss(std::string_view text);
std::string to_string(const RobustLoss& loss);

// The losses the fitter minimises (conventions.md "Losses"), in the residual r of each sample.
enum class FitLossKind { Linear, Log, Cbrt };
struct FitLoss {
  std::string_view name;  // FitOptions::loss, the fit block's "loss", `gonio fit --loss`
  FitLossKind kind;       // what the passes dispatch on (src/fit/prepared.hpp, passes.cpp)
  std::string_view description;
};
// Every loss, in the order the command line lists them. How to add one: a FitLossKind, its
// residual and Jacobian in src/fit/passes.cpp (accumulate), its target and noise propagation in
// src/fit/prepared.cpp (prepare) and its weights in src/fit/initialise.cpp (lin_weight2), then a
// line in kFitLosses (src/fit/prepared.cpp); FitOptions::validate, the fit block and `gonio fit
// --loss` (its check and help) follow from the table.
std::span<const FitLoss> fit_losses();
// The loss named `name`, or nullptr.
const FitLoss* find_fit_loss(std::string_view name);
// "linear, log, cbrt".
std::string fit_loss_names();

struct FitOptions {
  PhongVariant variant = PhongVariant::Classic;
  std::string loss = "linear";  // "linear" (sigma-weighted when the data has sigma), "log", "cbrt"
  std::optional<RobustLoss> robust;
  double max_theta_deg = 90;  // samples with theta_i or theta_o above this are not used
  bool shared_ns = true;      // one ns for all channels, else one per channel
  double ns_min = 1, ns_max = 1e5;
  int threads = 0;  // 0: all cores
  // Optional starting point (skips the ns scan); must match the data's channel count.
  std::optional<PhongModel> initial;
  int max_iterations = 200;
  bool print_warnings = true;  // also write each warning to stderr

  // Throws InvalidOption naming the field out of its domain (max_theta_deg in (0, 90], 0 <
  // ns_min <= ns_max finite, a known loss, a positive finite robust scale). fit_phong,
  // fit_phong_batch, initial_phong and phong_cost call it first.
  void validate() const;
};

// Goodness of fit of one channel (or of all channels together), over the samples used.
struct ChannelGoodness {
  double rmse_y = 0;      // RMSE of y = pi f_r cos(theta_i)
  double rmse_fr = 0;     // RMSE of f_r in 1/sr (samples with cos(theta_i) > 0)
  double median_rel = 0;  // median of |y_model - y| / |y| over samples with y != 0
  double p95_rel = 0;     // 95th percentile of the same
  std::size_t samples = 0;
};

struct FitResult {
  PhongModel model;
  std::vector<Channel> channels;
  // Flat parameter order [ka..., kd..., ks..., ns...] as PhongModel::to_vector().
  std::vector<std::string> parameter_names;
  std::vector<double> stddev;  // infinity where the data does not determine a parameter
  std::vector<std::vector<double>> correlation;
  FitInfo info;  // cost, rmse_y, samples, iterations, converged, seconds, warnings
  std::vector<ChannelGoodness> goodness;  // one per channel
  ChannelGoodness overall;

  // stddev of ka/kd/ks of channel c and of the ns used by channel c.
  double stddev_ka(std::size_t c) const { return stddev[c]; }
  double stddev_kd(std::size_t c) const { return stddev[model.channels() + c]; }
  double stddev_ks(std::size_t c) const { return stddev[2 * model.channels() + c]; }
  double stddev_ns(std::size_t c) const {
    return stddev[3 * model.channels() + (model.shared_ns() ? 0 : c)];
  }
};

// Fits the model. Throws Error for an empty selection, invalid options or data the loss cannot
// take (NaN, y <= -1 for log); degenerate but usable data gives a fit with warnings.
FitResult fit_phong(const SampleSet& data, const FitOptions& opts);

// The starting point fit_phong refines when opts.initial is not given: the ns scan with exact
// non-negative linear solves on a stratified subsample (see docs/fitting.md).
PhongModel initial_phong(const SampleSet& data, const FitOptions& opts);

// Fits `count` data sets in parallel (each fit single-threaded, one per core). load(i) provides
// data set i and may throw; done(i, result, error) is called once per set, from worker threads
// (error is empty on success). Results are identical to calling fit_phong one by one.
void fit_phong_batch(std::size_t count, const std::function<SampleSet(std::size_t)>& load,
                     const FitOptions& opts,
                     const std::function<void(std::size_t, FitResult*, const std::string&)>& done,
                     int threads = 0);

// The cost (conventions.md, through the robust loss if any) of a model on data, as fit_phong
// computes it; for checks and comparisons.
double phong_cost(const SampleSet& data, const PhongModel& model, const FitOptions& opts);

// FIT.json (conventions.md): params, stddev, the fit block; correlation, goodness and the
// options used go into the fit block's extra keys.
MaterialDoc to_material(const FitResult& result);

// A readable table of the parameters, uncertainties and goodness.
std::string format_fit_table(const FitResult& result);

}  // namespace gonio::fit
