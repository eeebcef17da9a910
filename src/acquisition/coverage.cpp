// Coverage of the isotropic domain by a plan's readings (coverage.hpp): canonical embeddings, a
// k-d tree over the readings' invariants and the distances from random geometries of the domain.
#include "gonio/acquisition/coverage.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <complex>
#include <numeric>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/parallel.hpp"

namespace gonio::acquisition {

namespace {

// What the nearest search knows of a geometry: its polar angles' cosines and sines and the
// azimuth difference's (folded to [0, 180]), from which the isotropic distance follows without a
// turn to search for.
struct Invariants {
  double zi, ri, zo, ro, cd, sd;
};

Invariants invariants_of(const DirectionPair& d) {
  const double dphi = std::abs(std::remainder(d.phi_o - d.phi_i, 2 * M_PI));
  return {std::cos(d.theta_i), std::sin(d.theta_i), std::cos(d.theta_o),
          std::sin(d.theta_o), std::cos(dphi),      std::sin(dphi)};
}

// The squared isotropic distance: |a - R b|^2 = 4 - 2 (zi zi' + zo zo') - 2 |S| with |S|^2 =
// (ri ri')^2 + (ro ro')^2 + 2 ri ri' ro ro' cos(dphi - dphi') after the best turn and mirror
// image (the same as isotropic_distance() of the embeddings).
double distance2(const Invariants& a, const Invariants& b) {
  const double pi = a.ri * b.ri, po = a.ro * b.ro;
  const double s2 = pi * pi + po * po + 2 * pi * po * (a.cd * b.cd + a.sd * b.sd);
  return std::max(0.0, 4 - 2 * (a.zi * b.zi + a.zo * b.zo) - 2 * std::sqrt(std::max(0.0, s2)));
}

// Coordinates of a geometry that no turn about the normal nor mirror image changes, in two
// groups each of which differs between two geometries by at most their isotropic distance d
// (Euclidean norm within the group): cos and sin of both polar angles (|wi - R wi'| and
// |wo - R wo'| bound them, the best turn R's d^2 their squares' sum), and wi . wo and
// |(wi x wo)_z| divided by sqrt(2) (each change of a direction by a vector a moves them by its
// parts along two orthogonal directions of norm at most 1, so together by at most |a|). A range
// of readings farther than the best distance so far in either group holds no nearer one: the
// search is exact.
using Key = std::array<double, 6>;

Key key_of(const Invariants& v) {
  return {v.zi,
          v.ri,
          v.zo,
          v.ro,
          (v.zi * v.zo + v.ri * v.ro * v.cd) / std::sqrt(2.0),
          v.ri * v.ro * v.sd / std::sqrt(2.0)};
}

// A k-d tree over the readings' keys, split at the median of the widest coordinate.
class KdTree {
 public:
  explicit KdTree(const std::vector<DirectionPair>& readings) {
    points_.reserve(readings.size());
    keys_.reserve(readings.size());
    for (const DirectionPair& d : readings) {
      points_.push_back(invariants_of(d));
      keys_.push_back(key_of(points_.back()));
    }
    std::vector<std::size_t> order(points_.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    nodes_.resize(points_.size());
    if (!order.empty()) build(order, 0, order.size());
    // The readings in tree order: the leaves' points side by side.
    std::vector<Invariants> p;
    std::vector<Key> k;
    p.reserve(order.size());
    k.reserve(order.size());
    for (std::size_t i : order) {
      p.push_back(points_[i]);
      k.push_back(keys_[i]);
    }
    points_ = std::move(p);
    keys_ = std::move(k);
  }

  // The squared isotropic distance to the nearest reading, or `bound` when none is nearer; or
  // as soon as a reading within sqrt(stop) is found, that one's.
  double nearest2(const DirectionPair& d, double bound = INFINITY, double stop = -1) const {
    double best = bound;
    const Invariants q = invariants_of(d);
    Key off{};
    if (!points_.empty()) search(0, points_.size(), q, key_of(q), stop, off, {0.0, 0.0}, best);
    return best;
  }

 private:
  static constexpr std::size_t kLeaf = 8;
  struct Node {
    std::size_t dim = 0;
    double split = 0;
  };

  void build(std::vector<std::size_t>& order, std::size_t lo, std::size_t hi) {
    if (hi - lo <= kLeaf) return;
    Key mn, mx;
    mn.fill(INFINITY);
    mx.fill(-INFINITY);
    for (std::size_t i = lo; i < hi; ++i)
      for (std::size_t k = 0; k < 6; ++k) {
        mn[k] = std::min(mn[k], keys_[order[i]][k]);
        mx[k] = std::max(mx[k], keys_[order[i]][k]);
      }
    std::size_t dim = 0;
    for (std::size_t k = 1; k < 6; ++k)
      if (mx[k] - mn[k] > mx[dim] - mn[dim]) dim = k;
    const std::size_t mid = lo + (hi - lo) / 2;
    std::nth_element(order.begin() + static_cast<std::ptrdiff_t>(lo),
                     order.begin() + static_cast<std::ptrdiff_t>(mid),
                     order.begin() + static_cast<std::ptrdiff_t>(hi),
                     [&](std::size_t a, std::size_t b) { return keys_[a][dim] < keys_[b][dim]; });
    nodes_[mid] = {dim, keys_[order[mid]][dim]};
    build(order, lo, mid);
    build(order, mid, hi);
  }

  // `off` holds the query's distance to the current range along each coordinate it was split
  // on, `sums` their squares summed over the polar angles' coordinates and over the other two:
  // each sum is at most the squared isotropic distance to any reading of the range.
  void search(std::size_t lo, std::size_t hi, const Invariants& q, const Key& key, double stop,
              Key& off, std::array<double, 2> sums, double& best) const {
    if (best <= stop) return;
    if (hi - lo <= kLeaf) {
      for (std::size_t i = lo; i < hi; ++i) best = std::min(best, distance2(points_[i], q));
      return;
    }
    const std::size_t mid = lo + (hi - lo) / 2;
    const Node& n = nodes_[mid];
    const double d = key[n.dim] - n.split;
    const bool left_first = d < 0;
    search(left_first ? lo : mid, left_first ? mid : hi, q, key, stop, off, sums, best);
    const double old = off[n.dim];
    const std::size_t group = n.dim < 4 ? 0 : 1;
    sums[group] += d * d - old * old;
    if (std::max(sums[0], sums[1]) < best) {
      off[n.dim] = std::abs(d);
      search(left_first ? mid : lo, left_first ? hi : mid, q, key, stop, off, sums, best);
      off[n.dim] = old;
    }
  }

  std::vector<Invariants> points_;
  std::vector<Key> keys_;
  // The split of each range, at its middle's index (the middles of the ranges are distinct).
  std::vector<Node> nodes_;
};

// A uniform double in [0, 1) from a 64-bit generator (splitmix64): the same on every platform.
struct Random {
  std::uint64_t state;
  double next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
};

// A direction uniform in solid angle within max_theta of the normal.
Vec3 random_direction(Random& rng, double cos_max) {
  const double z = 1 - rng.next() * (1 - cos_max);
  const double phi = 2 * M_PI * rng.next();
  const double r = std::sqrt(std::max(0.0, 1 - z * z));
  return Vec3(r * std::cos(phi), r * std::sin(phi), z);
}

}  // namespace

std::array<double, 6> isotropic_embedding(const DirectionPair& d) {
  // Folded to phi_o - phi_i in [0, 180], then turned so that the azimuths' mean weighted by
  // sin^2 theta is 0: small changes of the azimuth difference then move the embedding by what
  // the best rotation about the normal leaves of them (near the pole a direction's azimuth
  // hardly matters).
  const double dphi = std::abs(std::remainder(d.phi_o - d.phi_i, 2 * M_PI));
  const double si = std::sin(d.theta_i), so = std::sin(d.theta_o);
  const double wi = si * si, wo = so * so;
  const double share_o = wi + wo > 0 ? wi / (wi + wo) : 0.5;
  const double ai = -dphi * (1 - share_o), ao = dphi * share_o;
  return {si * std::cos(ai), si * std::sin(ai), std::cos(d.theta_i),
          so * std::cos(ao), so * std::sin(ao), std::cos(d.theta_o)};
}

double isotropic_distance(const std::array<double, 6>& a, const std::array<double, 6>& b) {
  // |a - R b|^2 = 4 - 2 (zi zi' + zo zo') - 2 Re(S e^(-i alpha)), S the sum of the horizontal
  // parts' products as complex numbers: the best alpha leaves |S|; the mirror image conjugates b.
  const std::complex<double> ai(a[0], a[1]), ao(a[3], a[4]), bi(b[0], b[1]), bo(b[3], b[4]);
  const double s =
      std::max(std::abs(ai * std::conj(bi) + ao * std::conj(bo)), std::abs(ai * bi + ao * bo));
  return std::sqrt(std::max(0.0, 4 - 2 * (a[2] * b[2] + a[5] * b[5]) - 2 * s));
}

std::vector<DirectionPair> coverage_samples(const Rig& rig, const CoverageOptions& options) {
  options.validate();
  Random rng{options.seed};
  const double cos_max = std::cos(deg_to_rad(options.max_theta_deg));
  const double min_separation = std::cos(deg_to_rad(rig.source.min_detector_separation_deg));
  std::vector<DirectionPair> out;
  out.reserve(options.samples);
  std::size_t tries = 0;
  while (out.size() < options.samples) {
    if (++tries > 100 * options.samples + 1000)
      throw Error("coverage: the domain has almost no reachable geometries");
    const Vec3 wi = random_direction(rng, cos_max), wo = random_direction(rng, cos_max);
    if (wi.dot(wo) > min_separation) continue;  // the detector in front of the source
    const DirectionPair d = DirectionPair::from_vectors(wi, wo);
    if (!solve(rig, d).angles) continue;
    out.push_back(d);
  }
  return out;
}

void CoverageOptions::validate() const {
  if (!(max_theta_deg > 0 && max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg",
                        "must be in (0, 90] degrees, got " + std::to_string(max_theta_deg));
  if (samples == 0) throw InvalidOption("samples", "must be at least 1, got 0");
}

Coverage measure_coverage(const std::vector<DirectionPair>& readings,
                          const std::vector<DirectionPair>& samples, int threads) {
  if (readings.empty()) throw Error("coverage: the plan has no readings");
  if (samples.empty()) throw Error("coverage: no geometries to measure it at");
  const KdTree tree(readings);
  std::vector<double> distances(samples.size());
  // In blocks of samples, each distance in its own slot: the same result on any thread count.
  constexpr std::size_t kBlock = 1024;
  parallel_for((samples.size() + kBlock - 1) / kBlock, resolve_threads(threads),
               [&](std::size_t block) {
                 const std::size_t end = std::min(samples.size(), (block + 1) * kBlock);
                 for (std::size_t i = block * kBlock; i < end; ++i)
                   distances[i] = rad_to_deg(std::sqrt(tree.nearest2(samples[i])));
               });
  Coverage c;
  for (std::size_t i = 0; i < distances.size(); ++i)
    if (distances[i] > c.worst_deg) {
      c.worst_deg = distances[i];
      c.worst_at = samples[i];
    }
  std::sort(distances.begin(), distances.end());
  c.samples = distances.size();
  auto quantile = [&](double q) {
    return distances[std::min(distances.size() - 1,
                              static_cast<std::size_t>(q * static_cast<double>(distances.size())))];
  };
  c.p999_deg = quantile(0.999);
  c.p99_deg = quantile(0.99);
  c.mean_deg = std::accumulate(distances.begin(), distances.end(), 0.0) /
               static_cast<double>(distances.size());
  return c;
}

bool covers_within(const std::vector<DirectionPair>& readings,
                   const std::vector<DirectionPair>& samples, double worst_deg, double p999_deg,
                   int threads) {
  if (readings.empty()) throw Error("coverage: the plan has no readings");
  if (samples.empty()) throw Error("coverage: no geometries to measure it at");
  const KdTree tree(readings);
  // measure_coverage()'s 99.9th percentile is the distance at rank floor(0.999 n): it is at most
  // p999_deg unless `allowed` + 1 distances exceed it.
  const std::size_t n = samples.size();
  const std::size_t allowed =
      n - 1 - std::min(n - 1, static_cast<std::size_t>(0.999 * static_cast<double>(n)));
  // A search stops at the first reading clearly within p999_deg; when there is none it has
  // searched every reading a little beyond it (or beyond worst_deg, searching again) and found
  // the nearest exactly when it is within; its distance is then converted as
  // measure_coverage() does.
  const double p999_stop = std::pow(deg_to_rad(p999_deg) * (1 - 1e-6), 2);
  const double p999_bound = std::pow(deg_to_rad(p999_deg) * (1 + 1e-6), 2);
  const double worst_bound = std::pow(deg_to_rad(worst_deg) * (1 + 1e-6), 2);
  std::atomic<bool> fails{false};
  std::atomic<std::size_t> beyond{0};
  constexpr std::size_t kBlock = 1024;
  parallel_for((n + kBlock - 1) / kBlock, resolve_threads(threads), [&](std::size_t block) {
    const std::size_t end = std::min(n, (block + 1) * kBlock);
    for (std::size_t i = block * kBlock; i < end && !fails; ++i) {
      double d2 = tree.nearest2(samples[i], p999_bound, p999_stop);
      if (d2 <= p999_stop) continue;
      if (d2 >= p999_bound) d2 = tree.nearest2(samples[i], worst_bound);
      const double d = rad_to_deg(std::sqrt(d2));
      if (d2 >= worst_bound || d > worst_deg) fails = true;
      if (d > p999_deg && ++beyond > allowed) fails = true;
    }
  });
  return !fails;
}

Coverage measure_coverage(const std::vector<DirectionPair>& readings, const Rig& rig,
                          const CoverageOptions& options) {
  options.validate();
  if (readings.empty()) throw Error("coverage: the plan has no readings");
  return measure_coverage(readings, coverage_samples(rig, options), options.threads);
}

}  // namespace gonio::acquisition
