// Compact encodings of tables and scattered samples (see codec.hpp and docs/store-format.md).
//
// Tables: each channel is quantised (in the log domain, or in quarter steps of each cell's own
// sigma), then a 3D integer grid (slices x rows x periodic columns) is coded by a per-slice
// least-squares linear predictor over causal neighbours, smoothed boxes of the two previous
// slices and the previous channel's local steps, with residuals entropy-coded by rANS in contexts
// chosen from the neighbouring residual magnitudes (and, for smooth data, the prediction's
// fractional part). Validity (valid / invalid / zero) is coded first by an adaptive binary range
// coder; invalid cells are filled deterministically so the predictor always sees values. Sigma is
// either its own grid or predicted from the decoded values and corrected where it drifts.
#include "gonio/store/codec.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>

#include "entropy.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/memory.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/store/store.hpp"

// Loops written without branches get an AVX2 copy, chosen at load time where the processor has
// it; the results are the same (integer and exactly rounded double arithmetic).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GONIO_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define GONIO_VECTOR_CLONES
#endif

namespace gonio {

using namespace store_detail;

namespace {

constexpr uint32_t kMagicIso = 0x4F534947;      // "GISO"
constexpr uint32_t kMagicAniso = 0x494E4147;    // "GANI"
constexpr uint32_t kMagicSamples = 0x504D5347;  // "GSMP"
constexpr uint8_t kCodecVersion = 5;
// Sample payloads have kept their layout since codec 1 and still carry version 3, so readers of
// store format 1.2 read the samples of newer files.
constexpr uint8_t kSampleCodecVersion = 3;
constexpr uint8_t kOldestTableCodec = 3;  // the oldest table payloads this reader decodes

constexpr int kNeighbourTaps = 10;                // W2 .. UW as differences from W1
constexpr int kSpatialTaps = kNeighbourTaps + 3;  // + W4 + W5, and the two previous slices' boxes
constexpr int kTaps = kSpatialTaps + 2;           // + two from the previous channel
constexpr int kWeightShift = 12;
// Table payloads' rANS probabilities are scaled to 2^14 (sample payloads keep 2^12): finer
// probabilities for the very skewed residuals of smooth tables.
constexpr int kTableProbBits = 14;
// A slice's predictor is fitted on about this many cells (a regular subsample of larger slices):
// they fix 15 weights as well as all the cells do, at a fraction of the encoding time.
constexpr std::size_t kTrainingCells = 3000;
// Row-varying weights (three times as many) are fitted on more.
constexpr std::size_t kVaryingTrainingCells = 6000;
// Residual contexts: 0..15 activity ("centred" residual model), 16 edge cells, then 64 for the
// "fraction" model: activity (16) x the prediction's fractional part (4).
constexpr int kEdgeContext = 16;
constexpr int kFractionContexts = 17;
constexpr int kResidualContexts = kFractionContexts + 16 * 4;
// How a channel's interior residuals are formed: against the rounded prediction with activity
// contexts, or against the prediction's floor with its fractional part in the context (much
// better for smooth data, whose residuals are mostly below one step).
constexpr uint8_t kCentred = 0, kFraction = 1;
// Added to a channel's residual model when its edge cells use the smoothed edge predictor.
constexpr uint8_t kSmoothedEdges = 2;
// Codec 5: with kSmoothedEdges, the edge predictor averages over several neighbours (anchored).
constexpr uint8_t kAnchoredEdges = 8;
constexpr uint8_t kExtendedBoxes = 4;  // codec 4: box means over rows extended (extend_rows)
// Per-slice predictor modes: plain, scaled (neighbours in the cell's sigma units), and (codec 5)
// plain with weights varying along the slice's rows.
constexpr uint8_t kPlainMode = 0, kScaledMode = 1, kVaryingMode = 2;
// Predictor table contexts: 0 residual model, 1 slice mode, 2 + k tap k's change; codec 5 adds
// the changes of the row-varying parts (2 + kTaps + k, 2 + 2 kTaps + k).
constexpr int kWeightContexts = 2 + kTaps;
constexpr int kVaryingWeightContexts = 2 + 3 * kTaps;
// The encoder's estimate of the extra bits a row-varying slice's weights cost.
constexpr double kVaryingWeightBits = 2 * kTaps * 10;
// Box features: 5 x 5 sums of a previous slice, brought to about one cell's scale (the "box
// mean", which stays within the int32 range of the cells it sums).
constexpr int64_t kBoxScale = 2621, kBoxShift = 16;  // 2621 / 2^16 ~ 1 / 25
constexpr int kMaskContexts = 27;
constexpr uint8_t kValid = 0, kInvalid = 1, kZero = 2;
// How a grid gets a channel's validity states.
constexpr uint8_t kMaskCoded = 0, kMaskAsPrevious = 1, kMaskKnown = 2;

// Largest cells x channels a payload of `bytes` may describe: every cell of the first channel's
// validity mask costs at least ~0.02 bit, so anything beyond this is a forged size.
std::size_t max_cells_for(std::size_t bytes) {
  return bytes * 400 + (std::size_t{1} << 23);
}

struct ActivityContexts {
  std::array<uint8_t, 5 * 255 / 2 + 1> ctx{};
  ActivityContexts() {
    for (std::size_t a = 0; a < ctx.size(); ++a)
      ctx[a] = static_cast<uint8_t>(std::min(15, static_cast<int>(2.0 * std::log2(1.0 + a))));
  }
};
const ActivityContexts kActivity;

struct GridDims {
  uint32_t n0 = 0, n1 = 0, n2 = 0;
  std::size_t slice() const { return static_cast<std::size_t>(n1) * n2; }
  std::size_t cells() const { return slice() * n0; }
};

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

// 5 x 5 box means of one filled slice (rows clamped at the edges, columns periodic):
// floor(sum * 2621 / 2^16), computed in double, where every step is exact (|sum| < 2^36).
GONIO_VECTOR_CLONES
void box_means(const int32_t* s, uint32_t n1, uint32_t n2, int32_t* __restrict out,
               double* __restrict tmp, double* __restrict out_d = nullptr) {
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

// Whether every state of a row is kValid, as an OR of the states (kValid is 0): this form
// vectorises, a loop over booleans does not.
inline bool all_valid(const uint8_t* sr, std::size_t n) {
  uint8_t any = 0;
  for (std::size_t i = 0; i < n; ++i) any |= sr[i];
  return any == kValid;
}

// A decoded slice with every cell that is not valid replaced by the nearest valid cell west of
// it in its row, or by the row's first valid cell where there is none; a row without valid
// cells repeats the row above as replaced (or keeps its fills, in the first row). The box
// means of codec 4 average this: the slice is complete by then, so the replacement may look east,
// and near the horizon it stays close to the values where the causal fills cannot.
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

struct Scale {
  const int32_t* e = nullptr;  // the channel's sigma exponents, same layout as the values
  const RatioTable* ratio = nullptr;
  const int32_t* prev = nullptr;  // the previous channel's filled grid, or nullptr
};

inline int64_t rescale(int64_t v, int32_t ev, int32_t e0, const RatioTable& r) {
  const int d = std::clamp(ev - e0, -kMaxShift, kMaxShift);
  return (v * r[d + kMaxShift] + (int64_t{1} << (kRatioBits - 1))) >> kRatioBits;
}

// ---- row-varying weights (codec 5) ----------------------------------------------------------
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
  for (int k = 0; k < kNeighbourTaps; ++k) f[k] = v[k + 1] - v[0];
  if constexpr (kScaled) {
    // Neighbours in other units: only the rescaled ten.
    f[kNeighbourTaps] = f[kNeighbourTaps + 1] = f[kNeighbourTaps + 2] = 0;
  } else {
    // Further west (W4, W5; W3 stands in near the first columns), and the smoothed previous two
    // slices: averages of noisy neighbours predict with less noise than single cells.
    const int64_t w4 = w.r[i2 >= 4 ? i2 - 4 : i2 - 3], w5 = w.r[i2 >= 5 ? i2 - 5 : i2 - 3];
    f[kNeighbourTaps] = w4 + w5 - 2 * v[0];
    f[kNeighbourTaps + 1] = box_feature(w.b1, i2, v[0]);
    f[kNeighbourTaps + 2] = box_feature(w.b2, i2, v[0]);
  }
  // The previous channel's own steps west and north at this cell (channels share shapes).
  if (pw) {
    f[kSpatialTaps] = int64_t{pw->r[i2]} - pw->r[i2 - 1];
    f[kSpatialTaps + 1] = int64_t{pw->r[i2]} - pw->n[i2];
  } else {
    f[kSpatialTaps] = f[kSpatialTaps + 1] = 0;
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

template <bool kScaled>
inline int64_t interior_prediction(const Rows& w, uint32_t i2, uint32_t n2, const int16_t* wt,
                                   const Rows* ew = nullptr, int32_t e0 = 0,
                                   const RatioTable* ratio = nullptr, const Rows* pw = nullptr) {
  int64_t w1;
  const int64_t acc = interior_acc<kScaled>(w, i2, n2, wt, w1, ew, e0, ratio, pw);
  return w1 + ((acc + (1 << (kWeightShift - 1))) >> kWeightShift);
}

// The fraction model: the floor of the prediction and the context from its fractional part.
inline int64_t fraction_base(int64_t w1, int64_t acc) {
  return w1 + (acc >> kWeightShift);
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
// Codec 5 (`anchored`) averages the offsets from the box means over every decoded neighbour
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

// The value a cell that is not valid holds for its neighbours' predictions. Codec 4 takes the
// north neighbour first: where a row's run of valid cells starts, the cells west of it would
// otherwise repeat a value from the far side of the gap, hundreds of steps off near the horizon,
// and mislead every tap that reaches them. Codec 3 took the west neighbour first.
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

// ---- grid encoder ---------------------------------------------------------------------------

// A slice's training cells for the predictor fit: a regular subsample of about `wanted` interior
// cells whose neighbourhood holds real values; per cell its features, target and row.
struct TrainingSet {
  Eigen::MatrixXd x;  // cells x kTaps
  Eigen::VectorXd t;
  std::vector<uint32_t> row;
};

TrainingSet training_set(const int32_t* q, const uint8_t* st, const GridDims& g, uint32_t i0,
                         const Scale& sc, const SliceBoxes& bx, std::size_t wanted) {
  std::vector<std::array<double, kTaps>> xs;
  std::vector<double> ts;
  std::vector<uint32_t> rows;
  const std::size_t base = i0 * g.slice();
  const uint32_t stride = static_cast<uint32_t>(std::max<std::size_t>(1, g.slice() / wanted));
  for (uint32_t i1 = 2; i1 < g.n1; ++i1) {
    const Rows w = rows_at(q, g, i0, i1, bx);
    const uint8_t* sr = st + base + static_cast<std::size_t>(i1) * g.n2;
    for (uint32_t i2 = 3; i2 < g.n2; ++i2) {
      if (sr[i2] != kValid || (i1 * 3 + i2) % stride != 0) continue;
      // Train only where the neighbourhood holds real values.
      const uint8_t* sn = sr - g.n2;
      const uint32_t e1 = (i2 + 1) % g.n2, e2 = (i2 + 2) % g.n2;
      // W4 and W5 as well: the fit is least squares, and a few cells whose taps reach far-off
      // fills pull every weight.
      const uint8_t w45 = i2 >= 5 ? sr[i2 - 4] | sr[i2 - 5] : (i2 >= 4 ? sr[i2 - 4] : 0);
      if (sr[i2 - 1] | sr[i2 - 2] | sr[i2 - 3] | w45 | sn[i2] | sn[i2 - 1] | sn[i2 - 2] | sn[e1] |
          sn[e2] | (sn - g.n2)[i2])
        continue;
      int64_t f[kTaps];
      int64_t w1;
      const Rows pw = sc.prev ? rows_at(sc.prev, g, i0, i1) : Rows{};
      const Rows* pp = sc.prev ? &pw : nullptr;
      if (sc.e) {
        const Rows ew = rows_at(sc.e, g, i0, i1);
        w1 = interior_features<true>(w, i2, g.n2, f, &ew, ew.r[i2], sc.ratio, pp);
      } else {
        w1 = interior_features<false>(w, i2, g.n2, f, nullptr, 0, nullptr, pp);
      }
      std::array<double, kTaps> x;
      for (int k = 0; k < kTaps; ++k) x[k] = static_cast<double>(f[k]);
      xs.push_back(x);
      ts.push_back(static_cast<double>(int64_t{w.r[i2]} - w1));
      rows.push_back(i1);
    }
  }
  TrainingSet out;
  out.x.resize(static_cast<Eigen::Index>(xs.size()), kTaps);
  out.t.resize(static_cast<Eigen::Index>(xs.size()));
  for (std::size_t k = 0; k < xs.size(); ++k) {
    for (int j = 0; j < kTaps; ++j) out.x(static_cast<Eigen::Index>(k), j) = xs[k][j];
    out.t[static_cast<Eigen::Index>(k)] = ts[k];
  }
  out.row = std::move(rows);
  return out;
}

// Weighted least squares, in three passes: the later ones down-weight the training cells the
// previous fit predicts badly (Cauchy weights), so a few sharp features do not make the
// predictor amplify the noise everywhere else. A tiny ridge keeps unused taps at zero.
Eigen::VectorXd robust_fit(const Eigen::MatrixXd& x, const Eigen::VectorXd& t) {
  const Eigen::Index n = x.rows(), p = x.cols();
  Eigen::VectorXd wgt = Eigen::VectorXd::Ones(n);
  Eigen::VectorXd sol = Eigen::VectorXd::Zero(p);
  for (int pass = 0; pass < 3; ++pass) {
    const Eigen::VectorXd root = wgt.cwiseSqrt();
    const Eigen::MatrixXd xw = x.array().colwise() * root.array();
    Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(p, p);
    ata.selfadjointView<Eigen::Lower>().rankUpdate(xw.transpose());
    ata = ata.selfadjointView<Eigen::Lower>();
    const Eigen::VectorXd atb = xw.transpose() * (t.array() * root.array()).matrix();
    const double ridge = 1e-6 * ata.trace() / static_cast<double>(p) + 1e-9;
    ata.diagonal().array() += ridge;
    sol = ata.ldlt().solve(atb);
    if (pass == 2 || !sol.allFinite()) break;
    const Eigen::VectorXd err = (t - x * sol).cwiseAbs();
    std::vector<double> tmp(err.data(), err.data() + n);
    std::nth_element(tmp.begin(), tmp.begin() + n / 2, tmp.end());
    const double scale = 2.0 * (1.4826 * tmp[static_cast<std::size_t>(n / 2)] + 0.5);
    wgt = (1.0 + (err / scale).array().square()).inverse().matrix();
  }
  return sol;
}

int16_t quantised_weight(double w) {
  const double v = std::isfinite(w) ? w * (1 << kWeightShift) : 0.0;
  return static_cast<int16_t>(
      std::clamp<double>(static_cast<double>(std::llround(v)), -32767, 32767));
}

// A slice's constant weights, fitted on about kTrainingCells cells.
SliceWeights fit_weights(const int32_t* q, const uint8_t* st, const GridDims& g, uint32_t i0,
                         const Scale& sc, const SliceBoxes& bx) {
  SliceWeights out;
  out.mode = sc.e ? kScaledMode : kPlainMode;
  const TrainingSet ts = training_set(q, st, g, i0, sc, bx, kTrainingCells);
  if (ts.x.rows() < 4 * kTaps) {
    out.a[1] = 1 << kWeightShift;  // plane predictor W + N - NW
    out.a[2] = -(1 << kWeightShift);
    return out;
  }
  const Eigen::VectorXd sol = robust_fit(ts.x, ts.t);
  for (int k = 0; k < kTaps; ++k) out.a[k] = quantised_weight(sol[k]);
  return out;
}

// A slice's row-varying plain weights (kVaryingMode), fitted on about kVaryingTrainingCells
// cells; nothing when the slice has too few or a row's weights would leave the int16 range.
std::optional<SliceWeights> fit_varying_weights(const int32_t* q, const uint8_t* st,
                                                const GridDims& g, uint32_t i0, const Scale& sc,
                                                const SliceBoxes& bx) {
  const Scale plain{nullptr, nullptr, sc.prev};
  const TrainingSet ts = training_set(q, st, g, i0, plain, bx, kVaryingTrainingCells);
  if (ts.x.rows() < 12 * kTaps) return std::nullopt;
  Eigen::MatrixXd x(ts.x.rows(), 3 * kTaps);
  for (Eigen::Index k = 0; k < ts.x.rows(); ++k) {
    const RowBasis rb = row_basis(ts.row[static_cast<std::size_t>(k)], g.n1);
    const double u = std::ldexp(static_cast<double>(rb.u), -kRowBasisShift);
    const double v = std::ldexp(static_cast<double>(rb.v), -kRowBasisShift);
    for (int j = 0; j < kTaps; ++j) {
      x(k, j) = ts.x(k, j);
      x(k, kTaps + j) = ts.x(k, j) * u;
      x(k, 2 * kTaps + j) = ts.x(k, j) * v;
    }
  }
  const Eigen::VectorXd sol = robust_fit(x, ts.t);
  SliceWeights out;
  out.mode = kVaryingMode;
  for (int k = 0; k < kTaps; ++k) {
    out.a[k] = quantised_weight(sol[k]);
    out.b[k] = quantised_weight(sol[kTaps + k]);
    out.c[k] = quantised_weight(sol[2 * kTaps + k]);
  }
  int16_t w[kTaps];
  for (uint32_t i1 = 0; i1 < g.n1; ++i1)
    if (!row_weights(out, i1, g.n1, w)) return std::nullopt;
  return out;
}

// A proxy of the bits a slice's interior residuals cost with weights `sw` (`sc.e` for the
// scaled mode).
double slice_cost(const int32_t* q, const uint8_t* st, const GridDims& g, uint32_t i0,
                  const SliceWeights& sw, const Scale& sc, const SliceBoxes& bx) {
  double cost = 0;
  int16_t wt[kTaps] = {};
  for (uint32_t i1 = 2; i1 < g.n1; ++i1) {
    row_weights(sw, i1, g.n1, wt);
    const Rows rw = rows_at(q, g, i0, i1, bx);
    const uint8_t* sr = st + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
    for (uint32_t i2 = 3; i2 < g.n2; ++i2) {
      if (sr[i2] != kValid) continue;
      int64_t pred;
      const Rows pw = sc.prev ? rows_at(sc.prev, g, i0, i1) : Rows{};
      const Rows* pp = sc.prev ? &pw : nullptr;
      if (sc.e) {
        const Rows ew = rows_at(sc.e, g, i0, i1);
        pred = interior_prediction<true>(rw, i2, g.n2, wt, &ew, ew.r[i2], sc.ratio, pp);
      } else {
        pred = interior_prediction<false>(rw, i2, g.n2, wt, nullptr, 0, nullptr, pp);
      }
      cost += std::log2(1.0 + static_cast<double>(std::abs(rw.r[i2] - pred)));
    }
  }
  return cost;
}

// Fills the cells that are not valid so that the predictor always sees values (the decoder
// fills identically, in the same scan order).
void fill_cells(int32_t* qc, const uint8_t* st, const GridDims& g) {
  std::size_t idx = 0;
  for (uint32_t i0 = 0; i0 < g.n0; ++i0)
    for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
      const Rows rw = rows_at(qc, g, i0, i1);
      for (uint32_t i2 = 0; i2 < g.n2; ++i2, ++idx)
        if (st[idx] != kValid) qc[idx] = fill_value(rw, i1, i2, true);
    }
}

// One channel of a grid coded against the box means `boxes` (one slice after another): the
// per-slice weights and modes, each cell's residual and context under the cheaper residual
// model, and the channel's flags (residual model, edge predictor).
struct CodedChannel {
  double bits = std::numeric_limits<double>::infinity();  // estimated cost of the residuals
  uint8_t flags = 0;
  std::vector<SliceWeights> slice_weights;
  std::vector<uint8_t> ctx;
  std::vector<int64_t> res;
};

// `sc`: the neighbours' units (sigma-units grids) and the previous channel's grid.
CodedChannel code_channel(const GridDims& g, const int32_t* qc, const uint8_t* st,
                          const int32_t* boxes, const Scale& sc, bool allow_varying) {
  const int32_t* prev = sc.prev;
  const Scale plain{nullptr, nullptr, prev};
  const auto boxes_for = [&](uint32_t i0) {
    SliceBoxes bx;
    if (i0 >= 1) bx.b1 = boxes + (i0 - 1) * g.slice();
    if (i0 >= 2) bx.b2 = boxes + (i0 - 2) * g.slice();
    return bx;
  };
  // Both residual models for every valid cell; the cheaper one is coded.
  std::vector<uint8_t> ctx_of[2];
  std::vector<int64_t> res_of[2];
  std::vector<std::array<uint64_t, kAlphabet>> hist[2];
  double bits[2] = {0, 0};
  std::vector<uint8_t> rm[2] = {std::vector<uint8_t>(g.slice()), std::vector<uint8_t>(g.slice())};
  for (int m = 0; m < 2; ++m) {
    hist[m].assign(kResidualContexts, {});
    ctx_of[m].reserve(g.cells());
    res_of[m].reserve(g.cells());
  }
  const auto record = [&](int m, int ctx, int64_t r) {
    const SymbolCode sym = symbol_of(zigzag(r));
    ctx_of[m].push_back(static_cast<uint8_t>(ctx));
    res_of[m].push_back(r);
    hist[m][ctx][sym.symbol]++;
    bits[m] += sym.nbits;
  };
  // The edge predictor, whichever costs least: plane (smooth data), smoothed from one neighbour,
  // or smoothed and anchored on several (noisy data).
  double edge_cost[3] = {0, 0, 0};
  for (uint32_t i0 = 1; i0 < g.n0; ++i0)
    for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
      const Rows rw = rows_at(qc, g, i0, i1, boxes_for(i0));
      const uint8_t* sr = st + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
      for (uint32_t i2 = 0; i2 < g.n2 && !interior(i1, i2); ++i2) {
        if (sr[i2] != kValid) continue;
        for (int m = 0; m < 3; ++m)
          edge_cost[m] +=
              std::log2(1.0 + static_cast<double>(std::abs(
                                  rw.r[i2] - edge_prediction(rw, i1, i2, g.n2, m >= 1, m == 2))));
      }
    }
  const int edge_kind = static_cast<int>(std::min_element(edge_cost, edge_cost + 3) - edge_cost);
  const bool smoothed_edges = edge_kind >= 1, anchored_edges = edge_kind == 2;
  std::vector<SliceWeights> slice_weights;
  double weight_bits = 0;  // the row-varying parts' estimated extra cost
  for (uint32_t i0 = 0; i0 < g.n0; ++i0) {
    const SliceBoxes bx = boxes_for(i0);
    // Sigma-units grids: each slice predicts either from the neighbours' integers as they are
    // (best where the value / sigma ratio is smooth) or from the neighbours brought to the
    // cell's own units (best where the values are smooth). Plain weights may also vary along
    // the rows, for the cost of their two extra parts. The encoder keeps the cheapest.
    SliceWeights sw = fit_weights(qc, st, g, i0, plain, bx);
    double cost = slice_cost(qc, st, g, i0, sw, plain, bx);
    if (sc.e) {
      const SliceWeights ws = fit_weights(qc, st, g, i0, sc, bx);
      const double c = slice_cost(qc, st, g, i0, ws, sc, bx);
      if (c < cost) {
        sw = ws;
        cost = c;
      }
    }
    if (const auto wv = allow_varying ? fit_varying_weights(qc, st, g, i0, sc, bx) : std::nullopt) {
      const double c = slice_cost(qc, st, g, i0, *wv, plain, bx) + kVaryingWeightBits;
      if (c < cost) {
        sw = *wv;
        weight_bits += kVaryingWeightBits;
      }
    }
    slice_weights.push_back(sw);
    const bool scaled = sw.mode == kScaledMode;
    int16_t wt[kTaps] = {};
    for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
      row_weights(sw, i1, g.n1, wt);
      const Rows rw = rows_at(qc, g, i0, i1, bx);
      const Rows pw = prev ? rows_at(prev, g, i0, i1) : Rows{};
      const Rows* pp = prev ? &pw : nullptr;
      const std::size_t row = i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
      uint8_t* rmr[2] = {rm[0].data() + static_cast<std::size_t>(i1) * g.n2,
                         rm[1].data() + static_cast<std::size_t>(i1) * g.n2};
      for (uint32_t i2 = 0; i2 < g.n2; ++i2) {
        if (st[row + i2] != kValid) {
          rmr[0][i2] = rmr[1][i2] = 0;
          continue;
        }
        if (!interior(i1, i2)) {
          const int64_t r =
              int64_t{rw.r[i2]} - edge_prediction(rw, i1, i2, g.n2, smoothed_edges, anchored_edges);
          for (int m = 0; m < 2; ++m) {
            record(m, kEdgeContext, r);
            rmr[m][i2] = magnitude(r);
          }
          continue;
        }
        int64_t w1, acc;
        if (scaled) {
          const Rows ew = rows_at(sc.e, g, i0, i1);
          acc = interior_acc<true>(rw, i2, g.n2, wt, w1, &ew, ew.r[i2], sc.ratio, pp);
        } else {
          acc = interior_acc<false>(rw, i2, g.n2, wt, w1, nullptr, 0, nullptr, pp);
        }
        const int64_t v = rw.r[i2];
        const int64_t rc = v - (w1 + ((acc + (1 << (kWeightShift - 1))) >> kWeightShift));
        record(kCentred, residual_context(rmr[kCentred], i1, i2, g.n2), rc);
        rmr[kCentred][i2] = magnitude(rc);
        const int64_t rf = v - fraction_base(w1, acc);
        record(kFraction, fraction_context(residual_context(rmr[kFraction], i1, i2, g.n2), acc),
               rf);
        rmr[kFraction][i2] = magnitude(rf);
      }
    }
  }
  for (int m = 0; m < 2; ++m)
    for (const auto& h : hist[m]) {
      uint64_t total = 0;
      for (auto n : h) total += n;
      for (auto n : h)
        if (n) bits[m] += static_cast<double>(n) * std::log2(static_cast<double>(total) / n);
    }
  // The fraction model decodes cell after cell (slower): only where it saves noticeably.
  const uint8_t model = bits[kFraction] < 0.98 * bits[kCentred] ? kFraction : kCentred;
  CodedChannel out;
  out.bits = bits[model] + weight_bits;
  out.flags = static_cast<uint8_t>(model | (smoothed_edges ? kSmoothedEdges : 0) |
                                   (anchored_edges ? kAnchoredEdges : 0));
  out.slice_weights = std::move(slice_weights);
  out.ctx = std::move(ctx_of[model]);
  out.res = std::move(res_of[model]);
  return out;
}

// `exps` (optional): per channel, the filled sigma exponent grid of a sigma-units value grid.
// `row_varying`: whether slices may take row-varying weights (their fits cost most of the
// encoding time, so the encoder leaves them out of the sigma-units trials it discards).
std::vector<uint8_t> encode_grid(const GridDims& g, std::vector<std::vector<int32_t>> q,
                                 const std::vector<std::vector<uint8_t>>& state,
                                 std::vector<std::vector<int32_t>> exps = {},
                                 const RatioTable* ratio = nullptr,
                                 const std::vector<std::vector<uint8_t>>* known = nullptr,
                                 bool row_varying = true) {
  const std::size_t nc = q.size();
  ByteWriter w;
  w.u32(g.n0);
  w.u32(g.n1);
  w.u32(g.n2);
  w.u32(static_cast<uint32_t>(nc));

  // Validity masks.
  BinEncoder mask;
  std::vector<uint8_t> flags(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    flags[c] = known && state[c] == (*known)[c]    ? kMaskKnown
               : c > 0 && state[c] == state[c - 1] ? kMaskAsPrevious
                                                   : kMaskCoded;
    w.u8(flags[c]);
  }
  for (std::size_t c = 0; c < nc; ++c) {
    if (flags[c] != kMaskCoded) continue;
    std::vector<std::array<uint16_t, 2>> probs(kMaskContexts, {1024, 1024});
    // Rows after a slice's first say first whether they repeat the row above (most rows of a
    // measured table do), in a context of the previous row's answer; those code no cells.
    std::array<uint16_t, 2> row_probs = {1024, 1024};
    int last_same = 0;
    const uint8_t* st = state[c].data();
    std::size_t idx = 0;
    for (uint32_t i0 = 0; i0 < g.n0; ++i0)
      for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
        if (i1 >= 1) {
          const bool same = std::equal(st + idx, st + idx + g.n2, st + idx - g.n2);
          mask.put(row_probs[last_same], same ? 1 : 0);
          last_same = same ? 1 : 0;
          if (same) {
            idx += g.n2;
            continue;
          }
        }
        for (uint32_t i2 = 0; i2 < g.n2; ++i2, ++idx) {
          auto& p = probs[mask_context(st, g, i0, i1, i2)];
          mask.put(p[0], st[idx] != kValid);
          if (st[idx] != kValid) mask.put(p[1], st[idx] == kZero);
        }
      }
  }
  w.block(mask.finish());

