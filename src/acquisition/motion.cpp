// Measurement ordering: nearest-neighbour construction over a k-d tree, then 2-opt and Or-opt
// local search on neighbour lists, with the per-target axis solution chosen by dynamic
// programming. The cost of an edge is the rig's move time (trapezoidal profiles, concurrent axes,
// settling).
#include "gonio/acquisition/motion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

constexpr int kDims = kAxisCount;
using Point = std::array<double, kDims>;

double edge_cost(const Rig& rig, const AxisAngles& a, const AxisAngles& b) {
  return move_time(rig, a, b).total();
}

// Coordinates in seconds of cruise per axis: Chebyshev distance in them orders neighbours the
// way the concurrent move time does (exactly so when all axes share their dynamics).
Point scaled(const Rig& rig, const AxisAngles& a) {
  Point p;
  for (int i = 0; i < kDims; ++i) p[i] = a[static_cast<Axis>(i)] / rig.axes[i].max_velocity_deg_s;
  return p;
}

double chebyshev(const Point& a, const Point& b) {
  double d = 0;
  for (int i = 0; i < kDims; ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

// A static k-d tree over the points with removable points (nearest remaining point queries).
class KdTree {
 public:
  explicit KdTree(const std::vector<Point>& pts)
      : pts_(pts), perm_(pts.size()), leaf_of_(pts.size()) {
    std::iota(perm_.begin(), perm_.end(), 0);
    alive_.assign(pts.size(), 1);
    if (!pts.empty()) build(0, pts.size(), -1);
  }

  void remove(std::size_t i) {
    if (!alive_[i]) return;
    alive_[i] = 0;
    for (int n = leaf_of_[i]; n >= 0; n = nodes_[n].parent) --nodes_[n].count;
  }

  // Nearest remaining point to q (excluding none); returns size() when none remain.
  std::size_t nearest(const Point& q) const {
    std::size_t best = pts_.size();
    double best_d = std::numeric_limits<double>::infinity();
    if (!nodes_.empty()) nearest_rec(0, q, best, best_d);
    return best;
  }

  // The k nearest points to point `self` (all points, removal ignored), nearest first.
  std::vector<std::size_t> knn(std::size_t self, int k) const {
    std::vector<std::pair<double, std::size_t>> heap;  // max-heap of the best so far
    if (!nodes_.empty()) knn_rec(0, pts_[self], self, static_cast<std::size_t>(k), heap);
    std::sort_heap(heap.begin(), heap.end());
    std::vector<std::size_t> out;
    out.reserve(heap.size());
    for (const auto& e : heap) out.push_back(e.second);
    return out;
  }

 private:
  struct Node {
    Point lo, hi;
    int left = -1, right = -1, parent = -1;
    std::size_t begin = 0, end = 0;  // leaf range in perm_
    std::size_t count = 0;           // remaining points below
  };
  static constexpr std::size_t kLeaf = 8;

  int build(std::size_t begin, std::size_t end, int parent) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back({});
    Node n;
    n.parent = parent;
    n.begin = begin;
    n.end = end;
    n.count = end - begin;
    n.lo.fill(std::numeric_limits<double>::infinity());
    n.hi.fill(-std::numeric_limits<double>::infinity());
    for (std::size_t k = begin; k < end; ++k)
      for (int d = 0; d < kDims; ++d) {
        n.lo[d] = std::min(n.lo[d], pts_[perm_[k]][d]);
        n.hi[d] = std::max(n.hi[d], pts_[perm_[k]][d]);
      }
    if (end - begin <= kLeaf) {
      for (std::size_t k = begin; k < end; ++k) leaf_of_[perm_[k]] = id;
      nodes_[id] = n;
      return id;
    }
    int axis = 0;
    for (int d = 1; d < kDims; ++d)
      if (n.hi[d] - n.lo[d] > n.hi[axis] - n.lo[axis]) axis = d;
    const std::size_t mid = begin + (end - begin) / 2;
    std::nth_element(perm_.begin() + static_cast<std::ptrdiff_t>(begin),
                     perm_.begin() + static_cast<std::ptrdiff_t>(mid),
                     perm_.begin() + static_cast<std::ptrdiff_t>(end),
                     [&](std::size_t a, std::size_t b) {
                       if (pts_[a][axis] != pts_[b][axis]) return pts_[a][axis] < pts_[b][axis];
                       return a < b;
                     });
    nodes_[id] = n;
    const int l = build(begin, mid, id);
    const int r = build(mid, end, id);
    nodes_[id].left = l;
    nodes_[id].right = r;
    return id;
  }

  static double box_distance(const Node& n, const Point& q) {
    double d = 0;
    for (int i = 0; i < kDims; ++i) {
      const double e = q[i] < n.lo[i] ? n.lo[i] - q[i] : (q[i] > n.hi[i] ? q[i] - n.hi[i] : 0.0);
      d = std::max(d, e);
    }
    return d;
  }

  void nearest_rec(int id, const Point& q, std::size_t& best, double& best_d) const {
    const Node& n = nodes_[id];
    if (n.count == 0 || box_distance(n, q) >= best_d) return;
    if (n.left < 0) {
      for (std::size_t k = n.begin; k < n.end; ++k) {
        const std::size_t i = perm_[k];
        if (!alive_[i]) continue;
        const double d = chebyshev(pts_[i], q);
        if (d < best_d || (d == best_d && i < best)) {
          best_d = d;
          best = i;
        }
      }
      return;
    }
    const double dl = box_distance(nodes_[n.left], q), dr = box_distance(nodes_[n.right], q);
    if (dl <= dr) {
      nearest_rec(n.left, q, best, best_d);
      nearest_rec(n.right, q, best, best_d);
    } else {
      nearest_rec(n.right, q, best, best_d);
      nearest_rec(n.left, q, best, best_d);
    }
  }

  void knn_rec(int id, const Point& q, std::size_t self, std::size_t k,
               std::vector<std::pair<double, std::size_t>>& heap) const {
    const Node& n = nodes_[id];
    if (heap.size() == k && box_distance(n, q) > heap.front().first) return;
    if (n.left < 0) {
      for (std::size_t j = n.begin; j < n.end; ++j) {
        const std::size_t i = perm_[j];
        if (i == self) continue;
        const std::pair<double, std::size_t> e{chebyshev(pts_[i], q), i};
        if (heap.size() < k) {
          heap.push_back(e);
          std::push_heap(heap.begin(), heap.end());
        } else if (e < heap.front()) {
          std::pop_heap(heap.begin(), heap.end());
          heap.back() = e;
          std::push_heap(heap.begin(), heap.end());
        }
      }
      return;
    }
    const double dl = box_distance(nodes_[n.left], q), dr = box_distance(nodes_[n.right], q);
    if (dl <= dr) {
      knn_rec(n.left, q, self, k, heap);
      knn_rec(n.right, q, self, k, heap);
    } else {
      knn_rec(n.right, q, self, k, heap);
      knn_rec(n.left, q, self, k, heap);
    }
  }

  const std::vector<Point>& pts_;
  std::vector<std::size_t> perm_;
  std::vector<int> leaf_of_;
  std::vector<char> alive_;
  std::vector<Node> nodes_;
};

// Local search on an open path whose first node (the start position) is fixed.
class PathSearch {
 public:
  PathSearch(const Rig& rig, std::vector<AxisAngles> nodes, std::vector<std::size_t> path,
             const std::vector<std::vector<std::size_t>>& neighbours, std::size_t budget)
      : rig_(rig),
        nodes_(std::move(nodes)),
        path_(std::move(path)),
        nb_(neighbours),
        budget_(budget),
        pos_(path_.size()) {
    for (std::size_t k = 0; k < path_.size(); ++k) pos_[path_[k]] = k;
  }

  // Runs 2-opt and Or-opt passes until no move improves or the budget is spent.
  void run() {
    bool improved = true;
    while (improved && work_ < budget_) {
      improved = false;
      if (two_opt_pass()) improved = true;
      if (or_opt_pass()) improved = true;
    }
  }

  const std::vector<std::size_t>& path() const { return path_; }
  void set_nodes(std::vector<AxisAngles> nodes) { nodes_ = std::move(nodes); }

 private:
  static constexpr double kEps = 1e-9;

  double d(std::size_t a, std::size_t b) {
    ++work_;
    return edge_cost(rig_, nodes_[a], nodes_[b]);
  }
  std::size_t last() const { return path_.size() - 1; }

  void reverse(std::size_t i, std::size_t j) {  // path_[i..j] inclusive
    work_ += j - i + 1;
    std::reverse(path_.begin() + static_cast<std::ptrdiff_t>(i),
                 path_.begin() + static_cast<std::ptrdiff_t>(j) + 1);
    for (std::size_t k = i; k <= j; ++k) pos_[path_[k]] = k;
  }

  bool two_opt_pass() {
    bool any = false;
    for (std::size_t i = 0; i + 1 < path_.size() && work_ < budget_; ++i) {
      const std::size_t a = path_[i], b = path_[i + 1];
      const double ab = d(a, b);
      // Reconnect a to a neighbour c further on: reverse b..c.
      for (std::size_t c : nb_[a]) {
        const std::size_t j = pos_[c];
        if (j <= i + 1) continue;
        double delta = d(a, c) - ab;
        if (j < last()) {
          const std::size_t e = path_[j + 1];
          delta += d(b, e) - d(c, e);
        }
        if (delta < -kEps) {
          reverse(i + 1, j);
          any = true;
          break;
        }
      }
      if (path_[i + 1] != b) continue;
      // Reconnect b to a neighbour c earlier on: reverse c..a (c is not the fixed start).
      for (std::size_t c : nb_[b]) {
        const std::size_t j = pos_[c];
        if (j == 0 || j >= i) continue;
        const std::size_t p = path_[j - 1];
        const double delta = d(p, a) + d(c, b) - d(p, c) - ab;
        if (delta < -kEps) {
          reverse(j, i);
          any = true;
          break;
        }
      }
    }
    return any;
  }

  // Moves path_[i..i+len-1] so that it sits right after position `after` (reversed if asked).
  void move_segment(std::size_t i, std::size_t len, std::size_t after, bool reversed) {
    std::vector<std::size_t> seg(path_.begin() + static_cast<std::ptrdiff_t>(i),
                                 path_.begin() + static_cast<std::ptrdiff_t>(i + len));
    if (reversed) std::reverse(seg.begin(), seg.end());
    std::size_t lo, hi;
    if (after > i) {  // shift the elements between left
      for (std::size_t k = i; k + len <= after; ++k) path_[k] = path_[k + len];
      const std::size_t dst = after + 1 - len;
      for (std::size_t k = 0; k < len; ++k) path_[dst + k] = seg[k];
      lo = i;
      hi = after;
    } else {  // after < i - 1: shift right
      for (std::size_t k = i + len - 1; k >= after + 1 + len; --k) path_[k] = path_[k - len];
      for (std::size_t k = 0; k < len; ++k) path_[after + 1 + k] = seg[k];
      lo = after + 1;
      hi = i + len - 1;
    }
    work_ += hi - lo + 1;
    for (std::size_t k = lo; k <= hi; ++k) pos_[path_[k]] = k;
  }

  bool or_opt_pass() {
    bool any = false;
    for (std::size_t len = 1; len <= 3; ++len) {
      for (std::size_t i = 1; i + len - 1 <= last() && work_ < budget_; ++i) {
        const std::size_t s1 = path_[i], sl = path_[i + len - 1];
        const std::size_t p = path_[i - 1];
        const bool has_next = i + len <= last();
        const std::size_t q = has_next ? path_[i + len] : 0;
        const double removal = d(p, s1) + (has_next ? d(sl, q) - d(p, q) : 0.0);
        if (removal <= kEps) continue;
        bool moved = false;
        for (std::size_t end_node : {s1, sl}) {
          for (std::size_t c : nb_[end_node]) {
            const std::size_t j = pos_[c];
            if (j + 1 >= i && j <= i + len - 1) continue;  // inside or right before the segment
            // Insert between c and its successor (if any).
            const bool c_has_next = j < last();
            const std::size_t cn = c_has_next ? path_[j + 1] : 0;
            const double base = c_has_next ? d(c, cn) : 0.0;
            const double fwd = d(c, s1) + (c_has_next ? d(sl, cn) : 0.0) - base;
            const double rev = d(c, sl) + (c_has_next ? d(s1, cn) : 0.0) - base;
            const bool reversed = rev < fwd;
            const double added = std::min(fwd, rev);
            if (added - removal < -kEps) {
              move_segment(i, len, j, reversed);
              moved = any = true;
              break;
            }
          }
          if (moved) break;
        }
      }
    }
    return any;
  }

  const Rig& rig_;
  std::vector<AxisAngles> nodes_;
  std::vector<std::size_t> path_;
  const std::vector<std::vector<std::size_t>>& nb_;
  std::size_t budget_;
  std::size_t work_ = 0;
  std::vector<std::size_t> pos_;
};

double path_cost(const Rig& rig, const std::vector<AxisAngles>& seq, const AxisAngles& start) {
  double t = 0;
  AxisAngles at = start;
  for (const auto& a : seq) {
    t += edge_cost(rig, at, a);
    at = a;
  }
  return t;
}

}  // namespace

