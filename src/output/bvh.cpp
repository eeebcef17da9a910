// Median-split BVH over triangles with slab tests and Moller-Trumbore intersection.
#include "bvh.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace gonio::output {

TriangleBvh::TriangleBvh(std::vector<Triangle> triangles) : tris_(std::move(triangles)) {
  centroids_.resize(tris_.size());
  for (std::size_t i = 0; i < tris_.size(); ++i)
    centroids_[i] = (tris_[i][0] + tris_[i][1] + tris_[i][2]) / 3.0;
  nodes_.reserve(2 * tris_.size() + 1);
  if (!tris_.empty()) build(0, static_cast<int>(tris_.size()), 0);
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
  nodes_[static_cast<std::size_t>(id)].lo = lo.cast<float>() - Eigen::Vector3f::Constant(pad);
  nodes_[static_cast<std::size_t>(id)].hi = hi.cast<float>() + Eigen::Vector3f::Constant(pad);
  if (count <= 4 || depth > 40) {
    nodes_[static_cast<std::size_t>(id)].first = first;
    nodes_[static_cast<std::size_t>(id)].count = count;
    return id;
  }
  int axis = 0;
  const Vec3 ext = chi - clo;
  if (ext.y() > ext[axis]) axis = 1;
  if (ext.z() > ext[axis]) axis = 2;
  // Sort this range by centroid along the axis (triangles and centroids together).
  std::vector<int> order(static_cast<std::size_t>(count));
  std::iota(order.begin(), order.end(), first);
  const int mid = count / 2;
  std::nth_element(order.begin(), order.begin() + mid, order.end(), [&](int a, int b) {
    return centroids_[static_cast<std::size_t>(a)][axis] <
           centroids_[static_cast<std::size_t>(b)][axis];
  });
  std::vector<Triangle> t(static_cast<std::size_t>(count));
  std::vector<Vec3> c(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    t[static_cast<std::size_t>(k)] = tris_[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])];
    c[static_cast<std::size_t>(k)] = centroids_[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])];
  }
  std::copy(t.begin(), t.end(), tris_.begin() + first);
  std::copy(c.begin(), c.end(), centroids_.begin() + first);
  const int left = build(first, mid, depth + 1);
  const int right = build(first + mid, count - mid, depth + 1);
  nodes_[static_cast<std::size_t>(id)].left = left;
  nodes_[static_cast<std::size_t>(id)].right = right;
  return id;
}

bool TriangleBvh::occluded(const Vec3& origin, const Vec3& dir, double t_min,
                           double t_max) const {
  if (nodes_.empty()) return false;
  const Eigen::Vector3f o = origin.cast<float>();
  Eigen::Vector3f inv;
  for (int k = 0; k < 3; ++k)
    inv[k] = dir[k] != 0 ? static_cast<float>(1.0 / dir[k]) : std::copysign(1e30f, static_cast<float>(dir[k]));
  int stack[128];
  int sp = 0;
  stack[sp++] = 0;
  const float tmax_f = static_cast<float>(std::min(t_max, 1e30));
  while (sp > 0) {
    const Node& n = nodes_[static_cast<std::size_t>(stack[--sp])];
    float t0 = 0.0f, t1 = tmax_f;
    bool miss = false;
    for (int k = 0; k < 3 && !miss; ++k) {
      float a = (n.lo[k] - o[k]) * inv[k], b = (n.hi[k] - o[k]) * inv[k];
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
      miss = t0 > t1;
    }
    if (miss) continue;
    if (n.count > 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const Triangle& tr = tris_[static_cast<std::size_t>(i)];
        const Vec3 e1 = tr[1] - tr[0], e2 = tr[2] - tr[0];
        const Vec3 pv = dir.cross(e2);
        const double det = e1.dot(pv);
        if (std::abs(det) < 1e-14) continue;
        const double inv_det = 1.0 / det;
        const Vec3 tv = origin - tr[0];
        const double u = tv.dot(pv) * inv_det;
        if (u < 0 || u > 1) continue;
        const Vec3 qv = tv.cross(e1);
        const double v = dir.dot(qv) * inv_det;
        if (v < 0 || u + v > 1) continue;
        const double t = e2.dot(qv) * inv_det;
        if (t > t_min && t < t_max) return true;
      }
    } else if (sp + 2 <= 128) {
      stack[sp++] = n.left;
      stack[sp++] = n.right;
    }
  }
  return false;
}

}  // namespace gonio::output
