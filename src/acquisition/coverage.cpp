// Coverage of the isotropic domain by a plan's readings (coverage.hpp): canonical embeddings, a
// k-d tree over the readings and the distances from random geometries of the domain.
#include "gonio/acquisition/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numeric>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

using Point = std::array<double, 6>;

// A k-d tree over points, split at the median of the widest coordinate.
class KdTree {
 public:
  explicit KdTree(std::vector<Point> points) : points_(std::move(points)) {
    order_.resize(points_.size());
    nodes_.resize(points_.size());
    std::iota(order_.begin(), order_.end(), std::size_t{0});
    if (!order_.empty()) build(0, order_.size());
  }

  double nearest2(const Point& q) const {
    double best = INFINITY;
    if (!order_.empty()) search(0, order_.size(), q, best);
    return best;
  }

 private:
  static constexpr std::size_t kLeaf = 8;
  // The tree is built on the embeddings, the distances are the isotropic ones (never larger):
  // subtrees are searched up to twice the best distance so far, which the embedding's
  // distortion stays within (tests/acquisition/test_coverage.cpp checks against brute force).
  static constexpr double kReach2 = 4.0;
  struct Node {
    std::size_t dim = 0;
    double split = 0;
  };

  void build(std::size_t lo, std::size_t hi) {
    if (hi - lo <= kLeaf) return;
    Point mn, mx;
    mn.fill(INFINITY);
    mx.fill(-INFINITY);
    for (std::size_t i = lo; i < hi; ++i)
      for (std::size_t k = 0; k < 6; ++k) {
        mn[k] = std::min(mn[k], points_[order_[i]][k]);
        mx[k] = std::max(mx[k], points_[order_[i]][k]);
      }
    std::size_t dim = 0;
    for (std::size_t k = 1; k < 6; ++k)
      if (mx[k] - mn[k] > mx[dim] - mn[dim]) dim = k;
    const std::size_t mid = lo + (hi - lo) / 2;
    std::nth_element(
        order_.begin() + static_cast<std::ptrdiff_t>(lo),
        order_.begin() + static_cast<std::ptrdiff_t>(mid),
        order_.begin() + static_cast<std::ptrdiff_t>(hi),
        [&](std::size_t a, std::size_t b) { return points_[a][dim] < points_[b][dim]; });
    nodes_[mid] = {dim, points_[order_[mid]][dim]};
    build(lo, mid);
    build(mid, hi);
  }

  void search(std::size_t lo, std::size_t hi, const Point& q, double& best) const {
    if (hi - lo <= kLeaf) {
      for (std::size_t i = lo; i < hi; ++i) {
        const double d = isotropic_distance(points_[order_[i]], q);
        best = std::min(best, d * d);
      }
      return;
    }
    const std::size_t mid = lo + (hi - lo) / 2;
    const Node& n = nodes_[mid];
    const double d = q[n.dim] - n.split;
    if (d < 0) {
      search(lo, mid, q, best);
      if (d * d < kReach2 * best) search(mid, hi, q, best);
    } else {
      search(mid, hi, q, best);
      if (d * d < kReach2 * best) search(lo, mid, q, best);
    }
  }

  std::vector<Point> points_;
  std::vector<std::size_t> order_;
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

Coverage measure_coverage(const std::vector<DirectionPair>& readings, const Rig& rig,
                          const CoverageOptions& options) {
  if (!(options.max_theta_deg > 0 && options.max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg",
                        "must be in (0, 90] degrees, got " + std::to_string(options.max_theta_deg));
  if (options.samples == 0) throw InvalidOption("samples", "must be at least 1, got 0");
  if (readings.empty()) throw Error("coverage: the plan has no readings");
  std::vector<Point> points;
  points.reserve(readings.size());
  for (const DirectionPair& d : readings) points.push_back(isotropic_embedding(d));
  const KdTree tree(std::move(points));
  Random rng{options.seed};
  const double cos_max = std::cos(deg_to_rad(options.max_theta_deg));
  const double min_separation = std::cos(deg_to_rad(rig.source.min_detector_separation_deg));
  std::vector<double> distances;
  distances.reserve(options.samples);
  Coverage c;
  std::size_t tries = 0;
  while (distances.size() < options.samples) {
    if (++tries > 100 * options.samples + 1000)
      throw Error("coverage: the domain has almost no reachable geometries");
    const Vec3 wi = random_direction(rng, cos_max), wo = random_direction(rng, cos_max);
    if (wi.dot(wo) > min_separation) continue;  // the detector in front of the source
    const DirectionPair d = DirectionPair::from_vectors(wi, wo);
    if (!solve(rig, d).angles) continue;
    distances.push_back(rad_to_deg(std::sqrt(tree.nearest2(isotropic_embedding(d)))));
    if (distances.back() > c.worst_deg) {
      c.worst_deg = distances.back();
      c.worst_at = d;
    }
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

}  // namespace gonio::acquisition
