// Dequantisation of decoded grids and the output storage it writes (quantise.hpp).
#include "quantise.hpp"

#include "gonio/core/memory.hpp"

namespace gonio::store::codec {

GONIO_VECTOR_CLONES
GridRange grid_range(const int32_t* q, std::size_t n) {
  if (n == 0) return {};
  int32_t lo = q[0], hi = q[0];
  for (std::size_t i = 0; i < n; ++i) {
    lo = q[i] < lo ? q[i] : lo;
    hi = q[i] > hi ? q[i] : hi;
  }
  return {lo, hi};
}

void prepare_output(std::vector<double>& out, std::size_t n) {
  out.clear();
  out.shrink_to_fit();
  out.reserve(n);
  request_huge_pages(out.data(), n * sizeof(double));
}

// Turns log-quantised integers back into values: exp(q * step), from a table of exp over the
// values' range (two tables, for the high and low bits, when the range is wide).
void dequantise(const int32_t* q, const uint8_t* st, std::size_t n, const GridRange& range,
                double step, std::vector<double>& out, double invalid) {
  prepare_output(out, n);
  const int32_t lo = range.lo, hi = range.hi;
  // By state: valid (unused), invalid, zero (and, for a corrupt state, invalid).
  const double special[4] = {0.0, invalid, 0.0, invalid};
  if (n == 0) return;
  const int64_t span = int64_t{hi} - lo;
  if (span >= (int64_t{1} << 24)) {
    assign_generated(out, n, [&](std::size_t i) {
      return st[i] == kValid ? std::exp(q[i] * step) : special[st[i] & 3];
    });
    return;
  }
  // Every entry is exp of its own exponent: a product with exp(lo step) would overflow or lose
  // precision where the values span more than the double range (a subnormal among normal values).
  if (span < kSingleTable) {
    std::vector<double> table(static_cast<std::size_t>(span) + 1);
    for (std::size_t k = 0; k < table.size(); ++k)
      table[k] = std::exp((static_cast<double>(lo) + static_cast<double>(k)) * step);
    const double* t = table.data();
    assign_generated(out, n, [&](std::size_t i) {
      const double x = t[static_cast<uint32_t>(q[i] - lo)];
      return st[i] == kValid ? x : special[st[i] & 3];
    });
    return;
  }
  std::vector<double> low_t(4096), high_t(static_cast<std::size_t>(span >> 12) + 1);
  for (int k = 0; k < 4096; ++k) low_t[k] = std::exp(k * step);
  for (std::size_t k = 0; k < high_t.size(); ++k)
    high_t[k] = std::exp((static_cast<double>(lo) + static_cast<double>(k) * 4096.0) * step);
  const double* lt = low_t.data();
  const double* ht = high_t.data();
  assign_generated(out, n, [&](std::size_t i) {
    const auto k = static_cast<uint32_t>(q[i] - lo);
    const double x = ht[k >> 12] * lt[k & 4095];
    return st[i] == kValid ? x : special[st[i] & 3];
  });
}

}  // namespace gonio::store::codec