std::vector<AxisAngles> best_solutions_for_order(
    const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
    const std::vector<std::size_t>& order, const AxisAngles& start) {
  const std::size_t n = order.size();
  std::vector<AxisAngles> out(n);
  if (n == 0) return out;
  // cost[c]: best time to reach choice c of the current target; from[k][c]: argmin predecessor.
  std::vector<std::vector<std::uint8_t>> from(n);
  std::vector<double> cost, next;
  {
    const auto& c0 = choices[order[0]];
    cost.resize(c0.size());
    for (std::size_t c = 0; c < c0.size(); ++c) cost[c] = edge_cost(rig, start, c0[c]);
    from[0].assign(c0.size(), 0);
  }
  for (std::size_t k = 1; k < n; ++k) {
    const auto& prev = choices[order[k - 1]];
    const auto& cur = choices[order[k]];
    next.assign(cur.size(), std::numeric_limits<double>::infinity());
    from[k].assign(cur.size(), 0);
    for (std::size_t c = 0; c < cur.size(); ++c)
      for (std::size_t p = 0; p < prev.size(); ++p) {
        const double t = cost[p] + edge_cost(rig, prev[p], cur[c]);
        if (t < next[c]) {
          next[c] = t;
          from[k][c] = static_cast<std::uint8_t>(p);
        }
      }
    cost.swap(next);
  }
  std::size_t c =
      static_cast<std::size_t>(std::min_element(cost.begin(), cost.end()) - cost.begin());
  for (std::size_t k = n; k-- > 0;) {
    out[k] = choices[order[k]][c];
    c = from[k][c];
  }
  return out;
}