  // Fill invalid cells, fit the per-slice predictors, code residuals.
  // The predictor table: each slice's mode and weights as changes from the previous slice's.
  SliceWeights last;  // the previous slice's weights, and the last row-varying parts
  IntEncoder res(kResidualContexts, kTableProbBits);
  // Every channel filled first: each then codes against the previous one's filled grid, so the
  // channels are independent and code in parallel; their streams are written in order after.
  for (std::size_t c = 0; c < nc; ++c) {
    fill_cells(q[c].data(), state[c].data(), g);
    if (!exps.empty()) fill_cells(exps[c].data(), state[c].data(), g);
  }
  std::vector<CodedChannel> coded(nc);
  const auto code = [&](std::size_t c) {
    const int32_t* qc = q[c].data();
    const uint8_t* st = state[c].data();
    const int32_t* prev = c > 0 ? q[c - 1].data() : nullptr;
    const Scale sc =
        exps.empty() ? Scale{nullptr, nullptr, prev} : Scale{exps[c].data(), ratio, prev};
    std::vector<int32_t> boxes(g.cells());
    std::vector<double> box_tmp(g.slice());
    std::vector<int32_t> extended(g.slice());
    // Box means over the slices as they decode (the causal fills) or over rows extended to the
    // nearest valid cell: the second is better near the horizon on most tables, not all. The
    // encoder codes the channel both ways with constant weights and keeps the cheaper, then
    // tries that way again with row-varying weights allowed (their fits are the costly part).
    const auto form_boxes = [&](bool extend) {
      for (uint32_t i0 = 0; i0 < g.n0; ++i0) {
        const int32_t* slice = qc + i0 * g.slice();
        if (extend) {
          extend_rows(slice, st + i0 * g.slice(), g.n1, g.n2, extended.data());
          slice = extended.data();
        }
        box_means(slice, g.n1, g.n2, boxes.data() + i0 * g.slice(), box_tmp.data());
      }
    };
    CodedChannel best;
    bool best_extend = false;
    for (const bool extend : {false, true}) {
      form_boxes(extend);
      CodedChannel trial = code_channel(g, qc, st, boxes.data(), sc, false);
      if (trial.bits >= best.bits) continue;
      best = std::move(trial);
      best_extend = extend;
    }
    if (row_varying) {
      form_boxes(best_extend);
      CodedChannel varying = code_channel(g, qc, st, boxes.data(), sc, true);
      if (varying.bits < best.bits) best = std::move(varying);
    }
    if (best_extend) best.flags |= kExtendedBoxes;
    coded[c] = std::move(best);
  };
  parallel_for(nc, resolve_threads(0), code);
  // The row-varying contexts only when a slice uses them (each empty one costs a few bytes).
  bool any_varying = false;
  for (const CodedChannel& cc : coded)
    for (const SliceWeights& sw : cc.slice_weights) any_varying |= sw.mode == kVaryingMode;
  IntEncoder weights(any_varying ? kVaryingWeightContexts : kWeightContexts, kTableProbBits);
  for (const CodedChannel& best : coded) {
    weights.put(0, best.flags);
    for (const SliceWeights& sw : best.slice_weights) {
      weights.put(1, sw.mode);
      for (int t = 0; t < kTaps; ++t) weights.put_signed(2 + t, int64_t{sw.a[t]} - last.a[t]);
      last.a = sw.a;
      if (sw.mode != kVaryingMode) continue;
      for (int t = 0; t < kTaps; ++t) {
        weights.put_signed(2 + kTaps + t, int64_t{sw.b[t]} - last.b[t]);
        weights.put_signed(2 + 2 * kTaps + t, int64_t{sw.c[t]} - last.c[t]);
      }
      last.b = sw.b;
      last.c = sw.c;
    }
    for (std::size_t k = 0; k < best.ctx.size(); ++k) res.put_signed(best.ctx[k], best.res[k]);
  }
  w.block(weights.finish());
  w.block(res.finish());
  return std::move(w.data());
}

// ---- fast interior prediction (decoder) -----------------------------------------------------
// The plain predictor is linear, so its accumulator splits into the taps that do not depend on
// the current row, summed for a whole row at once (vectorised), and the current row's own taps,
// added cell after cell. Integer arithmetic is associative, so both give the same accumulator
// as interior_acc; the row sums are exact in double (|terms| < 2^47, at most 12 of them).

// Row-independent weights in the order of row_sums' inputs, and the current row's.
struct SplitWeights {
  double w[12];             // N, NW, NE, NE2, NW2, NN, U, UW, B1, B2, P - P_W, P - P_N
  int64_t w2, w3, w45, s1;  // W2, W3, W4 + W5, and W1 (taken with a minus sign)
};

SplitWeights split_weights(const int16_t* wt, const SliceBoxes& bx) {
  SplitWeights sw{};
  const int rowk[8] = {1, 2, 3, 4, 5, 6, 8, 9};
  for (int k = 0; k < 8; ++k) sw.w[k] = wt[rowk[k]];
  sw.w[8] = bx.b1 ? wt[kNeighbourTaps + 1] : 0;
  sw.w[9] = bx.b2 ? wt[kNeighbourTaps + 2] : 0;
  sw.w[10] = wt[kSpatialTaps];
  sw.w[11] = wt[kSpatialTaps + 1];
  sw.w2 = wt[0];
  sw.w3 = wt[7];
  sw.w45 = wt[kNeighbourTaps];
  int64_t s1 = 0;
  for (int k = 0; k < kNeighbourTaps; ++k) s1 += wt[k];
  s1 += 2 * int64_t{wt[kNeighbourTaps]};
  if (bx.b1) s1 += wt[kNeighbourTaps + 1];
  if (bx.b2) s1 += wt[kNeighbourTaps + 2];
  sw.s1 = s1;
  return sw;
}

// Rows the row sums read: the channel's own rows and box means as doubles (converted once per
// row), the previous channel's as integers; absent ones point at a row of zeros.
struct RowInputs {
  const double *n, *nn, *u, *b1, *b2;
  const int32_t *p, *pn;
};

// One column's row-independent sum; e1 and e2 are the columns east of i (wrapped at the end).
// Indices are std::size_t: with 32-bit ones the compiler has to allow for i - 1 wrapping around,
// cannot treat the neighbours as contiguous and gathers them one by one instead of vectorising.
[[gnu::always_inline]] inline double row_term(const RowInputs& in, const double* w, std::size_t i,
                                              std::size_t e1, std::size_t e2) {
  const double pi = in.p[i];
  return w[0] * in.n[i] + w[1] * in.n[i - 1] + w[2] * in.n[e1] + w[3] * in.n[e2] +
         w[4] * in.n[i - 2] + w[5] * in.nn[i] + w[6] * in.u[i] + w[7] * in.u[i - 1] +
         w[8] * in.b1[i] + w[9] * in.b2[i] + w[10] * (pi - in.p[i - 1]) + w[11] * (pi - in.pn[i]);
}

GONIO_VECTOR_CLONES
void row_sums(const RowInputs& in, const double* wp, uint32_t begin, uint32_t end,
              double* __restrict out) {
  const RowInputs local = in;
  double w[12];
  for (int k = 0; k < 12; ++k) w[k] = wp[k];
  for (std::size_t i = begin; i < end; ++i) out[i] = row_term(local, w, i, i + 1, i + 2);
}

// The row-independent part of the accumulator for columns [first, n2) of an interior row.
void row_part(const RowInputs& in, const SplitWeights& sw, uint32_t first, uint32_t n2,
              double* out) {
  // Columns whose north-east neighbours wrap around are summed one by one.
  const uint32_t vec_end = n2 >= first + 2 ? n2 - 2 : first;
  row_sums(in, sw.w, first, vec_end, out);
  for (uint32_t i = vec_end; i < n2; ++i) {
    const uint32_t e1 = i + 1 >= n2 ? i + 1 - n2 : i + 1;
    const uint32_t e2 = i + 2 >= n2 ? (i + 2 - n2) % n2 : i + 2;
    out[i] = row_term(in, sw.w, i, e1, e2);
  }
}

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
  int64_t acc(double part, const SplitWeights& sw) const {
    return static_cast<int64_t>(part) + sw.w2 * w2 + sw.w3 * w3 + sw.w45 * (w4 + w5) - sw.s1 * w1;
  }
};

