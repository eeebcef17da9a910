// Starting values without user input: for a fixed ns the coefficients (ka, kd, ks) of each channel
// solve a 3-unknown non-negative linear least-squares problem; ns is scanned on a log grid and
// refined by golden-section search on that profile.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "gonio/core/phong.hpp"
#include "prepared.hpp"

namespace gonio::fit::detail {

// Non-negative least squares for min 1/2 x'Gx - h'x + 1/2 yy over x >= 0 (3 unknowns), exact by
// enumeration of the active sets. Returns the cost 1/2 (yy - 2 h'x + x'Gx).
double nnls3(const std::array<double, 9>& G, const std::array<double, 3>& h, double yy,
             std::array<double, 3>& x);

struct ProfilePoint {
  double cost = 0;  // summed over the channels it covers
  std::vector<double> channel_cost;
  std::vector<std::array<double, 3>> coef;  // (ka, kd, ks) per channel
  // With ns_sums (unweighted linear loss): per channel the sums of L, cos_i L, B L, L^2 and L y,
  // L = dB / dns, for the Gauss-Newton quantities at (coef, ns) (seed_normal_equations).
  std::vector<double> ns_sums;
  std::vector<double> sums;  // the sums behind the profile, kProfileSums per channel
};
inline constexpr std::size_t kProfileSums = 10, kNsSums = 5;

// The linear-loss profile at one ns (all channels), with the weights of `d` (sigma weights, or
// for log / cbrt the linearisation weights of the data).
ProfilePoint evaluate_profile(const PreparedData& d, PhongVariant variant, double ns, int threads,
                              bool ns_sums = false);

// The cost, gradient and Gauss-Newton matrix of the model (p.coef, shared ns) from the sums of a
// profile evaluated with ns_sums, without another pass over the data. The cost carries the
// rounding of 1/2 (yy - 2 h'x + x'Gx): seed_exact is false.
NormalEquations seed_normal_equations(const ProfilePoint& p, const PhongModel& m);

// Initial model from the subsample `sub`; when `full` is a different (linear-loss) data set,
// close candidate minima are compared on it with exact linear solves. `seed`, when given, receives
// the Gauss-Newton quantities at the returned model on `full` if the last profile there gives them
// (unweighted linear loss, shared ns).
PhongModel initial_model(const PreparedData& sub, const PreparedData* full, const FitOptions& opts,
                         int threads, std::optional<NormalEquations>* seed);

}  // namespace gonio::fit::detail