void OrderOptions::validate() const {
  if (neighbours < 1 || neighbours > 32)
    throw InvalidOption("neighbours", "must be in [1, 32], got " + std::to_string(neighbours));
}

OrderResult order_for_time(const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
                           const AxisAngles& start, const OrderOptions& options) {
  options.validate();
  const std::size_t n = choices.size();
  OrderResult result;
  result.method = "nearest neighbour, then 2-opt and Or-opt on move time";
  if (n == 0) return result;

  // Node k < n is target k with its first solution; node n is the start position.
  std::vector<AxisAngles> nodes(n + 1);
  for (std::size_t k = 0; k < n; ++k) nodes[k] = choices[k].at(0);
  nodes[n] = start;
  std::vector<Point> pts(n + 1);
  for (std::size_t k = 0; k <= n; ++k) pts[k] = scaled(rig, nodes[k]);

  KdTree tree(pts);
  // Greedy nearest neighbour from the start.
  std::vector<std::size_t> path;
  path.reserve(n + 1);
  path.push_back(n);
  tree.remove(n);
  std::size_t at = n;
  for (std::size_t step = 0; step < n; ++step) {
    const std::size_t next = tree.nearest(pts[at]);
    tree.remove(next);
    path.push_back(next);
    at = next;
  }

  const int k = options.neighbours;
  std::vector<std::vector<std::size_t>> nb(n + 1);
  for (std::size_t i = 0; i <= n; ++i) nb[i] = tree.knn(i, k);

  const std::size_t budget = options.work_budget
                                 ? options.work_budget
                                 : std::clamp<std::size_t>(400 * (n + 1), 2'000'000, 60'000'000);

  // Local search from a start tour, then the exact solution choice for the order it reaches and
  // one more round with the chosen solutions (the choice can change the best order).
  auto improve = [&](const std::vector<std::size_t>& tour, std::size_t work) {
    PathSearch search(rig, nodes, tour, nb, work);
    search.run();
    std::vector<std::size_t> o(search.path().begin() + 1, search.path().end());
    std::vector<AxisAngles> a = best_solutions_for_order(rig, choices, o, start);
    std::vector<AxisAngles> chosen = nodes;
    for (std::size_t i = 0; i < n; ++i) chosen[o[i]] = a[i];
    PathSearch second(rig, chosen, search.path(), nb, work / 2);
    second.run();
    std::vector<std::size_t> o2(second.path().begin() + 1, second.path().end());
    std::vector<AxisAngles> a2 = best_solutions_for_order(rig, choices, o2, start);
    if (path_cost(rig, a2, start) < path_cost(rig, a, start)) {
      o.swap(o2);
      a.swap(a2);
    }
    return std::make_pair(std::move(o), std::move(a));
  };

  auto [order, angles] = improve(path, budget);
  double cost = path_cost(rig, angles, start);

  // The order the targets came in is a candidate too: it may already be well ordered (a grid
  // swept axis by axis), so it is improved the same way and the result is never slower than it.
  std::vector<std::size_t> given(n + 1);
  given[0] = n;
  std::iota(given.begin() + 1, given.end(), std::size_t{0});
  std::vector<std::size_t> identity(given.begin() + 1, given.end());
  std::vector<AxisAngles> given_angles = best_solutions_for_order(rig, choices, identity, start);
  double given_cost = path_cost(rig, given_angles, start);
  {
    auto [o, a] = improve(given, budget / 2);
    const double c = path_cost(rig, a, start);
    if (c < given_cost) {
      identity = std::move(o);
      given_angles = std::move(a);
      given_cost = c;
    }
  }
  if (given_cost < cost) {
    order = std::move(identity);
    angles = std::move(given_angles);
    cost = given_cost;
    result.method = "the order given, improved by 2-opt and Or-opt on move time";
  }
  result.order = std::move(order);
  result.angles = std::move(angles);
  return result;
}