// First column of the fast path: W5 exists from column 5 on.
constexpr uint32_t kFastFirst = 5;

// ---- grid decoder ---------------------------------------------------------------------------

// Decodes channel after channel into reused buffers and hands each to `sink(c, q, state)`.
// `exps`: the sigma exponent grids of a sigma-units value grid (refilled here as the encoder did).
// `known`: per channel, states the reader already has (the sigma grid's, for the value grid).
// `codec`: the payload's codec version; 4 and later fill north first and may extend box rows.
template <class Sink>
void decode_grid(std::span<const uint8_t> data, const GridDims& g, std::size_t nc, uint8_t codec,
                 Sink&& sink, std::vector<std::vector<int32_t>>* exps = nullptr,
                 const RatioTable* ratio = nullptr,
                 const std::vector<std::vector<uint8_t>>* known = nullptr) {
  const bool codec4 = codec >= 4;
  ByteReader r(data);
  if (r.u32() != g.n0 || r.u32() != g.n1 || r.u32() != g.n2 || r.u32() != nc)
    throw CorruptData("grid dimensions disagree with the table header");
  if (g.cells() * nc > max_cells_for(data.size()))
    throw CorruptData("grid size not justified by the data length");
  std::vector<uint8_t> same(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    same[c] = r.u8();
    if (same[c] > kMaskKnown || (c == 0 && same[c] == kMaskAsPrevious) ||
        (same[c] == kMaskKnown && (!known || (*known)[c].size() != g.cells())))
      throw CorruptData("bad mask flag");
  }
  // Every cell is written before it is read, so the buffers need no initialisation.
  // Two value buffers: channel c predicts from channel c - 1.
  std::unique_ptr<int32_t[]> qbuf[2] = {huge_page_buffer<int32_t>(g.cells()),
                                        nc > 1 ? huge_page_buffer<int32_t>(g.cells()) : nullptr};
  std::unique_ptr<uint8_t[]> sbuf = huge_page_buffer<uint8_t>(g.cells());
  BinDecoder mask(r.block());
  // Codec 5 predictor tables hold the row-varying contexts when some slice uses them.
  const auto weight_block = r.block();
  const bool varying_allowed =
      codec >= 5 && ByteReader(weight_block).varint() == uint64_t{kVaryingWeightContexts};
  IntDecoder wr(weight_block, varying_allowed ? kVaryingWeightContexts : kWeightContexts,
                kTableProbBits);
  SliceWeights slw;  // the current slice's weights (and the last row-varying parts)
  IntDecoder res(r.block(), kResidualContexts, kTableProbBits);
  std::vector<uint8_t> rm(g.slice());
  std::vector<int64_t> rrow(g.n2);
  std::vector<double> part(g.n2);
  const std::vector<int32_t> zeros(g.n2, 0);
  // Box means of the last two decoded slices (slice s at ring[s & 1]), and the same as doubles
  // with the channel's last two slices for the row sums.
  std::unique_ptr<int32_t[]> ring(new int32_t[2 * g.slice()]);
  std::unique_ptr<double[]> ring_d(new double[2 * g.slice()]);
  std::unique_ptr<double[]> qd(new double[2 * g.slice()]);
  const std::vector<double> zeros_d(g.n2, 0.0);
  std::unique_ptr<double[]> box_tmp(new double[g.slice()]);
  std::unique_ptr<int32_t[]> extended;  // allocated for the first channel that asks for it
  for (std::size_t c = 0; c < nc; ++c) {
    uint8_t* st = sbuf.get();
    if (same[c] == kMaskKnown) std::copy((*known)[c].begin(), (*known)[c].end(), st);
    if (same[c] == kMaskCoded) {
      std::array<std::array<uint16_t, 2>, kMaskContexts> probs;
      for (auto& p : probs) p = {1024, 1024};
      std::size_t idx = 0;
      const auto decode_state = [&](int ctx) {
        auto& p = probs[ctx];
        uint8_t v = kValid;
        if (mask.get(p[0])) v = mask.get(p[1]) ? kZero : kInvalid;
        st[idx] = v;
      };
      std::array<uint16_t, 2> row_probs = {1024, 1024};  // codec 4: rows as the row above
      int last_same = 0;
      for (uint32_t i0 = 0; i0 < g.n0; ++i0)
        for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
          if (codec4 && i1 >= 1) {
            last_same = mask.get(row_probs[last_same]);
            if (last_same) {
              std::copy(st + idx - g.n2, st + idx, st + idx);
              idx += g.n2;
              continue;
            }
          }
          if (i1 == 0 || g.n2 < 3) {
            for (uint32_t i2 = 0; i2 < g.n2; ++i2, ++idx)
              decode_state(mask_context(st, g, i0, i1, i2));
            continue;
          }
          // Rows after the first: the west, north and north-east states directly, except at the
          // row's ends (mask_context's rules).
          decode_state(mask_context(st, g, i0, i1, 0));
          ++idx;
          for (uint32_t i2 = 1; i2 + 1 < g.n2; ++i2, ++idx)
            decode_state(st[idx - 1] * 9 + st[idx - g.n2] * 3 + st[idx - g.n2 + 1]);
          decode_state(mask_context(st, g, i0, i1, g.n2 - 1));
          ++idx;
        }
      if (mask.overrun()) throw CorruptData("validity mask truncated");
    }
    int32_t* qc = qbuf[c & 1].get();
    const int32_t* prev = c > 0 ? qbuf[(c - 1) & 1].get() : nullptr;
    int32_t* ec = exps ? (*exps)[c].data() : nullptr;
    const uint64_t flags = wr.get(0);
    const uint64_t known_flags = kFraction | kSmoothedEdges | (codec4 ? kExtendedBoxes : 0) |
                                 (codec >= 5 ? kAnchoredEdges : 0);
    if ((flags & ~known_flags) != 0 || ((flags & kAnchoredEdges) && !(flags & kSmoothedEdges)))
      throw CorruptData("bad residual model");
    const bool anchored_edges = (flags & kAnchoredEdges) != 0;
    const bool extended_boxes = (flags & kExtendedBoxes) != 0;
    const uint64_t model = flags & kFraction;
    const bool smoothed_edges = (flags & kSmoothedEdges) != 0;
    for (uint32_t i0 = 0; i0 < g.n0; ++i0) {
      const uint64_t mode = wr.get(1);
      if (mode > (varying_allowed ? kVaryingMode : kScaledMode) || (mode == kScaledMode && !ec))
        throw CorruptData("bad predictor mode");
      slw.mode = static_cast<uint8_t>(mode);
      const bool scaled = mode == kScaledMode, varying = mode == kVaryingMode;
      const auto next_weight = [&](int ctx, int16_t& w) {
        const int64_t v = w + wr.get_signed(ctx);
        if (v < -32767 || v > 32767) throw CorruptData("bad predictor weight");
        w = static_cast<int16_t>(v);
      };
      for (int t = 0; t < kTaps; ++t) next_weight(2 + t, slw.a[t]);
      if (varying)
        for (int t = 0; t < kTaps; ++t) {
          next_weight(2 + kTaps + t, slw.b[t]);
          next_weight(2 + 2 * kTaps + t, slw.c[t]);
        }
      SliceBoxes bx;
      if (i0 >= 1) bx.b1 = ring.get() + ((i0 - 1) & 1) * g.slice();
      if (i0 >= 2) bx.b2 = ring.get() + (i0 & 1) * g.slice();
      // The weights of the current row (the slice's own unless they vary by row).
      int16_t wt[kTaps] = {};
      row_weights(slw, 0, g.n1, wt);
      SplitWeights sw = split_weights(wt, bx);
      double* qd_slice = qd.get() + (i0 & 1) * g.slice();
      const double* qd_prev = qd.get() + ((i0 + 1) & 1) * g.slice();
      const double* b1d = i0 >= 1 ? ring_d.get() + ((i0 - 1) & 1) * g.slice() : nullptr;
      const double* b2d = i0 >= 2 ? ring_d.get() + (i0 & 1) * g.slice() : nullptr;
      // Each decoded row as doubles, once: row i1 - 1 before row i1, the last after the slice.
      const auto convert_row = [&](uint32_t i1) {
        const int32_t* from = qc + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
        std::copy(from, from + g.n2, qd_slice + static_cast<std::size_t>(i1) * g.n2);
      };
      for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
        if (i1 >= 1) convert_row(i1 - 1);
        if (varying) {
          if (!row_weights(slw, i1, g.n1, wt)) throw CorruptData("bad predictor weight");
          sw = split_weights(wt, bx);
        }
        const Rows rw = rows_at(qc, g, i0, i1, bx);
        const Rows ew = ec ? rows_at(ec, g, i0, i1) : Rows{};
        const Rows pw = prev ? rows_at(prev, g, i0, i1) : Rows{};
        const Rows* pp = prev ? &pw : nullptr;
        int32_t* out = qc + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
        const uint8_t* sr = st + i0 * g.slice() + static_cast<std::size_t>(i1) * g.n2;
        uint8_t* rmr = rm.data() + static_cast<std::size_t>(i1) * g.n2;
        const uint8_t* up = rmr - g.n2;
        const auto store = [&](uint32_t i2, int64_t v) {
          if (v < std::numeric_limits<int32_t>::min() || v > std::numeric_limits<int32_t>::max())
            throw CorruptData("decoded value out of range");
          out[i2] = static_cast<int32_t>(v);
        };
        // Interior rows of plain slices: the fast path from column kFastFirst on.
        const bool fast = !scaled && i1 >= 2 && g.n2 > kFastFirst + 2;
        const uint32_t generic_end = fast ? kFastFirst : g.n2;
        if (fast) {
          const std::size_t off = static_cast<std::size_t>(i1) * g.n2;
          const double* nd = qd_slice + off - g.n2;
          const RowInputs in{nd,
                             nd - g.n2,
                             i0 >= 1 ? qd_prev + off : nd,
                             b1d ? b1d + off : zeros_d.data(),
                             b2d ? b2d + off : zeros_d.data(),
                             pp ? pp->r : zeros.data(),
                             pp ? pp->n : zeros.data()};
          row_part(in, sw, kFastFirst, g.n2, part.data());
        }
        if (model == kFraction) {
          // Contexts need the prediction: one pass, cell after cell.
          for (uint32_t i2 = 0; i2 < generic_end; ++i2) {
            if (sr[i2] != kValid) {
              rmr[i2] = 0;
              out[i2] = fill_value(rw, i1, i2, codec4);
              if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, codec4);
              continue;
            }
            int64_t base;
            int ctx;
            if (!interior(i1, i2)) {
              base = edge_prediction(rw, i1, i2, g.n2, smoothed_edges, anchored_edges);
              ctx = kEdgeContext;
            } else {
              int64_t w1, acc;
              if (scaled)
                acc = interior_acc<true>(rw, i2, g.n2, wt, w1, &ew, ew.r[i2], ratio, pp);
              else
                acc = interior_acc<false>(rw, i2, g.n2, wt, w1, nullptr, 0, nullptr, pp);
              base = fraction_base(w1, acc);
              const uint32_t e1 = i2 + 1 >= g.n2 ? i2 + 1 - g.n2 : i2 + 1;
              ctx = fraction_context(kActivity.ctx[activity(up, i2, e1)], acc);
            }
            const int64_t rv = res.get_signed(ctx);
            rmr[i2] = magnitude(rv);
            store(i2, base + rv);
          }
          // The last five values ride in registers: the next prediction waits on the last one.
          if (fast) {
            Recent x(out, kFastFirst);
            for (uint32_t i2 = generic_end; i2 < g.n2; ++i2) {
              if (sr[i2] != kValid) {
                rmr[i2] = 0;
                out[i2] = x.push(fill_value(rw, i1, i2, codec4));
                if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, codec4);
                continue;
              }
              const int64_t acc = x.acc(part[i2], sw);
              const uint32_t e1 = i2 + 1 >= g.n2 ? i2 + 1 - g.n2 : i2 + 1;
              // fraction_context, with the prediction's part added last.
              const int64_t rv = res.get_signed(
                  fraction_context(kActivity.ctx[activity(up, i2, e1)], 0), fraction_quarter(acc));
              rmr[i2] = magnitude(rv);
              const int64_t v = x.w1 + (acc >> kWeightShift) + rv;
              store(i2, v);
              x.push(v);
            }
          }
          continue;
        }
        // Centred model. Phase 1: the row's residuals (contexts come from the row above).
        std::size_t nv = 0;
        for (uint32_t i2 = 0; i2 < g.n2; ++i2) {
          if (sr[i2] != kValid) {
            rmr[i2] = 0;
            continue;
          }
          int ctx = kEdgeContext;
          if (interior(i1, i2)) {
            const uint32_t e1 = i2 + 1 >= g.n2 ? i2 + 1 - g.n2 : i2 + 1;
            ctx = kActivity.ctx[activity(up, i2, e1)];
          }
          const int64_t rv = res.get_signed(ctx);
          rrow[nv++] = rv;
          rmr[i2] = magnitude(rv);
        }
        // Phase 2: reconstruction.
        const int64_t* rv = rrow.data();
        for (uint32_t i2 = 0; i2 < generic_end; ++i2) {
          if (sr[i2] != kValid) {
            out[i2] = fill_value(rw, i1, i2, codec4);
            if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, codec4);
            continue;
          }
          int64_t pred;
          if (!interior(i1, i2))
            pred = edge_prediction(rw, i1, i2, g.n2, smoothed_edges, anchored_edges);
          else if (scaled)
            pred = interior_prediction<true>(rw, i2, g.n2, wt, &ew, ew.r[i2], ratio, pp);
          else
            pred = interior_prediction<false>(rw, i2, g.n2, wt, nullptr, 0, nullptr, pp);
          store(i2, pred + *rv++);
        }
        if (fast) {
          Recent x(out, kFastFirst);
          for (uint32_t i2 = generic_end; i2 < g.n2; ++i2) {
            if (sr[i2] != kValid) {
              out[i2] = x.push(fill_value(rw, i1, i2, codec4));
              if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, codec4);
              continue;
            }
            const int64_t acc = x.acc(part[i2], sw);
            const int64_t v = x.w1 + ((acc + (1 << (kWeightShift - 1))) >> kWeightShift) + *rv++;
            store(i2, v);
            x.push(v);
          }
        }
      }
      convert_row(g.n1 - 1);
      const int32_t* boxed = qc + i0 * g.slice();
      if (extended_boxes) {
        if (!extended) extended.reset(new int32_t[g.slice()]);
        extend_rows(boxed, st + i0 * g.slice(), g.n1, g.n2, extended.get());
        boxed = extended.get();
      }
      box_means(boxed, g.n1, g.n2, ring.get() + (i0 & 1) * g.slice(), box_tmp.get(),
                ring_d.get() + (i0 & 1) * g.slice());
    }
    sink(c, qc, st);
  }
  res.check_end();
  wr.check_end();
}

