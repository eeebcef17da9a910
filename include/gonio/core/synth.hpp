// Synthetic samples from an analytic model: f_r at each plan geometry, optionally with Gaussian
// noise whose standard deviation is sigma = sqrt((REL f_r)^2 + FLOOR^2) (a relative part plus an
// additive detector floor). Noise is drawn from a counter-based generator keyed by (seed, sample
// index, channel), so a given seed always gives the same file.
#pragma once

#include <cstdint>
#include <optional>
#include <span>

#include "gonio/core/brdf.hpp"
#include "gonio/core/samples.hpp"

namespace gonio {

// The default additive floor is this many 1/sr per unit of REL: with noise 0.01 the floor is
// 1e-4 1/sr, the noise of a 1 % measurement of a dark (albedo ~3 %) diffuse surface.
inline constexpr double kNoiseFloorPerRelative = 0.01;

struct SynthOptions {
  double noise = 0;             // REL; 0 means exact values and no sigma columns
  std::optional<double> floor;  // additive sigma in 1/sr; default kNoiseFloorPerRelative * REL
  std::uint64_t seed = 0;

  double floor_value() const { return floor ? *floor : kNoiseFloorPerRelative * noise; }
  // Throws InvalidOption (noise or floor) for a negative or non-finite value; synthesize calls it.
  void validate() const;
};

// One sample per direction pair (radians). Throws InvalidOption for invalid options.
SampleSet synthesize(const Brdf& brdf, std::span<const DirectionPair> points,
                     const SynthOptions& opts = {});

}  // namespace gonio