double nearest_neighbour_bound(const Rig& rig, const std::vector<std::vector<AxisAngles>>& choices,
                               const AxisAngles& start) {
  std::vector<AxisAngles> nodes;
  std::vector<std::size_t> owner;
  std::size_t max_choices = 1;
  for (std::size_t k = 0; k < choices.size(); ++k) {
    max_choices = std::max(max_choices, choices[k].size());
    for (const auto& a : choices[k]) {
      nodes.push_back(a);
      owner.push_back(k);
    }
  }
  if (nodes.empty()) return 0;
  std::vector<Point> pts(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) pts[i] = scaled(rig, nodes[i]);
  const KdTree tree(pts);
  std::vector<double> best(choices.size(), std::numeric_limits<double>::infinity());
  const int k = static_cast<int>(std::min<std::size_t>(max_choices + 1, 64));
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    double b = edge_cost(rig, start, nodes[i]);
    for (std::size_t j : tree.knn(i, k))
      if (owner[j] != owner[i]) {
        b = std::min(b, edge_cost(rig, nodes[j], nodes[i]));
        break;  // the nearest other target
      }
    best[owner[i]] = std::min(best[owner[i]], b);
  }
  double total = 0;
  for (double b : best) total += b;
  return total;
}

}  // namespace gonio::acquisition