// ---- channels -------------------------------------------------------------------------------

void write_channels(ByteWriter& w, const std::vector<Channel>& ch) {
  w.varint(ch.size());
  for (const auto& c : ch) {
    w.varint(c.name.size());
    w.bytes({reinterpret_cast<const uint8_t*>(c.name.data()), c.name.size()});
    w.u8(c.wavelength_nm ? 1 : 0);
    w.f64(c.wavelength_nm.value_or(0.0));
  }
}

std::vector<Channel> read_channels(ByteReader& r) {
  const uint64_t n = r.varint();
  if (n == 0 || n > 1024) throw CorruptData("implausible channel count");
  std::vector<Channel> ch;
  for (uint64_t i = 0; i < n; ++i) {
    const uint64_t len = r.varint();
    if (len > 256) throw CorruptData("channel name too long");
    const auto b = r.bytes(static_cast<std::size_t>(len));
    Channel c;
    c.name.assign(b.begin(), b.end());
    const uint8_t has = r.u8();
    const double wl = r.f64();
    if (has) c.wavelength_nm = wl;
    ch.push_back(std::move(c));
  }
  return ch;
}

// ---- log-domain quantisation of planar tables -----------------------------------------------

double precision_step(double precision) {
  if (!(precision > 0.0) || precision > 0.5)
    throw Error("precision " + std::to_string(precision) + " must be in (0, 0.5]");
  if (precision < 1e-7) throw Error("precision below 1e-7 is not supported");
  return 2.0 * std::log1p(precision) * (1.0 - 1e-7);
}

