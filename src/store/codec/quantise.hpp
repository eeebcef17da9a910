// Private to the store codec: quantisation of table values (log steps for a declared relative
// precision) and the decoder's way back, exp of each cell's integer from tables of exp over the
// grid's range, written into output vectors without zero-filling them first.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <string>
#include <vector>

#include "format.hpp"

namespace gonio::store::codec {

// The log step that keeps a relative error of `precision`.
inline double precision_step(double precision) {
  if (!(precision > 0.0) || precision > 0.5)
    throw Error("precision " + std::to_string(precision) + " must be in (0, 0.5]");
  if (precision < 1e-7) throw Error("precision below 1e-7 is not supported");
  return 2.0 * std::log1p(precision) * (1.0 - 1e-7);
}

inline int32_t log_quantise(double v, double step) {
  const double x = std::log(v) / step;
  if (!(std::abs(x) < 2.0e9)) throw Error("value range too wide for the declared precision");
  return static_cast<int32_t>(std::llround(x));
}

// A random-access iterator over f(0), f(1), ...: a vector assigned from it is built in one pass,
// without zero-filling its storage first.
template <class F>
struct Generated {
  using iterator_category = std::random_access_iterator_tag;
  using value_type = double;
  using difference_type = std::ptrdiff_t;
  using pointer = const double*;
  using reference = double;
  const F* f;
  std::size_t i;
  double operator*() const { return (*f)(i); }
  Generated& operator++() {
    ++i;
    return *this;
  }
  Generated operator++(int) {
    Generated t = *this;
    ++i;
    return t;
  }
  Generated& operator--() {
    --i;
    return *this;
  }
  Generated& operator+=(difference_type d) {
    i = static_cast<std::size_t>(static_cast<difference_type>(i) + d);
    return *this;
  }
  Generated operator+(difference_type d) const { return Generated(*this) += d; }
  difference_type operator-(const Generated& o) const {
    return static_cast<difference_type>(i) - static_cast<difference_type>(o.i);
  }
  bool operator==(const Generated& o) const { return i == o.i; }
  bool operator!=(const Generated& o) const { return i != o.i; }
};

template <class F>
void assign_generated(std::vector<double>& out, std::size_t n, const F& f) {
  out.assign(Generated<F>{&f, 0}, Generated<F>{&f, n});
}

// The range of a decoded grid's integers over every cell: cells that are not valid hold copies
// of valid neighbours (or zero), so it bounds the valid values and needs no branch.
struct GridRange {
  int32_t lo = 0, hi = 0;
};
GridRange grid_range(const int32_t* q, std::size_t n);

// exp(q step) at valid cells, 0 at zero cells, `invalid` at invalid ones; `range` bounds q.
void dequantise(const int32_t* q, const uint8_t* st, std::size_t n, const GridRange& range,
                double step, std::vector<double>& out, double invalid = -1.0);
inline void dequantise(const int32_t* q, const uint8_t* st, std::size_t n, double step,
                       std::vector<double>& out, double invalid = -1.0) {
  dequantise(q, st, n, grid_range(q, n), step, out, invalid);
}
// Output storage of n doubles without zero-filling, on huge pages where the system has them.
void prepare_output(std::vector<double>& out, std::size_t n);
// Ranges of log-quantised values below this decode from one table of exp (at most 512 KB).
constexpr int64_t kSingleTable = int64_t{1} << 16;

}  // namespace gonio::store::codec
