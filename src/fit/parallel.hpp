// Deterministic parallel reduction over fixed-size blocks of samples: each block accumulates into
// its own slot and the slots are summed in block order, so results do not depend on the number
// of threads or on scheduling.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "gonio/core/parallel.hpp"

namespace gonio::fit::detail {

inline constexpr std::size_t kBlockSize = 8192;

using gonio::parallel_for;
using gonio::resolve_threads;

// Sums `width` doubles over the samples [0, n): body(begin, end, acc) adds the contribution of
// samples [begin, end) into acc (zeroed). Returns the block-order sum.
template <class Body>
std::vector<double> reduce_blocks(std::size_t n, std::size_t width, int threads, const Body& body) {
  const std::size_t blocks = (n + kBlockSize - 1) / kBlockSize;
  std::vector<double> partial(blocks * width, 0.0);
  parallel_for(blocks, threads, [&](std::size_t b) {
    const std::size_t begin = b * kBlockSize;
    body(begin, std::min(n, begin + kBlockSize), partial.data() + b * width);
  });
  std::vector<double> total(width, 0.0);
  for (std::size_t b = 0; b < blocks; ++b)
    for (std::size_t k = 0; k < width; ++k) total[k] += partial[b * width + k];
  return total;
}

}  // namespace gonio::fit::detail