int32_t log_quantise(double v, double step) {
  const double x = std::log(v) / step;
  if (!(std::abs(x) < 2.0e9)) throw Error("value range too wide for the declared precision");
  return static_cast<int32_t>(std::llround(x));
}

// Sigma modes of a table payload: none; log-quantised values and sigma (one log step per channel
// small enough for every cell); or sigma first, then each value in steps of a quarter of its own
// kept sigma (used when every positive value has a positive sigma).
constexpr uint8_t kSigmaNone = 0, kSigmaLogStep = 1, kSigmaUnits = 2, kSigmaFollows = 3;
// Relative precision of sigma in sigma mode 1 and in scattered samples.
constexpr double kSigmaLogPrecision = 1.0 / 64;
// Sigma units keep sigma to a relative precision of 2^-shift, shift from kSigmaPrecisionShift
// (the coarsest, kSigmaRelativePrecision) to kSigmaPrecisionShift + 2.
constexpr int kSigmaPrecisionShift = 4;
static_assert(kSigmaRelativePrecision == 1.0 / (1 << kSigmaPrecisionShift));
struct UnitSteps {
  double sigma_log_step;  // ln of the kept sigma's grid step
  double unit;            // value step / kept sigma
  RatioTable ratio;       // fixed-point ratios between neighbouring sigma exponents
};
UnitSteps unit_steps(int shift) {
  const double p = std::ldexp(1.0, -shift);
  return {2.0 * std::log1p(p), kSigmaStepFraction / (1.0 + p), ratio_table(shift)};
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

// exp(q step) at valid cells, 0 at zero cells, `invalid` at invalid ones; `range` bounds q.
void dequantise(const int32_t* q, const uint8_t* st, std::size_t n, const GridRange& range,
                double step, std::vector<double>& out, double invalid = -1.0);
void dequantise(const int32_t* q, const uint8_t* st, std::size_t n, double step,
                std::vector<double>& out, double invalid = -1.0) {
  dequantise(q, st, n, grid_range(q, n), step, out, invalid);
}
void prepare_output(std::vector<double>& out, std::size_t n);
// Ranges of log-quantised values below this decode from one table of exp (at most 512 KB).
constexpr int64_t kSingleTable = int64_t{1} << 16;

// ---- sigma mode 3: sigma follows the values -----------------------------------------------
// Values are log-quantised with one step per channel (fine enough for every cell's sigma); sigma
// is then predicted from the decoded values: ln sigma' = T + Q, T the value's log smoothed along
// the row, Q a running log ratio that a sparse stream of corrections keeps within the declared
// sigma precision of the true sigma. Where sigma is a smooth multiple of the value (multiplicative
// noise) it costs next to nothing. Everything is in integer "fine" units of the sigma log scale.
constexpr int kFineTolerance = 32;   // fine units in the sigma tolerance ln(1 + p)
constexpr int kFineCorrection = 16;  // a correction moves Q by multiples of this
constexpr int kSmoothRadius = 3;     // T averages 7 cells along the row
constexpr int kFollowContexts = 4;   // 0 gap, 1 correction, 2 zero-value cell, 3 its sigma

double fine_unit(int shift) {
  return std::log1p(std::ldexp(1.0, -shift)) * (1.0 - 1e-7) / kFineTolerance;
}

// T is refused beyond this range, which no sane table reaches.
constexpr double kMaxT = 1e9;

// The Savitzky-Golay sum of the 7 cells from e[0], as a double: an exact integer below 2^36.
inline double parabola_sum(const double* e) {
  return 7 * e[3] + 6 * (e[2] + e[4]) + 3 * (e[1] + e[5]) - 2 * (e[0] + e[6]);
}

// Codec 5's T along an all-valid row: `e` holds the row's n integers as doubles with 3 wrapped
// cells at either end. Each sum is scaled, rounded half away from zero and clamped to +-kMaxT
// (false when one reaches it). Vectorised (AVX2 where the processor has it), so written without
// branches.
GONIO_VECTOR_CLONES
bool parabola_row(const double* e, std::size_t n, double scale, int32_t* __restrict tr) {
  constexpr auto kLimit = static_cast<int32_t>(kMaxT);
  for (std::size_t i = 0; i < n; ++i) {
    const double y = parabola_sum(e + i) * scale;
    const double r = y + std::copysign(0.5, y);
    tr[i] = static_cast<int32_t>(r < -kMaxT ? -kMaxT : (r > kMaxT ? kMaxT : r));
  }
  int32_t reached = 0;
  for (std::size_t i = 0; i < n; ++i) reached |= (tr[i] == kLimit) | (tr[i] == -kLimit);
  return reached == 0;
}

// T of a row's valid cells: the mean of the valid log values within kSmoothRadius along the
// (periodic) row, in fine units. Plain IEEE arithmetic, so every platform gets the same T.
// Codec 5 (`quadratic`): where all 7 cells of the window are valid, T is instead the centre of
// the window's least-squares parabola (the Savitzky-Golay weights -2 3 6 7 6 3 -2, over 21),
// which follows a sharp lobe's curvature that the mean flattens.
class RowSmoother {
 public:
  RowSmoother(uint32_t n2, double ratio, bool quadratic)
      : n2_(n2),
        rad_(std::min<int64_t>(kSmoothRadius, (int64_t{n2} - 1) / 2)),
        quadratic_(quadratic && rad_ == kSmoothRadius),
        sum_(n2 + 2 * rad_ + 1, 0),
        cnt_(n2 + 2 * rad_ + 1, 0),
        ext_(n2 + 2 * rad_),
        quad_scale_(ratio / 21.0) {
    for (int64_t c = 1; c <= 2 * rad_ + 1; ++c) scale_[c] = ratio / static_cast<double>(c);
  }
  // Writes T at the valid cells of the row `qr` (states `sr`) into `tr`; true when every cell of
  // the row is valid.
  bool row(const int32_t* qr, const uint8_t* sr, int32_t* tr) {
    const bool full = all_valid(sr, static_cast<std::size_t>(n2_));
    // The parabola reads the row as doubles with its wrapped ends (ext_).
    if (quadratic_) {
      double* e = ext_.data();
      for (int64_t j = 0; j < rad_; ++j) {
        e[j] = qr[n2_ - rad_ + j];
        e[n2_ + rad_ + j] = qr[j];
      }
      for (int64_t j = 0; j < n2_; ++j) e[rad_ + j] = qr[j];
    }
    if (quadratic_ && full) {
      if (!parabola_row(ext_.data(), static_cast<std::size_t>(n2_), quad_scale_, tr))
        throw CorruptData("sigma scale out of range");
      return true;
    }
    if (full) {
      // Every window holds 2 rad + 1 cells (2 rad < n2): a running sum, the same integers as the
      // prefix sums below.
      int64_t sum = 0;
      for (int64_t j = -rad_; j <= rad_; ++j) sum += qr[j < 0 ? j + n2_ : j];
      const double scale = scale_[2 * rad_ + 1];
      for (int64_t i2 = 0; i2 < n2_; ++i2) {
        tr[i2] = rounded(static_cast<double>(sum) * scale);
        const int64_t in = i2 + rad_ + 1, out = i2 - rad_;
        sum += qr[in >= n2_ ? in - n2_ : in] - qr[out < 0 ? out + n2_ : out];
      }
      return true;
    }
    const int64_t width = n2_ + 2 * rad_;  // the row with rad wrapped columns on either side
    for (int64_t k = 0; k < width; ++k) {
      int64_t j = k - rad_;
      j += j < 0 ? n2_ : (j >= n2_ ? -n2_ : 0);
      const bool ok = sr[j] == kValid;
      sum_[k + 1] = sum_[k] + (ok ? qr[j] : 0);
      cnt_[k + 1] = cnt_[k] + (ok ? 1 : 0);
    }
    for (int64_t i2 = 0; i2 < n2_; ++i2) {
      if (sr[i2] != kValid) continue;
      const int64_t hi = i2 + 2 * rad_ + 1;
      const int32_t count = cnt_[hi] - cnt_[i2];
      tr[i2] = quadratic_ && count == 2 * rad_ + 1
                   ? rounded(parabola_sum(ext_.data() + i2) * quad_scale_)
                   : rounded(static_cast<double>(sum_[hi] - sum_[i2]) * scale_[count]);
    }
    return false;
  }

 private:
  // T: y rounded half away from zero, refused beyond kMaxT.
  static int32_t rounded(double y) {
    if (!(std::abs(y) < kMaxT)) throw CorruptData("sigma scale out of range");
    return static_cast<int32_t>(y >= 0 ? y + 0.5 : y - 0.5);
  }
  int64_t n2_, rad_;
  bool quadratic_;
  std::vector<int64_t> sum_;
  std::vector<int32_t> cnt_;
  std::vector<double> ext_;  // an all-valid row with rad_ wrapped cells at either end
  double scale_[2 * kSmoothRadius + 2] = {};
  double quad_scale_;
};

// T of every valid cell of a grid (`ratio`: value log step / fine unit).
void smoothed_logs(const int32_t* q, const uint8_t* st, const GridDims& g, double ratio,
                   int32_t* t) {
  RowSmoother smooth(g.n2, ratio, true);
  for (std::size_t row = 0; row < static_cast<std::size_t>(g.n0) * g.n1; ++row)
    smooth.row(q + row * g.n2, st + row * g.n2, t + row * g.n2);
}

// Codes one channel's sigma against its decoded values; fills `n` (fine units) and `sst`.
void encode_follow(IntEncoder& enc, const std::vector<double>& sigma, const uint8_t* st,
                   const int32_t* t, std::size_t cells, double fine) {
  int64_t q = 0, gap = 0;
  for (std::size_t i = 0; i < cells; ++i) {
    if (st[i] != kValid) continue;
    const double e = std::log(sigma[i]) / fine - static_cast<double>(int64_t{t[i]} + q);
    if (std::abs(e) <= kFineTolerance - 1) {
      ++gap;
      continue;
    }
    const int64_t c = std::llround(e / kFineCorrection);
    enc.put(0, static_cast<uint64_t>(gap));
    enc.put_signed(1, c);
    q += c * kFineCorrection;
    gap = 0;
  }
  enc.put(0, static_cast<uint64_t>(gap));
  // Zero values: sigma 0, or its log on the correction grid (delta from the previous one).
  int64_t prev = 0;
  for (std::size_t i = 0; i < cells; ++i) {
    if (st[i] != kZero) continue;
    if (!(sigma[i] > 1e-300)) {
      enc.put(2, 0);
      continue;
    }
    enc.put(2, 1);
    const int64_t k = std::llround(std::log(sigma[i]) / fine / kFineCorrection);
    enc.put_signed(3, k - prev);
    prev = k;
  }
}

// The decoder's side: one channel's sigma from its decoded values `q` (states `st`; `ratio`:
// value log step / fine unit), a row at a time: exp(fine (T + Q)) as a table of exp(fine T)
// over T's range times exp(fine Q), which changes only at corrections.
void decode_follow(IntDecoder& dec, const int32_t* q, const uint8_t* st, const GridDims& g,
                   const GridRange& range, double ratio, double fine, bool quadratic,
                   std::vector<double>& sigma) {
  const std::size_t cells = g.cells();
  const auto checked = [](int64_t v) __attribute__((always_inline)) {
    if (v < -(int64_t{1} << 30) || v > (int64_t{1} << 30)) throw CorruptData("sigma out of range");
    return v;
  };
  prepare_output(sigma, cells);
  // T lies within ratio times the range of q, widened by 4/21 of it either side for the
  // parabola's negative weights.
  const double widen = quadratic ? 4.0 * (static_cast<double>(range.hi) - range.lo) / 21.0 : 0.0;
  const double lo = range.lo - widen, hi = range.hi + widen;
  const double tlo = std::floor(std::min(lo * ratio, hi * ratio)) - 2;
  const double thi = std::ceil(std::max(lo * ratio, hi * ratio)) + 2;
  std::vector<double> table;
  if (thi - tlo < static_cast<double>(kSingleTable)) {
    table.resize(static_cast<std::size_t>(thi - tlo) + 1);
    for (std::size_t k = 0; k < table.size(); ++k)
      table[k] = std::exp((tlo + static_cast<double>(k)) * fine);
  }
  const auto t0 = static_cast<int64_t>(tlo);
  const auto last = static_cast<int64_t>(table.size()) - 1;
  RowSmoother smooth(g.n2, ratio, quadratic);
  std::vector<int32_t> trow(g.n2);
  // Rows are built here and appended: the output is written once, without zero-filling first.
  // Invalid cells and zero values without a sigma get 0.
  std::vector<double> orow(g.n2);
  int64_t qv = 0;
  double eq = 1.0;  // exp(fine Q)
  // Gaps count the cells without a correction; a cell reached with no gap left is corrected.
  uint64_t gap = dec.get(0);
  // T + Q of any cell lies within this bound of Q, so a row whose Q is at most 2^30 - tbound
  // needs no per-cell range check.
  const int64_t tbound = static_cast<int64_t>(std::max(std::abs(tlo), std::abs(thi)));
  for (std::size_t row = 0; row < static_cast<std::size_t>(g.n0) * g.n1; ++row) {
    const uint8_t* sr = st + row * g.n2;
    const bool all_valid = smooth.row(q + row * g.n2, sr, trow.data());
    if (all_valid && gap >= g.n2 && !table.empty() && std::abs(qv) <= (int64_t{1} << 30) - tbound) {
      // The common row: every cell valid, no correction, T within the table.
      gap -= g.n2;
      const double* tab = table.data();
      const int32_t* tr = trow.data();
      const auto cell = [&](std::size_t i2) __attribute__((always_inline)) {
        const int64_t k = int64_t{tr[i2]} - t0;
        return k >= 0 && k <= last ? tab[k] * eq
                                   : std::exp(static_cast<double>(checked(tr[i2] + qv)) * fine);
      };
      sigma.insert(sigma.end(), Generated<decltype(cell)>{&cell, 0},
                   Generated<decltype(cell)>{&cell, g.n2});
      continue;
    }
    double* o = orow.data();
    for (uint32_t i2 = 0; i2 < g.n2; ++i2) {
      if (sr[i2] != kValid) {
        o[i2] = 0.0;
        continue;
      }
      if (gap == 0) {
        qv = checked(qv + checked(dec.get_signed(1)) * int64_t{kFineCorrection});
        eq = std::exp(static_cast<double>(qv) * fine);
        gap = dec.get(0);
      } else {
        --gap;
      }
      const int64_t t = trow[i2];
      const int64_t k = t - t0;
      if (k >= 0 && k <= last) {
        checked(t + qv);  // the same bound as the exp path below
        o[i2] = table[static_cast<std::size_t>(k)] * eq;
      } else {
        o[i2] = std::exp(static_cast<double>(checked(t + qv)) * fine);
      }
    }
    sigma.insert(sigma.end(), orow.begin(), orow.end());
  }
  double* out = sigma.data();
  if (gap != 0) throw CorruptData("sigma corrections overrun the table");
  int64_t prev = 0;
  for (std::size_t i = 0; i < cells; ++i) {
    if (st[i] != kZero) continue;
    if (dec.get(2) == 0) continue;  // sigma 0
    prev = checked(prev + checked(dec.get_signed(3)));
    out[i] = std::exp(static_cast<double>(checked(prev * kFineCorrection)) * fine);
  }
}

// ---- sigma mode 3: refined cells (codec 5) ---------------------------------------------------
// A value step s a little coarser than the finest any cell needs saves log2(s / s_finest) bits at
// every value; the cells whose rounding on it would be more than an eighth of their sigma off
// (large positive noise) are listed with a half-step refinement instead, at about 16 bits each.
constexpr int kRefinementContexts = 3;  // 0 refined cells in the channel, 1 gap, 2 direction
constexpr double kRefinementBits = 16;  // the encoder's estimate of one refinement's cost
// Steps tried, as multiples of the finest; a half step stays within the bound up to a factor 2.
constexpr double kStepFactors[] = {1.0, 1.01, 1.02, 1.03, 1.04, 1.05, 1.06};
// A cell is refined when its rounding error exceeds this share of sigma / 8, which leaves room
// for the last-bit differences between the decoder's exp tables and std::exp.
constexpr double kRefineMargin = 1.0 - 1e-4;

struct RefinedStep {
  double step;
  std::vector<uint32_t> cells;  // in scan order
};

// The refined value of a cell: half a step above or below its integer.
double refined_value(int32_t q, bool up, double step) {
  return std::exp((static_cast<double>(q) + (up ? 0.5 : -0.5)) * step);
}

// Among kStepFactors x `finest`, the step whose estimated cost (values plus refinements) is
// least, and the cells it leaves to refine.
RefinedStep refined_step(const std::vector<double>& v, const std::vector<double>& sigma,
                         const std::vector<uint8_t>& st, double finest) {
  RefinedStep best{finest, {}};
  std::size_t valid = 0;
  for (uint8_t s : st) valid += s == kValid;
  double best_gain = 0;
  for (double factor : kStepFactors) {
    const double step = finest * factor;
    std::vector<uint32_t> cells;
    bool feasible = true;  // false when half a step is not enough for some cell
    for (std::size_t i = 0; i < v.size() && feasible; ++i) {
      if (st[i] != kValid) continue;
      const double bound = kRefineMargin * sigma[i] / 8;
      const int32_t q = log_quantise(v[i], step);
      if (std::abs(std::exp(static_cast<double>(q) * step) - v[i]) <= bound) continue;
      const bool up = std::log(v[i]) / step > q;
      feasible = std::abs(refined_value(q, up, step) - v[i]) <= bound;
      cells.push_back(static_cast<uint32_t>(i));
    }
    if (!feasible) continue;
    const double gain = static_cast<double>(valid) * std::log2(factor) -
                        kRefinementBits * static_cast<double>(cells.size());
    if (gain > best_gain) {
      best_gain = gain;
      best = {step, std::move(cells)};
    }
  }
  return best;
}

// One channel's refinements: their count, then per cell the gap from the previous one and
// whether it lies half a step above its integer (1) or below (0).
void encode_refinements(IntEncoder& enc, const std::vector<uint32_t>& cells,
                        const std::vector<int32_t>& q, const std::vector<double>& v, double step) {
  enc.put(0, cells.size());
  int64_t last = -1;
  for (uint32_t i : cells) {
    enc.put(1, static_cast<uint64_t>(int64_t{i} - last - 1));
    last = i;
    enc.put(2, std::log(v[i]) / step > q[i] ? 1 : 0);
  }
}

// Writes the sigma mode, value and sigma grids for a planar table with `g` grid dims.
void encode_planar(ByteWriter& w, const GridDims& g, const std::vector<std::vector<double>>& values,
                   const std::vector<std::vector<double>>& sigma, const EncodeOptions& opts,
                   PrecisionInfo* info) {
  const std::size_t nc = values.size();
  const bool has_sigma = !sigma.empty();
  const double declared = precision_step(opts.precision);
  const double ls = 2.0 * std::log1p(kSigmaLogPrecision);
  std::vector<std::vector<int32_t>> q(nc, std::vector<int32_t>(g.cells()));
  std::vector<std::vector<uint8_t>> st(nc, std::vector<uint8_t>(g.cells()));
  for (std::size_t c = 0; c < nc; ++c)
    for (std::size_t i = 0; i < g.cells(); ++i) {
      const double v = values[c][i];
      if (std::isinf(v)) throw Error("table holds an infinite value");
      st[c][i] = !cell_valid(v) ? kInvalid : (v == 0.0 ? kZero : kValid);
      if (has_sigma && st[c][i] != kInvalid) {
        const double sg = sigma[c][i];
        if (!(sg >= 0.0) || std::isinf(sg))
          throw Error("table holds a negative or non-finite sigma");
      }
    }
  // Sigma units need a usable sigma at every positive value.
  bool units = has_sigma;
  for (std::size_t c = 0; c < nc && units; ++c)
    for (std::size_t i = 0; i < g.cells() && units; ++i)
      if (st[c][i] == kValid && !(sigma[c][i] > 1e-300 && values[c][i] / sigma[c][i] < 1e8 &&
                                  sigma[c][i] / values[c][i] < 1e8))
        units = false;

  if (units) {
    // Sigma on its log grid; the value step is a quarter of the kept sigma shrunk by the sigma's
    // own rounding allowance, so it never exceeds a quarter of the true sigma. A finer sigma grid
    // costs more bits but wastes fewer on the values: the encoder tries a few and keeps the
    // smallest payload.
    std::vector<std::vector<uint8_t>> sst(nc, std::vector<uint8_t>(g.cells()));
    for (std::size_t c = 0; c < nc; ++c)
      for (std::size_t i = 0; i < g.cells(); ++i)
        sst[c][i] = st[c][i] == kInvalid ? kInvalid : (sigma[c][i] > 1e-300 ? kValid : kZero);
    std::vector<uint8_t> best;
    int best_shift = 0;
    // Each sigma precision with constant weights, then the best one with row-varying weights.
    const auto units_trial = [&](int shift, bool row_varying) {
      ByteWriter out;
      out.u8(kSigmaUnits);
      out.u8(static_cast<uint8_t>(shift));
      const UnitSteps us = unit_steps(shift);
      for (std::size_t c = 0; c < nc; ++c)
        for (std::size_t i = 0; i < g.cells(); ++i)
          q[c][i] = sst[c][i] == kValid ? log_quantise(sigma[c][i], us.sigma_log_step) : 0;
      out.block(encode_grid(g, q, sst, {}, nullptr, nullptr, row_varying));
      std::vector<std::vector<int32_t>> exps = q;
      for (std::size_t c = 0; c < nc; ++c) fill_cells(exps[c].data(), sst[c].data(), g);
      std::vector<double> kept, worst(nc, 0.0);
      for (std::size_t c = 0; c < nc; ++c) {
        // The decoder's own dequantisation, so both sides use identical steps.
        dequantise(q[c].data(), sst[c].data(), g.cells(), us.sigma_log_step, kept);
        for (std::size_t i = 0; i < g.cells(); ++i) {
          if (st[c][i] != kValid) continue;
          const double step = kept[i] * us.unit;
          q[c][i] = static_cast<int32_t>(std::round(values[c][i] / step));
          worst[c] = std::max(worst[c], 0.5 * step / values[c][i]);
        }
      }
      out.block(encode_grid(g, q, st, std::move(exps), &us.ratio, &sst, row_varying));
      if (!best.empty() && out.data().size() >= best.size()) return;
      best = std::move(out.data());
      best_shift = shift;
      if (info) {
        (*info)["value_max_relative_error"] = worst;
        (*info)["value_step"] = "a quarter of each cell's kept sigma";
        (*info)["declared_precision"] = opts.precision;
        (*info)["sigma_step_fraction"] = kSigmaStepFraction;
        (*info)["sigma_relative_precision"] = std::ldexp(1.0, -shift);
      }
    };
    for (int shift = kSigmaPrecisionShift; shift <= kSigmaPrecisionShift + 2; ++shift)
      units_trial(shift, false);
    units_trial(best_shift, true);
    // Sigma mode 3: values on one log step per channel, sigma following the values. The step
    // may be a little coarser than the finest cell needs: the few cells it would leave more than
    // an eighth of their sigma away are refined by half a step.
    std::vector<double> steps(nc);
    IntEncoder refinements(kRefinementContexts, kTableProbBits);
    for (std::size_t c = 0; c < nc; ++c) {
      double s = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < g.cells(); ++i)
        if (st[c][i] == kValid)
          s = std::min(s,
                       std::log1p(kSigmaStepFraction * sigma[c][i] / values[c][i]) * (1.0 - 1e-7));
      steps[c] = std::isfinite(s) ? std::max(s, 1e-9) : declared;
      const RefinedStep rs = refined_step(values[c], sigma[c], st[c], steps[c]);
      steps[c] = rs.step;
      for (std::size_t i = 0; i < g.cells(); ++i)
        q[c][i] = st[c][i] == kValid ? log_quantise(values[c][i], steps[c]) : 0;
      encode_refinements(refinements, rs.cells, q[c], values[c], steps[c]);
    }
    const std::vector<uint8_t> refined = refinements.finish();
    const std::vector<uint8_t> value_grid = encode_grid(g, q, st);
    std::vector<uint8_t> follow;
    int follow_shift = 0;
    std::vector<int32_t> t(g.cells());
    std::vector<std::vector<uint8_t>> streams;
    for (int shift = kSigmaPrecisionShift; shift <= kSigmaPrecisionShift + 2; ++shift) {
      const double fine = fine_unit(shift);
      IntEncoder enc(kFollowContexts, kTableProbBits);
      for (std::size_t c = 0; c < nc; ++c) {
        smoothed_logs(q[c].data(), st[c].data(), g, steps[c] / fine, t.data());
        encode_follow(enc, sigma[c], st[c].data(), t.data(), g.cells(), fine);
      }
      streams.push_back(enc.finish());
    }
    // The finest sigma precision that costs next to nothing more than the cheapest.
    std::size_t cheapest = streams[0].size();
    for (const auto& b : streams) cheapest = std::min(cheapest, b.size());
    for (std::size_t k = 0; k < streams.size(); ++k)
      if (streams[k].size() <= cheapest + (value_grid.size() + cheapest) / 500) {
        follow = streams[k];
        follow_shift = kSigmaPrecisionShift + static_cast<int>(k);
      }
    if (value_grid.size() + follow.size() + refined.size() + 8 * nc + 40 < best.size()) {
      ByteWriter out;
      out.u8(kSigmaFollows);
      out.u8(static_cast<uint8_t>(follow_shift));
      for (double s : steps) out.f64(s);
      out.block(value_grid);
      out.block(follow);
      out.block(refined);
      best = std::move(out.data());
      if (info) {
        nlohmann::json errs = nlohmann::json::array();
        for (double s : steps) errs.push_back(std::expm1(s / 2));
        (*info)["value_max_relative_error"] = errs;
        (*info)["value_log_step"] = steps;
        (*info)["value_step"] =
            "one log step per channel, with a half-step refinement at every cell whose rounding "
            "would exceed an eighth of its sigma";
        (*info)["declared_precision"] = opts.precision;
        (*info)["sigma_step_fraction"] = kSigmaStepFraction;
        (*info)["sigma_relative_precision"] = std::ldexp(1.0, -follow_shift);
      }
    }
    w.bytes(best);
    return;
  }

  w.u8(has_sigma ? kSigmaLogStep : kSigmaNone);
  std::vector<double> steps(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    double s = has_sigma ? std::numeric_limits<double>::infinity() : declared;
    bool any_without_sigma = false;
    for (std::size_t i = 0; i < g.cells(); ++i) {
      const double v = values[c][i];
      if (!has_sigma || !(v > 0.0)) continue;
      const double sg = sigma[c][i];
      if (sg == 0.0)
        any_without_sigma = true;
      else
        s = std::min(s, std::log1p(kSigmaStepFraction * sg / v) * (1.0 - 1e-7));
    }
    if (any_without_sigma || !std::isfinite(s)) s = std::min(s, declared);
    s = std::max(s, 1e-9);
    steps[c] = s;
    for (std::size_t i = 0; i < g.cells(); ++i)
      if (st[c][i] == kValid) q[c][i] = log_quantise(values[c][i], s);
  }
  for (double s : steps) w.f64(s);
  w.block(encode_grid(g, q, st));
  if (has_sigma) {
    for (std::size_t c = 0; c < nc; ++c)
      for (std::size_t i = 0; i < g.cells(); ++i) {
        if (st[c][i] == kInvalid) continue;
        const double sg = sigma[c][i];
        if (sg == 0.0) {
          st[c][i] = kZero;
        } else {
          st[c][i] = kValid;
          q[c][i] = log_quantise(sg, ls);
        }
      }
    w.f64(ls);
    w.block(encode_grid(g, q, st));
  }
  if (info) {
    nlohmann::json errs = nlohmann::json::array();
    for (double s : steps) errs.push_back(std::expm1(s / 2));
    (*info)["value_max_relative_error"] = errs;
    (*info)["value_log_step"] = steps;
    (*info)["declared_precision"] = opts.precision;
    if (has_sigma) {
      (*info)["sigma_step_fraction"] = kSigmaStepFraction;
      (*info)["sigma_relative_precision"] = kSigmaLogPrecision;
    }
  }
}

