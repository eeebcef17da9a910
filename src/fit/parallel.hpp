// Deterministic parallel reduction over fixed-size blocks of samples: each block accumulates into
// its own slot and the slots are summed in block order, so results do not depend on the number
// of threads or on scheduling.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace gonio::fit_detail {

inline constexpr std::size_t kBlockSize = 8192;

// 0 means every core.
inline int resolve_threads(int threads) {
  if (threads > 0) return threads;
  const unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(hc);
}

// Runs body(index) for index in [0, count) on up to `threads` threads (the caller included).
template <class Body>
void parallel_for(std::size_t count, int threads, const Body& body) {
  const std::size_t workers =
      std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), count);
  if (workers <= 1) {
    for (std::size_t i = 0; i < count; ++i) body(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto run = [&] {
    try {
      for (std::size_t i = next++; i < count; i = next++) body(i);
    } catch (...) {
      std::lock_guard lock(error_mutex);
      if (!error) error = std::current_exception();
      next = count;
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (std::size_t t = 1; t < workers; ++t) pool.emplace_back(run);
  run();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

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

}  // namespace gonio::fit_detail
