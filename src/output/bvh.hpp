// A bounding volume hierarchy over triangles for shadow rays (any-hit queries).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio::output {

class TriangleBvh {
 public:
  using Triangle = std::array<Vec3, 3>;
  explicit TriangleBvh(std::vector<Triangle> triangles);
  // True when the segment origin + t dir, t in (t_min, t_max), hits any triangle.
  bool occluded(const Vec3& origin, const Vec3& dir, double t_min, double t_max) const;
  std::size_t size() const { return v0_.size(); }

 private:
  // 32 bytes: float bounds; a leaf holds triangles [first, first + count), an inner node's
  // children are id + 1 (below the split) and `first` (above it), split along `axis`.
  struct Node {
    float bounds[2][3] = {{0, 0, 0}, {0, 0, 0}};  // low and high corners
    std::int32_t first = 0;
    std::uint16_t count = 0;  // 0: inner node
    std::uint16_t axis = 0;
  };
  int build(int first, int count, int depth);
  std::vector<Triangle> tris_;  // during the build only
  std::vector<Vec3> centroids_;
  // Moller-Trumbore with the edges cached: vertex 0 and the edges to vertices 1 and 2.
  std::vector<Vec3> v0_, e1_, e2_;
  std::vector<Node> nodes_;
};

}  // namespace gonio::output
