// The grid decoder, the fast one: validity masks, predictor table and residuals of a grid
// payload, reconstructed row by row. Interior rows of plain slices take the fast path, which
// sums the predictor's row-independent taps for the whole row at once (vectorised) and keeps
// the current row's last values in registers; the other cells take the generic per-cell
// predictor. Both are the predictor of predictor.hpp. The payload's codec version selects its
// rules from kCodecFeatures.
#include <algorithm>
#include <limits>
#include <memory>

#include "gonio/core/memory.hpp"
#include "grid.hpp"

namespace gonio::store::codec {

namespace {

GONIO_VECTOR_CLONES
void row_sums(const RowInputs& in, const double* wp, uint32_t begin, uint32_t end,
              double* __restrict out) {
  const RowInputs local = in;
  double w[12];
  for (int k = 0; k < 12; ++k) w[k] = wp[k];
  for (std::size_t i = begin; i < end; ++i) out[i] = row_term(local, w, i, i + 1, i + 2);
}

// First column of the fast path: W5 exists from column 5 on.
constexpr uint32_t kFastFirst = 5;

}  // namespace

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

// `codec` chooses the rules through its row of kCodecFeatures.
void decode_grid(std::span<const uint8_t> data, const GridDims& g, std::size_t nc, uint8_t codec,
                 const GridSink& sink, std::vector<std::vector<int32_t>>* exps,
                 const RatioTable* ratio, const std::vector<std::vector<uint8_t>>* known) {
  if (!table_codec_known(codec)) throw CorruptData("unknown table codec version");
  const CodecFeatures& features = codec_features(codec);
  const bool north_first = features.north_first_fills;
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
  // The predictor table holds the row-varying contexts when some slice uses them.
  const auto weight_block = r.block();
  const bool varying_allowed = features.row_varying_weights && ByteReader(weight_block).varint() ==
                                                                   uint64_t{kVaryingWeightContexts};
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
      std::array<uint16_t, 2> row_probs = {1024, 1024};  // rows as the row above
      int last_same = 0;
      for (uint32_t i0 = 0; i0 < g.n0; ++i0)
        for (uint32_t i1 = 0; i1 < g.n1; ++i1) {
          if (features.mask_row_repeats && i1 >= 1) {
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
    const uint64_t known_flags = allowed_channel_flags(features);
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
              out[i2] = fill_value(rw, i1, i2, north_first);
              if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, north_first);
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
              base = fraction_prediction(w1, acc);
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
                out[i2] = x.push(fill_value(rw, i1, i2, north_first));
                if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, north_first);
                continue;
              }
              const int64_t acc = x.acc(part[i2], sw);
              const uint32_t e1 = i2 + 1 >= g.n2 ? i2 + 1 - g.n2 : i2 + 1;
              // fraction_context, with the prediction's part added last.
              const int64_t rv = res.get_signed(
                  fraction_context(kActivity.ctx[activity(up, i2, e1)], 0), fraction_quarter(acc));
              rmr[i2] = magnitude(rv);
              const int64_t v = fraction_prediction(x.w1, acc) + rv;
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
            out[i2] = fill_value(rw, i1, i2, north_first);
            if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, north_first);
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
              out[i2] = x.push(fill_value(rw, i1, i2, north_first));
              if (ec) const_cast<int32_t*>(ew.r)[i2] = fill_value(ew, i1, i2, north_first);
              continue;
            }
            const int64_t v = x.centred(part[i2], sw) + *rv++;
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

}  // namespace gonio::store::codec
