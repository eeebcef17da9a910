// The grid encoder: per slice, least-squares fits of the predictor's weights (constant, in the
// cells' sigma units, or varying along the rows) on a subsample of the slice, the choice of the
// cheapest residual model, edge predictor and box means per channel, then the validity masks,
// the predictor table and the residuals, entropy-coded (docs/store-format.md, Grids). It writes
// the features of kCodecVersion (kWrittenFeatures).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "gonio/core/parallel.hpp"
#include "grid.hpp"

namespace gonio::store::codec {

namespace {

// A slice's predictor is fitted on about this many cells (a regular subsample of larger slices):
// they fix 15 weights as well as all the cells do, at a fraction of the encoding time.
constexpr std::size_t kTrainingCells = 3000;
// Row-varying weights (three times as many) are fitted on more.
constexpr std::size_t kVaryingTrainingCells = 6000;
// The encoder's estimate of the extra bits a row-varying slice's weights cost.
constexpr double kVaryingWeightBits = 2 * kTaps * 10;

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

}  // namespace

void fill_cells(int32_t* qc, const uint8_t* st, const GridDims& g) {
  std::size_t idx = 0;
  for (uint32_t i0 = 0; i0 < g.n0; ++i0)
    for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
      const Rows rw = rows_at(qc, g, i0, i1);
      for (uint32_t i2 = 0; i2 < g.n2; ++i2, ++idx)
        if (st[idx] != kValid) qc[idx] = fill_value(rw, i1, i2, kWrittenFeatures.north_first_fills);
    }
}

namespace {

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
        const int64_t rc = v - centred_prediction(w1, acc);
        record(kCentred, residual_context(rmr[kCentred], i1, i2, g.n2), rc);
        rmr[kCentred][i2] = magnitude(rc);
        const int64_t rf = v - fraction_prediction(w1, acc);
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

}  // namespace

std::vector<uint8_t> encode_grid(const GridDims& g, std::vector<std::vector<int32_t>> q,
                                 const std::vector<std::vector<uint8_t>>& state,
                                 std::vector<std::vector<int32_t>> exps, const RatioTable* ratio,
                                 const std::vector<std::vector<uint8_t>>* known, bool row_varying) {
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

}  // namespace gonio::store::codec
