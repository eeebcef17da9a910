// Binned-SAH BVH over triangles with slab tests and Moller-Trumbore intersection (cached
// edges), traversed nearest child first and stopping at the first occluder.
#include "bvh.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace gonio::output {

namespace {
constexpr int kLeafSize = 2;
constexpr int kStack = 128;
}  // namespace

TriangleBvh::TriangleBvh(std::vector<Triangle> triangles) : tris_(std::move(triangles)) {
  centroids_.resize(tris_.size());
  for (std::size_t i = 0; i < tris_.size(); ++i)
    centroids_[i] = (tris_[i][0] + tris_[i][1] + tris_[i][2]) / 3.0;
  nodes_.reserve(2 * tris_.size() + 1);
  if (!tris_.empty()) build(0, static_cast<int>(tris_.size()), 0);
  v0_.resize(tris_.size());
  e1_.resize(tris_.size());
  e2_.resize(tris_.size());
  for (std::size_t i = 0; i < tris_.size(); ++i) {
    v0_[i] = tris_[i][0];
    e1_[i] = tris_[i][1] - tris_[i][0];
    e2_[i] = tris_[i][2] - tris_[i][0];
  }
  tris_ = {};
  centroids_ = {};
}

int TriangleBvh::build(int first, int count, int depth) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back({});
  Vec3 lo = Vec3::Constant(HUGE_VAL), hi = Vec3::Constant(-HUGE_VAL);
  Vec3 clo = lo, chi = hi;
  for (int i = first; i < first + count; ++i) {
    for (const Vec3& p : tris_[static_cast<std::size_t>(i)]) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    clo = clo.cwiseMin(centroids_[static_cast<std::size_t>(i)]);
    chi = chi.cwiseMax(centroids_[static_cast<std::size_t>(i)]);
  }
  const float pad = 1e-6f;
  {
    Node& n = nodes_[static_cast<std::size_t>(id)];
    for (int k = 0; k < 3; ++k) {
      n.bounds[0][k] = static_cast<float>(lo[k]) - pad;
      n.bounds[1][k] = static_cast<float>(hi[k]) + pad;
    }
  }
  if (count <= kLeafSize) {
    nodes_[static_cast<std::size_t>(id)].first = first;
    nodes_[static_cast<std::size_t>(id)].count = static_cast<std::uint16_t>(count);
    return id;
  }
  // Split by the surface area heuristic over centroid bins on every axis; the median of the
  // widest axis when no split beats it (or all centroids coincide).
  constexpr int kBins = 12;
  const Vec3 ext = chi - clo;
  auto area = [](const Vec3& l, const Vec3& h) {
    const Vec3 d = (h - l).cwiseMax(0.0);
    return d.x() * d.y() + d.y() * d.z() + d.z() * d.x();
  };
  int axis = 0;
  if (ext.y() > ext[axis]) axis = 1;
  if (ext.z() > ext[axis]) axis = 2;
  int best_axis = -1, best_bin = 0;
  double best_cost = count * area(lo, hi);
  for (int ax = 0; ax < 3 && depth < 40; ++ax) {  // deeper: median splits, balanced
    if (!(ext[ax] > 0)) continue;
    Vec3 blo[kBins], bhi[kBins];
    int bn[kBins] = {};
    for (int k = 0; k < kBins; ++k) {
      blo[k] = Vec3::Constant(HUGE_VAL);
      bhi[k] = Vec3::Constant(-HUGE_VAL);
    }
    const double scale = kBins / ext[ax];
    for (int i = first; i < first + count; ++i) {
      const auto s = static_cast<std::size_t>(i);
      const int k = std::min(kBins - 1, static_cast<int>((centroids_[s][ax] - clo[ax]) * scale));
      ++bn[k];
      for (const Vec3& p : tris_[s]) {
        blo[k] = blo[k].cwiseMin(p);
        bhi[k] = bhi[k].cwiseMax(p);
      }
    }
    double right_area[kBins];
    int right_n[kBins];
    Vec3 rl = Vec3::Constant(HUGE_VAL), rh = Vec3::Constant(-HUGE_VAL);
    int rn = 0;
    for (int k = kBins - 1; k > 0; --k) {
      rl = rl.cwiseMin(blo[k]);
      rh = rh.cwiseMax(bhi[k]);
      rn += bn[k];
      right_area[k] = area(rl, rh);
      right_n[k] = rn;
    }
    Vec3 ll = Vec3::Constant(HUGE_VAL), lh = Vec3::Constant(-HUGE_VAL);
    int ln = 0;
    for (int k = 1; k < kBins; ++k) {
      ll = ll.cwiseMin(blo[k - 1]);
      lh = lh.cwiseMax(bhi[k - 1]);
      ln += bn[k - 1];
      if (ln == 0 || right_n[k] == 0) continue;
      const double cost = ln * area(ll, lh) + right_n[k] * right_area[k];
      if (cost < best_cost) {
        best_cost = cost;
        best_axis = ax;
        best_bin = k;
      }
    }
  }
  std::vector<int> order(static_cast<std::size_t>(count));
  std::iota(order.begin(), order.end(), first);
  int mid = count / 2;
  if (best_axis >= 0) {
    axis = best_axis;
    const double scale = kBins / ext[axis];
    const auto below = std::partition(order.begin(), order.end(), [&](int i) {
      const double c = centroids_[static_cast<std::size_t>(i)][axis];
      return std::min(kBins - 1, static_cast<int>((c - clo[axis]) * scale)) < best_bin;
    });
    mid = static_cast<int>(below - order.begin());
  } else {
    std::nth_element(order.begin(), order.begin() + mid, order.end(), [&](int x, int y) {
      return centroids_[static_cast<std::size_t>(x)][axis] <
             centroids_[static_cast<std::size_t>(y)][axis];
    });
  }
  std::vector<Triangle> t(static_cast<std::size_t>(count));
  std::vector<Vec3> c(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    const auto src = static_cast<std::size_t>(order[static_cast<std::size_t>(k)]);
    t[static_cast<std::size_t>(k)] = tris_[src];
    c[static_cast<std::size_t>(k)] = centroids_[src];
  }
  std::copy(t.begin(), t.end(), tris_.begin() + first);
  std::copy(c.begin(), c.end(), centroids_.begin() + first);
  build(first, mid, depth + 1);  // id + 1
  const int right = build(first + mid, count - mid, depth + 1);
  nodes_[static_cast<std::size_t>(id)].first = right;
  nodes_[static_cast<std::size_t>(id)].axis = static_cast<std::uint16_t>(axis);
  return id;
}