// Output storage of n doubles without zero-filling, on huge pages where the system has them.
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

// One channel's refinements (codec 5, sigma mode 3), applied to its dequantised values.
void decode_refinements(IntDecoder& dec, const int32_t* q, const uint8_t* st, std::size_t cells,
                        double step, std::vector<double>& values) {
  const uint64_t count = dec.get(0);
  if (count > cells) throw CorruptData("more refined cells than cells");
  uint64_t next = 0;  // the first cell the next refinement may name
  for (uint64_t k = 0; k < count; ++k) {
    const uint64_t gap = dec.get(1);
    if (gap >= cells - next) throw CorruptData("refined cell beyond the table");
    const std::size_t i = static_cast<std::size_t>(next + gap);
    if (st[i] != kValid) throw CorruptData("refined cell is not valid");
    const uint64_t up = dec.get(2);
    if (up > 1) throw CorruptData("bad refinement");
    values[i] = refined_value(q[i], up == 1, step);
    next = i + 1;
  }
}

void decode_planar(ByteReader& r, const GridDims& g, std::size_t nc, uint8_t codec,
                   uint8_t sigma_mode, std::vector<std::vector<double>>& values,
                   std::vector<std::vector<double>>& sigma) {
  values.assign(nc, {});
  sigma.clear();
  if (sigma_mode == kSigmaUnits) {
    const int shift = r.u8();
    if (shift < 1 || shift > 12) throw CorruptData("sigma precision out of range");
    const UnitSteps us = unit_steps(shift);
    const double unit = us.unit;
    sigma.assign(nc, {});
    std::vector<std::vector<int32_t>> exps(nc);
    std::vector<std::vector<uint8_t>> sstates(nc);
    decode_grid(r.block(), g, nc, codec, [&](std::size_t c, const int32_t* q, const uint8_t* st) {
      dequantise(q, st, g.cells(), us.sigma_log_step, sigma[c]);
      exps[c].assign(q, q + g.cells());
      sstates[c].assign(st, st + g.cells());
    });
    decode_grid(
        r.block(), g, nc, codec,
        [&](std::size_t c, const int32_t* q, const uint8_t* st) {
          double* sg = sigma[c].data();
          prepare_output(values[c], g.cells());
          assign_generated(values[c], g.cells(), [&](std::size_t i) {
            if (st[i] != kValid) return st[i] == kZero ? 0.0 : -1.0;
            const double v = static_cast<double>(q[i]) * (unit * sg[i]);
            return v >= 0.0 ? v : -1.0;
          });
          const double* o = values[c].data();
          for (std::size_t i = 0; i < g.cells(); ++i)
            if (!(o[i] >= 0.0) || !(sg[i] >= 0.0)) sg[i] = 0.0;
        },
        &exps, &us.ratio, &sstates);
    return;
  }
  int follow_shift = 0;
  if (sigma_mode == kSigmaFollows) {
    follow_shift = r.u8();
    if (follow_shift < 1 || follow_shift > 12) throw CorruptData("sigma precision out of range");
  }
  std::vector<double> steps(nc);
  for (auto& s : steps) {
    s = r.f64();
    if (!(s >= 1e-10 && s <= 2.0)) throw CorruptData("quantisation step out of range");
  }
  if (sigma_mode == kSigmaFollows) {
    const auto value_grid = r.block();
    IntDecoder dec(r.block(), kFollowContexts, kTableProbBits);
    std::optional<IntDecoder> refinements;
    if (codec >= 5) refinements.emplace(r.block(), kRefinementContexts, kTableProbBits);
    const double fine = fine_unit(follow_shift);
    sigma.assign(nc, {});
    decode_grid(value_grid, g, nc, codec, [&](std::size_t c, const int32_t* q, const uint8_t* st) {
      const GridRange range = grid_range(q, g.cells());
      dequantise(q, st, g.cells(), range, steps[c], values[c]);
      if (refinements) decode_refinements(*refinements, q, st, g.cells(), steps[c], values[c]);
      decode_follow(dec, q, st, g, range, steps[c] / fine, fine, codec >= 5, sigma[c]);
    });
    dec.check_end();
    if (refinements) refinements->check_end();
    return;
  }
  decode_grid(r.block(), g, nc, codec, [&](std::size_t c, const int32_t* q, const uint8_t* st) {
    dequantise(q, st, g.cells(), steps[c], values[c]);
  });
  if (sigma_mode == kSigmaLogStep) {
    const double ls = r.f64();
    if (!(ls >= 1e-10 && ls <= 2.0)) throw CorruptData("sigma step out of range");
    sigma.assign(nc, {});
    decode_grid(r.block(), g, nc, codec, [&](std::size_t c, const int32_t* q, const uint8_t* st) {
      dequantise(q, st, g.cells(), ls, sigma[c]);
      for (std::size_t i = 0; i < g.cells(); ++i)
        if (!cell_valid(values[c][i])) sigma[c][i] = 0.0;
    });
  }
}

