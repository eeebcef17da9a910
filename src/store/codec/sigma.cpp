// Sigma mode 3 (sigma.hpp): the smoothing of the values' logs that sigma follows, the stream of
// corrections that keeps it within its precision, and the half-step refinements of a coarser
// value step.
#include "sigma.hpp"

#include <algorithm>
#include <limits>

namespace gonio::store::codec {

namespace {

// T is refused beyond this range, which no sane table reaches.
constexpr double kMaxT = 1e9;

// The Savitzky-Golay sum of the 7 cells from e[0], as a double: an exact integer below 2^36.
inline double parabola_sum(const double* e) {
  return 7 * e[3] + 6 * (e[2] + e[4]) + 3 * (e[1] + e[5]) - 2 * (e[0] + e[6]);
}

// The parabola's T (parabola_sigma) along an all-valid row: `e` holds the row's n integers as
// doubles with 3 wrapped cells at either end. Each sum is scaled, rounded half away from zero and
// clamped to +-kMaxT (false when one reaches it). Vectorised (AVX2 where the processor has it), so
// written without branches.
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
// With `quadratic` (parabola_sigma): where all 7 cells of the window are valid, T is instead the
// centre of the window's least-squares parabola (the Savitzky-Golay weights -2 3 6 7 6 3 -2, over
// 21), which follows a sharp lobe's curvature that the mean flattens.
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

}  // namespace

void smoothed_logs(const int32_t* q, const uint8_t* st, const GridDims& g, double ratio,
                   int32_t* t) {
  RowSmoother smooth(g.n2, ratio, kWrittenFeatures.parabola_sigma);
  for (std::size_t row = 0; row < static_cast<std::size_t>(g.n0) * g.n1; ++row)
    smooth.row(q + row * g.n2, st + row * g.n2, t + row * g.n2);
}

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

namespace {

constexpr double kRefinementBits = 16;  // the encoder's estimate of one refinement's cost
// Steps tried, as multiples of the finest; a half step stays within the bound up to a factor 2.
constexpr double kStepFactors[] = {1.0, 1.01, 1.02, 1.03, 1.04, 1.05, 1.06};
// A cell is refined when its rounding error exceeds this share of sigma / 8, which leaves room
// for the last-bit differences between the decoder's exp tables and std::exp.
constexpr double kRefineMargin = 1.0 - 1e-4;

// The refined value of a cell: half a step above or below its integer.
double refined_value(int32_t q, bool up, double step) {
  return std::exp((static_cast<double>(q) + (up ? 0.5 : -0.5)) * step);
}

}  // namespace

// Among kStepFactors x `finest`.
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

}  // namespace gonio::store::codec
