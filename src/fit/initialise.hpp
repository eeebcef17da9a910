// Starting values without user input: for a fixed ns the coefficients (ka, kd, ks) of each channel
// solve a 3-unknown non-negative linear least-squares problem; ns is scanned on a log grid and
// refined by golden-section search on that profile.
#pragma once

#include <array>
#include <vector>

#include "gonio/core/phong.hpp"
#include "prepared.hpp"

namespace gonio::fit_detail {

// Non-negative least squares for min 1/2 x'Gx - h'x + 1/2 yy over x >= 0 (3 unknowns), exact by
// enumeration of the active sets. Returns the cost 1/2 (yy - 2 h'x + x'Gx).
double nnls3(const std::array<double, 9>& G, const std::array<double, 3>& h, double yy,
             std::array<double, 3>& x);

struct ProfilePoint {
  double cost = 0;  // summed over the channels it covers
  std::vector<double> channel_cost;
  std::vector<std::array<double, 3>> coef;  // (ka, kd, ks) per channel
};

// The linear-loss profile at one ns (all channels), with the weights of `d` (sigma weights, or
// for log / cbrt the linearisation weights of the data).
ProfilePoint evaluate_profile(const PreparedData& d, PhongVariant variant, double ns, int threads);

// Initial model from the subsample `sub`; when `full` is a different (linear-loss) data set,
// close candidate minima are compared on it with exact linear solves.
PhongModel initial_model(const PreparedData& sub, const PreparedData* full, const FitOptions& opts,
                         int threads);

}  // namespace gonio::fit_detail