// Table payloads of codec versions 1 and 2 (store formats 1.0 and 1.1) used other predictors
// and are not read; version 3 (store format 1.2) differs from 4 in its fills, box means and
// masks, which decode_planar chooses by the version.
void check_table_codec_version(uint8_t v) {
  if (v < kOldestTableCodec || v > kCodecVersion)
    throw CorruptData("payload codec version " + std::to_string(v) +
                      " is not supported (this gonio reads codec versions " +
                      std::to_string(kOldestTableCodec) + " to " + std::to_string(kCodecVersion) +
                      ", store format 1." + std::to_string(kStoreVersionMinor) + ")");
}

uint32_t checked_dim(ByteReader& r) {
  const uint32_t v = r.u32();
  if (v == 0 || v > 65536) throw CorruptData("table dimension out of range");
  return v;
}

template <class F>
auto guarded(const std::string& source, const char* what, F&& f) {
  try {
    return f();
  } catch (const CorruptData& e) {
    throw Error(source + ": corrupt " + what + ": " + e.what());
  } catch (const std::bad_alloc&) {
    throw Error(source + ": corrupt " + what + ": sizes exceed available memory");
  }
}

}  // namespace

// ---- tables ---------------------------------------------------------------------------------

std::vector<uint8_t> encode_table(const IsotropicTable& t, const EncodeOptions& opts,
                                  PrecisionInfo* info) {
  t.check_shape();
  ByteWriter w;
  w.u32(kMagicIso);
  w.u8(kCodecVersion);
  w.u32(static_cast<uint32_t>(t.n_theta_h));
  w.u32(static_cast<uint32_t>(t.n_theta_d));
  w.u32(static_cast<uint32_t>(t.n_phi_d));
  w.u8(static_cast<uint8_t>(t.theta_h_mapping));
  write_channels(w, t.channels);
  const GridDims g{static_cast<uint32_t>(t.n_theta_h), static_cast<uint32_t>(t.n_theta_d),
                   static_cast<uint32_t>(t.n_phi_d)};
  encode_planar(w, g, t.values, t.sigma, opts, info);
  return std::move(w.data());
}

