// Synthetic sample sets for the fitter tests: random and grid plans, Phong and non-Phong truths,
// deterministic noise.
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include "gonio/core/phong.hpp"
#include "gonio/core/random.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::test {

#ifdef GONIO_FIT_TESTS_SMALL
inline constexpr double kSizeScale = 0.25;
#else
inline constexpr double kSizeScale = 1.0;
#endif

inline std::size_t scaled(std::size_t n) {
  return std::max<std::size_t>(16, static_cast<std::size_t>(static_cast<double>(n) * kSizeScale));
}

// Directions uniform over the hemisphere (in solid angle), deterministic in seed.
inline std::vector<DirectionPair> random_plan(std::size_t n, std::uint64_t seed) {
  const CounterRng rng(seed, stream_id("test.plan"));
  std::vector<DirectionPair> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = {std::acos(rng.uniform(k, 0)), 2 * kPi * rng.uniform(k, 1),
              std::acos(rng.uniform(k, 2)), 2 * kPi * rng.uniform(k, 3)};
  }
  return out;
}

// A regular grid in (theta_i, theta_o, phi_o) with phi_i = 0, step in degrees, plus the exact
// mirror configurations so the peak is sampled.
inline std::vector<DirectionPair> grid_plan(double step_deg, double max_deg = 85) {
  std::vector<DirectionPair> out;
  for (double ti = 0; ti <= max_deg + 1e-9; ti += step_deg)
    for (double to = 0; to <= max_deg + 1e-9; to += step_deg)
      for (double po = 0; po < 360 - 1e-9; po += step_deg)
        out.push_back({deg_to_rad(ti), 0, deg_to_rad(to), deg_to_rad(po)});
  return out;
}

// Samples of y(geometry) -> f_r per channel, with relative Gaussian noise `rel` (sigma stored
// when with_sigma) and additive noise `abs_noise` in y units.
inline SampleSet make_samples(
    const std::vector<DirectionPair>& plan, std::size_t channels,
    const std::function<double(std::size_t, const PhongGeometry&, const DirectionPair&)>& y_of,
    double rel, std::uint64_t seed, bool with_sigma, double abs_noise = 0) {
  std::vector<Channel> ch;
  const char* names[] = {"R", "G", "B", "C3", "C4"};
  for (std::size_t c = 0; c < channels; ++c) ch.push_back({names[c % 5], std::nullopt});
  SampleSet s(ch, with_sigma);
  s.set_allow_negative(true);
  s.reserve(plan.size());
  const CounterRng rng(seed, stream_id("test.noise"));
  std::vector<double> v(channels), sg(channels);
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const DirectionPair& d = plan[k];
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    const double ci = std::cos(d.theta_i);
    for (std::size_t c = 0; c < channels; ++c) {
      const double y = y_of(c, g, d);
      const double sy = rel * std::abs(y) + abs_noise;
      const double yn = y + sy * rng.normal(k, c);
      const double denom = kPi * std::max(ci, 1e-12);
      v[c] = yn / denom;
      sg[c] = std::max(sy / denom, 1e-300);
    }
    s.push_back(d, v, with_sigma ? std::span<const double>(sg) : std::span<const double>());
  }
  return s;
}

inline SampleSet phong_samples(const std::vector<DirectionPair>& plan, const PhongModel& m,
                               double rel, std::uint64_t seed, bool with_sigma,
                               double abs_noise = 0) {
  return make_samples(
      plan, m.channels(),
      [&](std::size_t c, const PhongGeometry& g, const DirectionPair&) { return m.eval_y(c, g); },
      rel, seed, with_sigma, abs_noise);
}

inline PhongModel phong(PhongVariant v, std::vector<double> ka, std::vector<double> kd,
                        std::vector<double> ks, std::vector<double> ns) {
  PhongModel m(v, kd.size(), ns.size() == 1);
  m.ka = std::move(ka);
  m.kd = std::move(kd);
  m.ks = std::move(ks);
  m.ns = std::move(ns);
  return m;
}

}  // namespace gonio::test
