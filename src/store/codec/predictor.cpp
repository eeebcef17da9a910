// The grid predictor's out-of-line parts (predictor.hpp): the activity contexts, the ratios
// between sigma exponents, and the box means of decoded slices.
#include "predictor.hpp"

namespace gonio::store::codec {

const ActivityContexts kActivity;

// Exact in IEEE double arithmetic (no library functions), hence identical on every platform.
RatioTable ratio_table(int shift) {
  const double den = std::ldexp(1.0, shift);
  const double rho = ((den + 1) / den) * ((den + 1) / den);
  RatioTable t{};
  for (int d = -kMaxShift; d <= kMaxShift; ++d) {
    double r = 1.0;
    for (int k = 0; k < std::abs(d); ++k) r *= rho;
    t[d + kMaxShift] = std::llround(std::ldexp(d >= 0 ? r : 1.0 / r, kRatioBits));
  }
  return t;
}

GONIO_VECTOR_CLONES
void box_means(const int32_t* s, uint32_t n1, uint32_t n2, int32_t* __restrict out,
               double* __restrict tmp, double* __restrict out_d) {
  constexpr double kFactor = static_cast<double>(kBoxScale) / (int64_t{1} << kBoxShift);
  for (uint32_t i1 = 0; i1 < n1; ++i1) {
    const int32_t* __restrict row = s + static_cast<std::size_t>(i1) * n2;
    double* __restrict h = tmp + static_cast<std::size_t>(i1) * n2;
    for (uint32_t i2 = 0; i2 < n2; ++i2) {
      if (i2 == 2 && n2 > 4) {
        for (; i2 + 2 < n2; ++i2)
          h[i2] =
              static_cast<double>(row[i2 - 2]) + row[i2 - 1] + row[i2] + row[i2 + 1] + row[i2 + 2];
        if (i2 >= n2) break;
      }
      double acc = 0;
      for (int b = -2; b <= 2; ++b)
        acc += row[(static_cast<int64_t>(i2) + b + 2 * static_cast<int64_t>(n2)) % n2];
      h[i2] = acc;
    }
  }
  for (uint32_t i1 = 0; i1 < n1; ++i1) {
    const double* r[5];
    for (int a = -2; a <= 2; ++a) {
      const int64_t k = std::clamp<int64_t>(static_cast<int64_t>(i1) + a, 0, n1 - 1);
      r[a + 2] = tmp + static_cast<std::size_t>(k) * n2;
    }
    const double* __restrict r0 = r[0], * __restrict r1 = r[1], * __restrict r2 = r[2], * __restrict r3 = r[3], * __restrict r4 = r[4];
    int32_t* __restrict o = out + static_cast<std::size_t>(i1) * n2;
    // floor as truncation corrected by one below zero (|x| < 2^31): this form vectorises.
    for (uint32_t i2 = 0; i2 < n2; ++i2) {
      const double x = (r0[i2] + r1[i2] + r2[i2] + r3[i2] + r4[i2]) * kFactor;
      const auto t = static_cast<int32_t>(x);
      o[i2] = t - (static_cast<double>(t) > x ? 1 : 0);
    }
    if (out_d) {
      double* __restrict od = out_d + static_cast<std::size_t>(i1) * n2;
      for (uint32_t i2 = 0; i2 < n2; ++i2) od[i2] = o[i2];
    }
  }
}

void extend_rows(const int32_t* s, const uint8_t* st, uint32_t n1, uint32_t n2,
                 int32_t* __restrict out) {
  for (uint32_t i1 = 0; i1 < n1; ++i1) {
    const std::size_t off = static_cast<std::size_t>(i1) * n2;
    const int32_t* row = s + off;
    const uint8_t* sr = st + off;
    int32_t* o = out + off;
    if (all_valid(sr, n2)) {
      std::copy(row, row + n2, o);
      continue;
    }
    uint32_t first = 0;
    while (first < n2 && sr[first] != kValid) ++first;
    if (first == n2) {
      const int32_t* from = i1 >= 1 ? o - n2 : row;
      std::copy(from, from + n2, o);
      continue;
    }
    int32_t last = row[first];
    for (uint32_t i2 = 0; i2 < n2; ++i2) {
      if (sr[i2] == kValid) last = row[i2];
      o[i2] = i2 < first ? row[first] : last;
    }
  }
}

}  // namespace gonio::store::codec