IsotropicTable decode_isotropic_table(std::span<const uint8_t> data, const std::string& source) {
  return guarded(source, "isotropic table", [&] {
    ByteReader r(data);
    if (r.u32() != kMagicIso) throw CorruptData("not an isotropic table payload");
    const uint8_t codec = r.u8();
    check_table_codec_version(codec);
    IsotropicTable t;
    t.n_theta_h = static_cast<int>(checked_dim(r));
    t.n_theta_d = static_cast<int>(checked_dim(r));
    t.n_phi_d = static_cast<int>(checked_dim(r));
    const uint8_t mapping = r.u8();
    if (mapping > 1) throw CorruptData("unknown theta_h mapping");
    t.theta_h_mapping = static_cast<ThetaHMapping>(mapping);
    t.channels = read_channels(r);
    const uint8_t has_sigma = r.u8();
    if (has_sigma > kSigmaFollows) throw CorruptData("bad sigma mode");
    const GridDims g{static_cast<uint32_t>(t.n_theta_h), static_cast<uint32_t>(t.n_theta_d),
                     static_cast<uint32_t>(t.n_phi_d)};
    if (g.cells() * t.channels.size() > max_cells_for(data.size()))
      throw CorruptData("table size not justified by the data length");
    decode_planar(r, g, t.channels.size(), codec, has_sigma, t.values, t.sigma);
    return t;
  });
}

std::vector<uint8_t> encode_table(const AnisotropicTable& t, const EncodeOptions& opts,
                                  PrecisionInfo* info) {
  t.check_shape();
  ByteWriter w;
  w.u32(kMagicAniso);
  w.u8(kCodecVersion);
  for (int n : {t.n_theta_i, t.n_phi_i, t.n_theta_o, t.n_phi_o}) w.u32(static_cast<uint32_t>(n));
  write_channels(w, t.channels);
  const GridDims g{static_cast<uint32_t>(t.n_theta_i * t.n_phi_i),
                   static_cast<uint32_t>(t.n_theta_o), static_cast<uint32_t>(t.n_phi_o)};
  encode_planar(w, g, t.values, t.sigma, opts, info);
  return std::move(w.data());
}

AnisotropicTable decode_anisotropic_table(std::span<const uint8_t> data,
                                          const std::string& source) {
  return guarded(source, "anisotropic table", [&] {
    ByteReader r(data);
    if (r.u32() != kMagicAniso) throw CorruptData("not an anisotropic table payload");
    const uint8_t codec = r.u8();
    check_table_codec_version(codec);
    AnisotropicTable t;
    t.n_theta_i = static_cast<int>(checked_dim(r));
    t.n_phi_i = static_cast<int>(checked_dim(r));
    t.n_theta_o = static_cast<int>(checked_dim(r));
    t.n_phi_o = static_cast<int>(checked_dim(r));
    if (static_cast<uint64_t>(t.n_theta_i) * t.n_phi_i > 65536)
      throw CorruptData("table dimension out of range");
    t.channels = read_channels(r);
    const uint8_t has_sigma = r.u8();
    if (has_sigma > kSigmaFollows) throw CorruptData("bad sigma mode");
    const GridDims g{static_cast<uint32_t>(t.n_theta_i * t.n_phi_i),
                     static_cast<uint32_t>(t.n_theta_o), static_cast<uint32_t>(t.n_phi_o)};
    if (g.cells() * t.channels.size() > max_cells_for(data.size()))
      throw CorruptData("table size not justified by the data length");
    decode_planar(r, g, t.channels.size(), codec, has_sigma, t.values, t.sigma);
    return t;
  });
}

// ---- scattered samples ----------------------------------------------------------------------
// Contexts: 0-3 angle deltas, 4 value kind, 5 sigma exponent delta, 6 value in sigma/4 steps,
// 7 log-value delta (first channel), 8 log-value delta from the previous channel.

namespace {
constexpr int kSampleContexts = 9;
enum ValueKind : uint64_t { kPositive = 0, kNegative = 1, kZeroValue = 2, kExact = 3 };
}  // namespace

std::vector<uint8_t> encode_samples(const SampleSet& s, const EncodeOptions& opts,
                                    PrecisionInfo* info) {
  const double vstep = precision_step(opts.precision);
  if (!(opts.angle_step > 0.0) || opts.angle_step > 0.1)
    throw Error("angle step must be in (0, 0.1] radians");
  const double ls = 2.0 * std::log1p(kSigmaLogPrecision);
  const std::size_t nc = s.channel_count();
  ByteWriter w;
  w.u32(kMagicSamples);
  w.u8(kSampleCodecVersion);
  w.u64(s.size());
  write_channels(w, s.channels());
  w.u8(s.has_sigma() ? 1 : 0);
  w.u8(s.allow_negative() ? 1 : 0);
  w.f64(opts.angle_step);
  w.f64(vstep);
  w.f64(ls);
  IntEncoder enc(kSampleContexts);
  std::array<int64_t, 4> prev_angle{};
  std::vector<int64_t> prev_q(nc, 0), prev_sq(nc, 0);
  const std::array<std::span<const double>, 4> cols{s.theta_i(), s.phi_i(), s.theta_o(), s.phi_o()};
  for (std::size_t i = 0; i < s.size(); ++i) {
    for (int a = 0; a < 4; ++a) {
      const double x = cols[a][i] / opts.angle_step;
      if (!(std::abs(x) < 9e15)) throw Error("sample angle is not finite");
      const int64_t qa = std::llround(x);
      enc.put_signed(a, qa - prev_angle[a]);
      prev_angle[a] = qa;
    }
    int64_t q_prev_channel = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      const double v = s.value(c)[i];
      if (!std::isfinite(v)) throw Error("sample value is not finite");
      if (s.has_sigma()) {
        const double sg = s.sigma(c)[i];
        if (!(sg >= 0.0) || !std::isfinite(sg)) throw Error("sample sigma negative or not finite");
        const int64_t sq =
            sg > 1e-300 ? static_cast<int64_t>(std::floor(std::log(sg) / ls)) : int64_t{0};
        const double step = std::exp(static_cast<double>(sq) * ls) * kSigmaStepFraction;
        const double x = v / step;
        // A sigma of 0, or one below the value's own double resolution: the value exactly (its
        // sigma then reads back as 0).
        if (!(sg > 1e-300) || !(std::abs(x) < 9e15)) {
          enc.put(4, kExact);
          enc.put(4 + 4, std::bit_cast<uint64_t>(v));
          continue;
        }
        enc.put(4, kPositive);
        enc.put_signed(5, sq - prev_sq[c]);
        prev_sq[c] = sq;
        enc.put_signed(6, std::llround(x));
        continue;
      }
      if (v == 0.0) {
        enc.put(4, kZeroValue);
        continue;
      }
      enc.put(4, v > 0 ? kPositive : kNegative);
      const int64_t q = log_quantise(std::abs(v), vstep);
      if (c == 0) {
        enc.put_signed(7, q - prev_q[0]);
        prev_q[0] = q;
      } else {
        enc.put_signed(8, q - q_prev_channel);
      }
      q_prev_channel = q;
    }
  }
  w.block(enc.finish());
  if (info) {
    (*info)["angle_step_rad"] = opts.angle_step;
    if (s.has_sigma()) {
      (*info)["sigma_step_fraction"] = kSigmaStepFraction;
      // The kept sigma is floored on the grid: up to a whole grid step, (1 + p)^2, below sigma.
      (*info)["sigma_relative_precision"] = std::expm1(ls);
    } else {
      (*info)["value_max_relative_error"] = std::expm1(vstep / 2);
      (*info)["declared_precision"] = opts.precision;
    }
  }
  return std::move(w.data());
}

SampleSet decode_samples(std::span<const uint8_t> data, const std::string& source) {
  return guarded(source, "sample payload", [&] {
    ByteReader r(data);
    if (r.u32() != kMagicSamples) throw CorruptData("not a sample payload");
    // The sample layout is unchanged since codec version 1.
    if (const uint8_t v = r.u8(); v < 1 || v > kSampleCodecVersion)
      throw CorruptData("payload codec version " + std::to_string(v) +
                        " is not supported (this gonio reads sample payloads of codec versions "
                        "1 to " +
                        std::to_string(kSampleCodecVersion) + ")");
    const uint64_t n = r.u64();
    auto channels = read_channels(r);
    const std::size_t nc = channels.size();
    const uint8_t has_sigma = r.u8(), allow_negative = r.u8();
    if (has_sigma > 1 || allow_negative > 1) throw CorruptData("bad flag");
    const double astep = r.f64(), vstep = r.f64(), ls = r.f64();
    if (!(astep > 0 && astep <= 0.1) || !(vstep >= 1e-10 && vstep <= 2) ||
        !(ls >= 1e-10 && ls <= 2))
      throw CorruptData("quantisation step out of range");
    if (n > max_cells_for(data.size()) / (4 + nc))
      throw CorruptData("sample count not justified by the data length");
    IntDecoder dec(r.block(), kSampleContexts);
    SampleSet s(channels, has_sigma);
    s.set_allow_negative(allow_negative);
    s.resize(static_cast<std::size_t>(n));
    std::array<int64_t, 4> prev_angle{};
    std::vector<int64_t> prev_q(nc, 0), prev_sq(nc, 0);
    auto add = [](int64_t a, int64_t b) {
      int64_t out;
      if (__builtin_add_overflow(a, b, &out)) throw CorruptData("integer overflow");
      return out;
    };
    for (std::size_t i = 0; i < n; ++i) {
      double ang[4];
      for (int a = 0; a < 4; ++a) {
        prev_angle[a] = add(prev_angle[a], dec.get_signed(a));
        ang[a] = static_cast<double>(prev_angle[a]) * astep;
      }
      // Polar angles were in [0, pi/2] before rounding to the step, azimuths in [-2 pi, 2 pi].
      for (int a : {0, 2}) {
        if (!(ang[a] >= -astep && ang[a] <= kPi / 2 + astep))
          throw CorruptData("sample polar angle out of range");
        ang[a] = std::clamp(ang[a], 0.0, kPi / 2);
      }
      for (int a : {1, 3})
        if (!(std::abs(ang[a]) <= 2 * kPi + astep))
          throw CorruptData("sample azimuth out of range");
      s.set_direction(i, {ang[0], ang[1], ang[2], ang[3]});
      int64_t q_prev_channel = 0;
      for (std::size_t c = 0; c < nc; ++c) {
        const uint64_t kind = dec.get(4);
        double v = 0;
        if (has_sigma) {
          if (kind == kExact) {
            v = std::bit_cast<double>(dec.get(8));
            if (!std::isfinite(v)) throw CorruptData("non-finite value");
            s.sigma(c)[i] = 0.0;
          } else if (kind == kPositive) {
            prev_sq[c] = add(prev_sq[c], dec.get_signed(5));
            const double sg = std::exp(static_cast<double>(prev_sq[c]) * ls);
            s.sigma(c)[i] = sg;
            v = static_cast<double>(dec.get_signed(6)) * sg * kSigmaStepFraction;
          } else {
            throw CorruptData("bad value kind");
          }
        } else if (kind == kZeroValue) {
          v = 0.0;
        } else if (kind == kPositive || kind == kNegative) {
          int64_t q;
          if (c == 0) {
            q = prev_q[0] = add(prev_q[0], dec.get_signed(7));
          } else {
            q = add(q_prev_channel, dec.get_signed(8));
          }
          q_prev_channel = q;
          v = std::exp(static_cast<double>(q) * vstep);
          if (kind == kNegative) v = -v;
        } else {
          throw CorruptData("bad value kind");
        }
        s.value(c)[i] = v;
      }
    }
    dec.check_end();
    return s;
  });
}

}  // namespace gonio
