// The CSV reader's memory follows the data, not the line count: the largest single allocation
// while parsing a file of blank or comment lines under a wide header stays near the file's size.
// This file replaces the global operator new of the core test executable to watch allocations.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>

#include "gonio/core/csv.hpp"

namespace {
std::atomic<bool> g_watching{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace

// GCC sees the library's own new paired with these free calls once they are inlined; the pairing
// is right here, since every operator new of the program is the one below.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

void* operator new(std::size_t n) {
  if (g_watching.load(std::memory_order_relaxed)) {
    std::size_t seen = g_largest.load(std::memory_order_relaxed);
    while (n > seen && !g_largest.compare_exchange_weak(seen, n)) {
    }
  }
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

namespace gonio {
namespace {

// The largest allocation made while parsing `text`.
std::size_t largest_allocation_parsing(const std::string& text, std::size_t expected_rows) {
  g_largest = 0;
  g_watching = true;
  const SampleSet s = parse_csv(text, "wide.csv");
  g_watching = false;
  EXPECT_EQ(s.size(), expected_rows);
  return g_largest;
}

TEST(CsvAllocation, BlankAndCommentLinesDoNotReserveRows) {
  // 100 channels with sigma: 204 columns, 1.6 KB of row storage a row.
  std::string header = "theta_i,phi_i,theta_o,phi_o";
  for (int c = 0; c < 100; ++c) header += ",C" + std::to_string(c);
  for (int c = 0; c < 100; ++c) header += ",sigma_C" + std::to_string(c);
  std::string row = "10,0,20,180";
  for (int c = 0; c < 100; ++c) row += ",0.5";
  for (int c = 0; c < 100; ++c) row += ",0.01";
  const std::string text =
      header + "\n" + row + "\n" + std::string(200000, '\n') + std::string(100000, '#') + "\n";
  const std::size_t largest = largest_allocation_parsing(text, 1);
  // One row per 2 x 204 bytes at most: about 750 rows, 6 KB a channel, against 1.6 MB a
  // channel for a row per line.
  EXPECT_LT(largest, 2 * text.size()) << "largest allocation " << largest << " B";
}

}  // namespace
}  // namespace gonio
