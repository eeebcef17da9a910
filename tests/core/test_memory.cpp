// Huge-page storage: alignment by size, contents through growth and copies, huge buffers usable.
#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>

#include "gonio/core/memory.hpp"

namespace {

std::uintptr_t address(const void* p) {
  return reinterpret_cast<std::uintptr_t>(p);
}

TEST(Memory, SmallVectorsAreCacheLineAlignedAndLargeOnesOnWholeHugePages) {
  const gonio::HugePageVector<float> small(100, 1.0f);
  EXPECT_EQ(address(small.data()) % 64, 0u);
  const gonio::HugePageVector<double> large((std::size_t{3} << 20) / sizeof(double), 2.0);
  EXPECT_EQ(address(large.data()) % (std::size_t{2} << 20), 0u);
  EXPECT_EQ(large.front(), 2.0);
  EXPECT_EQ(large.back(), 2.0);
}

TEST(Memory, VectorsKeepTheirValuesThroughGrowthAndCopies) {
  gonio::HugePageVector<int> v;
  for (int i = 0; i < 600000; ++i) v.push_back(i);  // grows past 1 MB: moves to huge pages
  gonio::HugePageVector<int> copy = v;
  long long sum = std::accumulate(copy.begin(), copy.end(), 0LL);
  EXPECT_EQ(sum, 599999LL * 600000 / 2);
  EXPECT_EQ(copy[123456], 123456);
}

TEST(Memory, OversizedRequestsThrowInsteadOfAllocating) {
  gonio::HugePageAllocator<double> a;
  EXPECT_THROW((void)a.allocate(static_cast<std::size_t>(-1) / 4), std::bad_array_new_length);
}

TEST(Memory, HugeBuffersAreWritableOverTheirWholeLength) {
  const std::size_t n = std::size_t{5} << 20;
  auto b = gonio::huge_page_buffer<std::uint8_t>(n);
  for (std::size_t i = 0; i < n; i += 4096) b[i] = static_cast<std::uint8_t>(i >> 12);
  b[n - 1] = 7;
  EXPECT_EQ(b[4096 * 3], 3);
  EXPECT_EQ(b[n - 1], 7);
}

}  // namespace