bool TriangleBvh::occluded(const Vec3& origin, const Vec3& dir, double t_min, double t_max) const {
  if (nodes_.empty()) return false;
  // Slab planes as t = plane * inv - o * inv; the near plane of each axis by the ray's sign.
  float inv[3], oi[3];
  int neg[3];
  for (int k = 0; k < 3; ++k) {
    inv[k] = dir[k] != 0 ? static_cast<float>(1.0 / dir[k])
                         : std::copysign(1e30f, static_cast<float>(dir[k]));
    oi[k] = static_cast<float>(origin[k]) * inv[k];
    neg[k] = dir[k] < 0 ? 1 : 0;
  }
  const float tmax_f = static_cast<float>(std::min(t_max, 1e30));
  const Node* nodes = nodes_.data();
  int stack[kStack];
  int sp = 0;
  int cur = 0;
  for (;;) {
    const Node& n = nodes[cur];
    const float* b0 = n.bounds[neg[0]];
    const float* b1 = n.bounds[1 - neg[0]];
    const float nx = b0[0] * inv[0] - oi[0], fx = b1[0] * inv[0] - oi[0];
    const float* c0 = n.bounds[neg[1]];
    const float* c1 = n.bounds[1 - neg[1]];
    const float ny = c0[1] * inv[1] - oi[1], fy = c1[1] * inv[1] - oi[1];
    const float* d0 = n.bounds[neg[2]];
    const float* d1 = n.bounds[1 - neg[2]];
    const float nz = d0[2] * inv[2] - oi[2], fz = d1[2] * inv[2] - oi[2];
    const float t0 = std::max(std::max(nx, ny), std::max(nz, 0.0f));
    const float t1 = std::min(std::min(fx, fy), std::min(fz, tmax_f));
    const bool miss = t0 > t1;
    if (!miss) {
      if (n.count > 0) {
        const int end = n.first + n.count;
        for (int i = n.first; i < end; ++i) {
          const auto s = static_cast<std::size_t>(i);
          const Vec3& e1 = e1_[s];
          const Vec3& e2 = e2_[s];
          const Vec3 pv = dir.cross(e2);
          const double det = e1.dot(pv);
          if (std::abs(det) < 1e-14) continue;
          const double inv_det = 1.0 / det;
          const Vec3 tv = origin - v0_[s];
          const double u = tv.dot(pv) * inv_det;
          if (u < 0 || u > 1) continue;
          const Vec3 qv = tv.cross(e1);
          const double v = dir.dot(qv) * inv_det;
          if (v < 0 || u + v > 1) continue;
          const double t = e2.dot(qv) * inv_det;
          if (t > t_min && t < t_max) return true;
        }
      } else {
        // Nearest child first: the one below the split when the ray runs up the axis.
        const int below = cur + 1, above = n.first;
        const bool down = neg[n.axis];
        if (sp < kStack) stack[sp++] = down ? below : above;
        cur = down ? above : below;
        continue;
      }
    }
    if (sp == 0) break;
    cur = stack[--sp];
  }
  return false;
}

}  // namespace gonio::output
