// Private to the store codec: the grid predictor, the one definition the encoder and every
// decoder path share. A cell is predicted from its causal neighbours (the current row west of
// it, the two rows above, the same row of the previous slice), the 5 x 5 box means of the two
// previous slices and the previous channel's local steps, as W1 + (sum of weight x tap) / 2^12
// (interior cells), or by an edge predictor near the grid's first rows and columns. The taps'
// order is the Tap enumeration; the decoder's fast path (SplitWeights, RowInputs, Recent) sums
// the same taps in two parts, named by the same enumeration, and rounds with the same
// centred_prediction / fraction_prediction.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "format.hpp"

namespace gonio::store::codec {

// ---- taps -----------------------------------------------------------------------------------
// Interior taps, each a difference from W1 (the west neighbour): W2, N, NW, NE, NE2, NW2, NN,
// W3, U (the previous slice's cell, or N in the first slice), UW; W4 + W5 - 2 W1; the two
// previous slices' box means; the previous channel's steps west and north at the cell.
enum Tap : int {
  kTapW2,
  kTapN,
  kTapNW,
  kTapNE,
  kTapNE2,
  kTapNW2,
  kTapNN,
  kTapW3,
  kTapU,
  kTapUW,
  kTapW45,
  kTapBox1,
  kTapBox2,
  kTapPrevW,
  kTapPrevN,
};
constexpr int kNeighbourTaps = kTapW45;  // W2 .. UW as differences from W1
constexpr int kSpatialTaps = kTapPrevW;  // + W4 + W5, and the two previous slices' boxes
constexpr int kTaps = kTapPrevN + 1;     // + two from the previous channel
constexpr int kWeightShift = 12;
static_assert(kNeighbourTaps == 10 && kSpatialTaps == kNeighbourTaps + 3 && kTaps == 15);

// Predictor table contexts: 0 residual model, 1 slice mode, 2 + k tap k's change; with
// row-varying weights, also the changes of the row-varying parts (2 + kTaps + k,
// 2 + 2 kTaps + k).
constexpr int kWeightContexts = 2 + kTaps;
constexpr int kVaryingWeightContexts = 2 + 3 * kTaps;
// Box features: 5 x 5 sums of a previous slice, brought to about one cell's scale (the "box
// mean", which stays within the int32 range of the cells it sums).
constexpr int64_t kBoxScale = 2621, kBoxShift = 16;  // 2621 / 2^16 ~ 1 / 25

// Residual activity contexts by the summed magnitudes of the row above (predictor.cpp).
struct ActivityContexts {
  std::array<uint8_t, 5 * 255 / 2 + 1> ctx{};
  ActivityContexts() {
    for (std::size_t a = 0; a < ctx.size(); ++a)
      ctx[a] = static_cast<uint8_t>(std::min(15, static_cast<int>(2.0 * std::log2(1.0 + a))));
  }
};
extern const ActivityContexts kActivity;

// Rows of the filled grid around the current cell.
struct Rows {
  const int32_t* r;   // current row
  const int32_t* n;   // previous row (valid when i1 >= 1)
  const int32_t* nn;  // two rows up (valid when i1 >= 2)
  const int32_t* u;   // same row of the previous slice, or nullptr
  const int32_t* b1;  // 5 x 5 box means of the previous slice at this row, or nullptr
  const int32_t* b2;  // the same for the slice before it, or nullptr
};

// Box means of the two slices before the current one (slice-relative, n1 x n2), or nullptr.
struct SliceBoxes {
  const int32_t* b1 = nullptr;
  const int32_t* b2 = nullptr;
};

inline Rows rows_at(const int32_t* q, const GridDims& g, uint32_t i0, uint32_t i1,
                    const SliceBoxes& bx = {}) {
  const int32_t* r = q + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
  const std::size_t off = static_cast<std::size_t>(i1) * g.n2;
  Rows w{r,
         i1 >= 1 ? r - g.n2 : nullptr,
         i1 >= 2 ? r - 2 * g.n2 : nullptr,
         i0 >= 1 ? r - g.slice() : nullptr,
         bx.b1 ? bx.b1 + off : nullptr,
         bx.b2 ? bx.b2 + off : nullptr};
  return w;
}

inline bool interior(uint32_t i1, uint32_t i2) {
  return i1 >= 2 && i2 >= 3;
}

// Neighbours of a cell in different value units (sigma-units grids, where each cell's step is a
// quarter of its own kept sigma) are brought to the cell's own units before predicting:
// a neighbour whose sigma exponent differs by d is scaled by ratio^d, ratio = (1 + 2^-s)^2, in
// 16-bit fixed point. Exponent differences beyond +-kMaxShift are clamped.
constexpr int kMaxShift = 8;
constexpr int kRatioBits = 16;
using RatioTable = std::array<int64_t, 2 * kMaxShift + 1>;

// The ratios for sigma precision 2^-shift (predictor.cpp).
RatioTable ratio_table(int shift);

struct Scale {
  const int32_t* e = nullptr;  // the channel's sigma exponents, same layout as the values
  const RatioTable* ratio = nullptr;
  const int32_t* prev = nullptr;  // the previous channel's filled grid, or nullptr
};

inline int64_t rescale(int64_t v, int32_t ev, int32_t e0, const RatioTable& r) {
  const int d = std::clamp(ev - e0, -kMaxShift, kMaxShift);
  return (v * r[d + kMaxShift] + (int64_t{1} << (kRatioBits - 1))) >> kRatioBits;
}

// ---- row-varying weights (row_varying_weights) ----------------------------------------------
// The best weights change across a slice (near the horizon, and with theta_d on sharp lobes):
// a slice of mode kVaryingMode gives each tap w(i1) = a + (b U + c V) / 2^12, where U and V are
// fixed-point forms of the row position x in (-1, 1) and of x^2 - 1/3.
constexpr int kRowBasisShift = 12;
struct RowBasis {
  int64_t u, v;
};
inline RowBasis row_basis(uint32_t i1, uint32_t n1) {
  const int64_t u =
      (2 * int64_t{i1} + 1 - int64_t{n1}) * (int64_t{1} << kRowBasisShift) / int64_t{n1};
  return {u, ((u * u) >> kRowBasisShift) - 1365};
}

struct SliceWeights {
  uint8_t mode = kPlainMode;
  std::array<int16_t, kTaps> a{};       // the weights (kVaryingMode: their mean part)
  std::array<int16_t, kTaps> b{}, c{};  // kVaryingMode: the parts along U and V
};

// The weights of row i1 into `out`; false when one leaves the int16 range.
inline bool row_weights(const SliceWeights& s, uint32_t i1, uint32_t n1, int16_t* out) {
  if (s.mode != kVaryingMode) {
    std::copy(s.a.begin(), s.a.end(), out);
    return true;
  }
  const RowBasis rb = row_basis(i1, n1);
  for (int k = 0; k < kTaps; ++k) {
    const int64_t w =
        s.a[k] +
        ((s.b[k] * rb.u + s.c[k] * rb.v + (int64_t{1} << (kRowBasisShift - 1))) >> kRowBasisShift);
    if (w < -32767 || w > 32767) return false;
    out[k] = static_cast<int16_t>(w);
  }
  return true;
}

inline int64_t box_feature(const int32_t* b, uint32_t i2, int64_t w1) {
  return b ? b[i2] - w1 : 0;
}

template <bool kScaled>
inline int64_t interior_features(const Rows& w, uint32_t i2, uint32_t n2, int64_t f[kTaps],
                                 const Rows* ew = nullptr, int32_t e0 = 0,
                                 const RatioTable* ratio = nullptr, const Rows* pw = nullptr) {
  const uint32_t e1 = i2 + 1 >= n2 ? i2 + 1 - n2 : i2 + 1;
  const uint32_t e2 = i2 + 2 >= n2 ? (i2 + 2 - n2) % n2 : i2 + 2;
  const int32_t* u = w.u ? w.u : w.n;
  // W1, then the neighbours of taps kTapW2 .. kTapUW.
  int64_t v[kNeighbourTaps + 1] = {w.r[i2 - 1], w.r[i2 - 2], w.n[i2],     w.n[i2 - 1],
                                   w.n[e1],     w.n[e2],     w.n[i2 - 2], w.nn[i2],
                                   w.r[i2 - 3], u[i2],       u[i2 - 1]};
  if constexpr (kScaled) {
    const int32_t* eu = ew->u ? ew->u : ew->n;
    const int32_t ex[kNeighbourTaps + 1] = {
        ew->r[i2 - 1], ew->r[i2 - 2], ew->n[i2],     ew->n[i2 - 1], ew->n[e1], ew->n[e2],
        ew->n[i2 - 2], ew->nn[i2],    ew->r[i2 - 3], eu[i2],        eu[i2 - 1]};
    for (int k = 0; k <= kNeighbourTaps; ++k)
      if (ex[k] != e0) v[k] = rescale(v[k], ex[k], e0, *ratio);
  }
  // v[k + 1] is tap k's neighbour, in the order of Tap.
  for (int k = 0; k < kNeighbourTaps; ++k) f[k] = v[k + 1] - v[0];
  if constexpr (kScaled) {
    // Neighbours in other units: only the rescaled ten.
    f[kTapW45] = f[kTapBox1] = f[kTapBox2] = 0;
  } else {
    // Further west (W4, W5; W3 stands in near the first columns), and the smoothed previous two
    // slices: averages of noisy neighbours predict with less noise than single cells.
    const int64_t w4 = w.r[i2 >= 4 ? i2 - 4 : i2 - 3], w5 = w.r[i2 >= 5 ? i2 - 5 : i2 - 3];
    f[kTapW45] = w4 + w5 - 2 * v[0];
    f[kTapBox1] = box_feature(w.b1, i2, v[0]);
    f[kTapBox2] = box_feature(w.b2, i2, v[0]);
  }
  // The previous channel's own steps west and north at this cell (channels share shapes).
  if (pw) {
    f[kTapPrevW] = int64_t{pw->r[i2]} - pw->r[i2 - 1];
    f[kTapPrevN] = int64_t{pw->r[i2]} - pw->n[i2];
  } else {
    f[kTapPrevW] = f[kTapPrevN] = 0;
  }
  return v[0];
}

// The prediction's accumulator: the prediction is W1 + acc / 2^kWeightShift.
template <bool kScaled>
inline int64_t interior_acc(const Rows& w, uint32_t i2, uint32_t n2, const int16_t* wt, int64_t& w1,
                            const Rows* ew = nullptr, int32_t e0 = 0,
                            const RatioTable* ratio = nullptr, const Rows* pw = nullptr) {
  int64_t f[kTaps];
  w1 = interior_features<kScaled>(w, i2, n2, f, ew, e0, ratio, pw);
  int64_t acc = 0;
  for (int k = 0; k < kTaps; ++k) acc += f[k] * wt[k];
  return acc;
}

// The centred model's prediction: W1 + acc / 2^kWeightShift rounded half up.
inline int64_t centred_prediction(int64_t w1, int64_t acc) {
  return w1 + ((acc + (1 << (kWeightShift - 1))) >> kWeightShift);
}
// The fraction model's prediction: its floor (the context comes from its fractional part).
inline int64_t fraction_prediction(int64_t w1, int64_t acc) {
  return w1 + (acc >> kWeightShift);
}

template <bool kScaled>
inline int64_t interior_prediction(const Rows& w, uint32_t i2, uint32_t n2, const int16_t* wt,
                                   const Rows* ew = nullptr, int32_t e0 = 0,
                                   const RatioTable* ratio = nullptr, const Rows* pw = nullptr) {
  int64_t w1;
  const int64_t acc = interior_acc<kScaled>(w, i2, n2, wt, w1, ew, e0, ratio, pw);
  return centred_prediction(w1, acc);
}
// The prediction's fractional part in quarters (0..3), and the context it selects.
inline uint32_t fraction_quarter(int64_t acc) {
  return static_cast<uint32_t>((acc >> (kWeightShift - 2)) & 3);
}
inline int fraction_context(int activity_ctx, int64_t acc) {
  return kFractionContexts + activity_ctx * 4 + static_cast<int>(fraction_quarter(acc));
}

inline int64_t edge_prediction(const Rows& w, uint32_t i1, uint32_t i2) {
  if (i1 >= 1) return i2 >= 1 ? int64_t{w.n[i2]} + w.r[i2 - 1] - w.n[i2 - 1] : w.n[i2];
  if (w.u) return i2 >= 1 ? int64_t{w.u[i2]} + w.r[i2 - 1] - w.u[i2 - 1] : w.u[i2];
  if (i2 >= 2) return 2 * int64_t{w.r[i2 - 1]} - w.r[i2 - 2];
  if (i2 == 1) return w.r[0];
  return 0;
}

// The edge predictor for noisy grids: the current row's west (or north) neighbour plus the step
// between the same cells of the previous slice's box means, which carry little noise. Slices
// without a previous one use the plane predictor.
// `anchored` (anchored_edges) averages the offsets from the box means over every decoded neighbour
// among W1, W2, W3 and the north row's NW, N, NE (wrapped): one neighbour's noise, six times over.
inline int64_t edge_prediction(const Rows& w, uint32_t i1, uint32_t i2, uint32_t n2, bool smoothed,
                               bool anchored) {
  if (!smoothed || !w.b1) return edge_prediction(w, i1, i2);
  if (anchored) {
    int64_t sum = 0, k = 0;
    for (uint32_t d = 1; d <= 3 && d <= i2; ++d, ++k) sum += int64_t{w.r[i2 - d]} - w.b1[i2 - d];
    if (i1 >= 1) {
      const int32_t* bn = w.b1 - static_cast<std::ptrdiff_t>(n2);
      for (const uint32_t j :
           {i2 == 0 ? n2 - 1 : i2 - 1, i2, i2 + 1 >= n2 ? i2 + 1 - n2 : i2 + 1}) {
        sum += int64_t{w.n[j]} - bn[j];
        ++k;
      }
    }
    if (k == 0) return w.b1[i2];
    // sum / k rounded half up, with floor division: exact and the same on every platform.
    const int64_t num = 2 * sum + k, den = 2 * k;
    return w.b1[i2] + (num >= 0 ? num / den : -((-num + den - 1) / den));
  }
  if (i2 >= 1) return int64_t{w.r[i2 - 1]} + w.b1[i2] - w.b1[i2 - 1];
  if (i1 >= 1) return int64_t{w.n[0]} + w.b1[0] - w.b1[static_cast<std::ptrdiff_t>(0) - n2];
  return w.b1[0];
}

// The value a cell that is not valid holds for its neighbours' predictions. With
// north_first_fills (codec 4 on) the north neighbour comes first: where a row's run of valid
// cells starts, the cells west of it would otherwise repeat a value from the far side of the
// gap, hundreds of steps off near the horizon, and mislead every tap that reaches them. Codec 3
// took the west neighbour first.
inline int32_t fill_value(const Rows& w, uint32_t i1, uint32_t i2, bool north_first) {
  if (north_first && i1 >= 1) return w.n[i2];
  if (i2 >= 1) return w.r[i2 - 1];
  if (i1 >= 1) return w.n[i2];
  if (w.u) return w.u[i2];
  return 0;
}

// Residual activity from the row above only, so a row's residuals decode without waiting for
// the reconstruction of its values.
inline int activity(const uint8_t* up, uint32_t i2, uint32_t e1) {
  return (up[i2 - 1] + 2 * up[i2] + up[e1] + up[i2 - 2]) >> 1;
}

inline int residual_context(const uint8_t* rm_row, uint32_t i1, uint32_t i2, uint32_t n2) {
  if (!interior(i1, i2)) return kEdgeContext;
  const uint8_t* up = rm_row - n2;
  const uint32_t e1 = i2 + 1 >= n2 ? i2 + 1 - n2 : i2 + 1;
  return kActivity.ctx[activity(up, i2, e1)];
}

inline uint8_t magnitude(int64_t r) {
  const uint64_t m = r < 0 ? static_cast<uint64_t>(-r) : static_cast<uint64_t>(r);
  return static_cast<uint8_t>(std::min<uint64_t>(m, 255));
}

inline int mask_context(const uint8_t* st, const GridDims& g, uint32_t i0, uint32_t i1,
                        uint32_t i2) {
  const std::size_t idx = i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2 + i2;
  int n = -1, ne = -1, wv = -1;
  if (i1 >= 1) {
    n = st[idx - g.n2];
    ne = st[idx - g.n2 + (i2 + 1 < g.n2 ? 1 : 0)];
  } else if (i0 >= 1) {
    n = st[idx - g.slice()];
    ne = n;
  }
  if (i2 >= 1) wv = st[idx - 1];
  if (wv < 0) wv = n < 0 ? 0 : n;
  if (n < 0) n = ne = wv;
  return wv * 9 + n * 3 + ne;
}

// ---- the plain predictor in two parts (the decoder's fast path) -----------------------------
// The plain predictor is linear, so its accumulator splits into the taps that do not depend on
// the current row, summed for a whole row at once (vectorised, row_term), and the current row's
// own taps, added cell after cell (Recent::acc). Integer arithmetic is associative, so both give
// the same accumulator as interior_acc<false> (tests/store/test_predictor.cpp checks it); the
// row sums are exact in double (|terms| < 2^47, at most 12 of them).

// The taps row_term sums, in its order: N, NW, NE, NE2, NW2, NN, U, UW, B1, B2, P - P_W, P - P_N.
constexpr int kRowTaps[12] = {kTapN, kTapNW, kTapNE,   kTapNE2,  kTapNW2,   kTapNN,
                              kTapU, kTapUW, kTapBox1, kTapBox2, kTapPrevW, kTapPrevN};

// Row-independent weights in the order of kRowTaps, and the current row's.
struct SplitWeights {
  double w[12];
  int64_t w2, w3, w45, s1;  // W2, W3, W4 + W5, and W1 (taken with a minus sign)
};

// A slice without box means has box features of 0 (box_feature): their weights drop out.
inline SplitWeights split_weights(const int16_t* wt, const SliceBoxes& bx) {
  SplitWeights sw{};
  for (int k = 0; k < 12; ++k) sw.w[k] = wt[kRowTaps[k]];
  if (!bx.b1) sw.w[8] = 0;
  if (!bx.b2) sw.w[9] = 0;
  sw.w2 = wt[kTapW2];
  sw.w3 = wt[kTapW3];
  sw.w45 = wt[kTapW45];
  // Every tap that is a difference from W1 takes W1 with its weight: W2 .. UW once, W4 + W5
  // twice, the box means once where the slice has them.
  int64_t s1 = 0;
  for (int k = 0; k < kNeighbourTaps; ++k) s1 += wt[k];
  s1 += 2 * int64_t{wt[kTapW45]};
  if (bx.b1) s1 += wt[kTapBox1];
  if (bx.b2) s1 += wt[kTapBox2];
  sw.s1 = s1;
  return sw;
}

// Rows the row sums read: the channel's own rows and box means as doubles (converted once per
// row), the previous channel's as integers; absent ones point at a row of zeros.
struct RowInputs {
  const double *n, *nn, *u, *b1, *b2;
  const int32_t *p, *pn;
};

// One column's row-independent sum (the taps of kRowTaps); e1 and e2 are the columns east of i
// (wrapped at the end).
// Indices are std::size_t: with 32-bit ones the compiler has to allow for i - 1 wrapping around,
// cannot treat the neighbours as contiguous and gathers them one by one instead of vectorising.
[[gnu::always_inline]] inline double row_term(const RowInputs& in, const double* w, std::size_t i,
                                              std::size_t e1, std::size_t e2) {
  const double pi = in.p[i];
  return w[0] * in.n[i] + w[1] * in.n[i - 1] + w[2] * in.n[e1] + w[3] * in.n[e2] +
         w[4] * in.n[i - 2] + w[5] * in.nn[i] + w[6] * in.u[i] + w[7] * in.u[i - 1] +
         w[8] * in.b1[i] + w[9] * in.b2[i] + w[10] * (pi - in.p[i - 1]) + w[11] * (pi - in.pn[i]);
}

// The row-independent part of the accumulator for columns [first, n2) of an interior row
// (grid_decoder.cpp).
void row_part(const RowInputs& in, const SplitWeights& sw, uint32_t first, uint32_t n2,
              double* out);

// The current row's last five values (W1 .. W5) and the accumulator they complete.
struct Recent {
  int64_t w1, w2, w3, w4, w5;
  Recent(const int32_t* out, uint32_t i2)
      : w1(out[i2 - 1]), w2(out[i2 - 2]), w3(out[i2 - 3]), w4(out[i2 - 4]), w5(out[i2 - 5]) {}
  // Takes a value already checked to be in the int32 range.
  int32_t push(int64_t v) {
    w5 = w4;
    w4 = w3;
    w3 = w2;
    w2 = w1;
    w1 = v;
    return static_cast<int32_t>(v);
  }
  // The accumulator of interior_acc<false>, from the row part of this column.
  int64_t acc(double part, const SplitWeights& sw) const {
    return static_cast<int64_t>(part) + sw.w2 * w2 + sw.w3 * w3 + sw.w45 * (w4 + w5) - sw.s1 * w1;
  }
  int64_t centred(double part, const SplitWeights& sw) const {
    return centred_prediction(w1, acc(part, sw));
  }
};

// ---- box means (predictor.cpp) --------------------------------------------------------------

// 5 x 5 box means of one filled slice (rows clamped at the edges, columns periodic):
// floor(sum * 2621 / 2^16), computed in double, where every step is exact (|sum| < 2^36).
// `out_d`, when given, receives the same as doubles.
void box_means(const int32_t* s, uint32_t n1, uint32_t n2, int32_t* __restrict out,
               double* __restrict tmp, double* __restrict out_d = nullptr);

// A decoded slice with every cell that is not valid replaced by the nearest valid cell west of
// it in its row, or by the row's first valid cell where there is none; a row without valid
// cells repeats the row above as replaced (or keeps its fills, in the first row). Extended box
// means (kExtendedBoxes) average this: the slice is complete by then, so the replacement may
// look east, and near the horizon it stays close to the values where the causal fills cannot.
void extend_rows(const int32_t* s, const uint8_t* st, uint32_t n1, uint32_t n2,
                 int32_t* __restrict out);

}  // namespace gonio::store::codec
