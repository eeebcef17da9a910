// Synthetic sample generation with deterministic, index-keyed noise.
#include "gonio/core/synth.hpp"

#include <cmath>
#include <vector>

#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"

namespace gonio {

void SynthOptions::validate() const {
  if (!std::isfinite(noise) || noise < 0)
    throw InvalidOption("noise", "must be finite and >= 0, got " + std::to_string(noise));
  const double f = floor_value();
  if (!std::isfinite(f) || f < 0)
    throw InvalidOption("floor", "must be finite and >= 0, got " + std::to_string(f));
}

SampleSet synthesize(const Brdf& brdf, std::span<const DirectionPair> points,
                     const SynthOptions& opts) {
  opts.validate();
  const double rel = opts.noise, floor = opts.floor_value();
  const bool noisy = rel > 0 || floor > 0;
  const std::size_t nc = brdf.channels().size();
  SampleSet out(brdf.channels(), noisy);
  out.reserve(points.size());
  const CounterRng rng(opts.seed, stream_id("synth.noise"));
  std::vector<double> fr(nc), sigma(nc);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const DirectionPair& d = points[k];
    brdf.eval(d.wi(), d.wo(), fr);
    if (noisy) {
      for (std::size_t c = 0; c < nc; ++c) {
        sigma[c] = std::hypot(rel * fr[c], floor);
        fr[c] += sigma[c] * rng.normal(k, c);
      }
    }
    out.push_back(d, fr, noisy ? std::span<const double>(sigma) : std::span<const double>());
  }
  // Additive noise legitimately takes values around zero below zero.
  if (noisy) out.set_allow_negative(true);
  return out;
}

}  // namespace gonio
