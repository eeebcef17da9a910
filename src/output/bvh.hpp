// A bounding volume hierarchy over triangles for shadow rays (any-hit queries).
#pragma once

#include <array>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio::output {

class TriangleBvh {
 public:
  using Triangle = std::array<Vec3, 3>;
  explicit TriangleBvh(std::vector<Triangle> triangles);
  // True when the segment origin + t dir, t in (t_min, t_max), hits any triangle.
  bool occluded(const Vec3& origin, const Vec3& dir, double t_min, double t_max) const;
  std::size_t size() const { return tris_.size(); }

 private:
  struct Node {
    Eigen::Vector3f lo = Eigen::Vector3f::Zero(), hi = Eigen::Vector3f::Zero();
    int first = 0, count = 0;  // leaf: triangles [first, first + count); inner: count == 0
    int left = -1, right = -1;
  };
  int build(int first, int count, int depth);
  std::vector<Triangle> tris_;
  std::vector<Vec3> centroids_;
  std::vector<Node> nodes_;
};

}  // namespace gonio::output
