// How well a plan's readings cover the isotropic domain, whatever shape its readings take (a grid
// or sweeps): each geometry is brought to a canonical form (rotated about the normal to phi_i = 0,
// phi_o folded to [0, 180]) and embedded as (wi, wo) in R^6; the coverage is the distance from
// random geometries of the domain to the nearest reading (docs/sessions.md, "Sweeps").
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gonio/acquisition/rig.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio::acquisition {

// (wi, wo) of the geometry mirrored to phi_o - phi_i in [0, 180] and rotated about the normal so
// that the azimuths' mean, weighted by sin^2 theta, is 0: the same for every geometry an
// isotropic material cannot tell apart.
std::array<double, 6> isotropic_embedding(const DirectionPair& d);
// The distance (radians, in R^6) between two embedded geometries after the best rotation of one
// about the normal and mirror image: how far apart they are for an isotropic material.
double isotropic_distance(const std::array<double, 6>& a, const std::array<double, 6>& b);

struct CoverageOptions {
  // The domain: both polar angles at most this, the detector at least the rig's source
  // separation from the light, reachable on the rig.
  double max_theta_deg = 85;
  std::size_t samples = 100000;
  std::uint64_t seed = 1;
  // Threads for the nearest-reading search (0: every core); the result is the same on any.
  int threads = 1;

  // Throws InvalidOption naming the field out of its domain (max_theta_deg in (0, 90],
  // samples at least 1).
  void validate() const;
};

// Distances (degrees: the R^6 distance of the embeddings, in radians, converted) from random
// geometries of the domain, uniform in solid angle for each direction, to the nearest reading.
struct Coverage {
  double worst_deg = 0, p999_deg = 0, p99_deg = 0, mean_deg = 0;
  std::size_t samples = 0;
  DirectionPair worst_at;  // the geometry farthest from a reading
};

Coverage measure_coverage(const std::vector<DirectionPair>& readings, const Rig& rig,
                          const CoverageOptions& options = {});

// The random geometries measure_coverage() draws for `options` (fixed by its seed): drawn once,
// they measure several plans alike.
std::vector<DirectionPair> coverage_samples(const Rig& rig, const CoverageOptions& options);
// The coverage of `readings` at the geometries `samples` (from coverage_samples()), the search
// on up to `threads` threads (0: every core).
Coverage measure_coverage(const std::vector<DirectionPair>& readings,
                          const std::vector<DirectionPair>& samples, int threads = 1);
// Whether measure_coverage(readings, samples) would be at most `worst_deg` at worst and
// `p999_deg` at the 99.9th percentile: the same answer, found faster (most searches stop at the
// first reading within p999_deg, the check at the first sample that decides it).
bool covers_within(const std::vector<DirectionPair>& readings,
                   const std::vector<DirectionPair>& samples, double worst_deg, double p999_deg,
                   int threads = 1);

}  // namespace gonio::acquisition
