// The grid predictor (src/store/codec/predictor.hpp) is one predictor: the decoder's fast path,
// which sums the row-independent taps for a whole row and adds the current row's taps cell after
// cell, gives the same accumulator and prediction as the per-cell form the encoder and the
// generic decoder use, for any weights, with and without box means and a previous channel.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "codec/predictor.hpp"

using namespace gonio::store::codec;

namespace {

std::vector<double> as_doubles(const int32_t* p, std::size_t n) {
  return std::vector<double>(p, p + n);
}

}  // namespace

TEST(Predictor, TheFastPathsSplitFormIsThePerCellPredictor) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int32_t> value(-2000000, 2000000);
  std::uniform_int_distribution<int> weight(-9000, 9000);
  for (const uint32_t n2 : {8u, 9u, 13u, 40u}) {
    const GridDims g{3, 6, n2};
    std::vector<int32_t> q(g.cells()), prev(g.cells()), boxes(g.cells());
    for (auto* v : {&q, &prev, &boxes})
      for (int32_t& x : *v) x = value(rng);
    for (const bool with_prev : {false, true})
      for (uint32_t i0 = 0; i0 < g.n0; ++i0) {
        SliceBoxes bx;
        if (i0 >= 1) bx.b1 = boxes.data() + (i0 - 1) * g.slice();
        if (i0 >= 2) bx.b2 = boxes.data() + (i0 - 2) * g.slice();
        int16_t wt[kTaps];
        for (int16_t& w : wt) w = static_cast<int16_t>(weight(rng));
        const SplitWeights sw = split_weights(wt, bx);
        for (uint32_t i1 = 2; i1 < g.n1; ++i1) {
          const Rows rw = rows_at(q.data(), g, i0, i1, bx);
          const Rows pw = rows_at(prev.data(), g, i0, i1);
          const std::vector<double> zeros(n2, 0.0);
          const std::vector<int32_t> izeros(n2, 0);
          const std::vector<double> n = as_doubles(rw.n, n2), nn = as_doubles(rw.nn, n2);
          const std::vector<double> u = rw.u ? as_doubles(rw.u, n2) : n;
          const std::vector<double> b1 = rw.b1 ? as_doubles(rw.b1, n2) : zeros;
          const std::vector<double> b2 = rw.b2 ? as_doubles(rw.b2, n2) : zeros;
          const RowInputs in{n.data(),
                             nn.data(),
                             u.data(),
                             b1.data(),
                             b2.data(),
                             with_prev ? pw.r : izeros.data(),
                             with_prev ? pw.n : izeros.data()};
          std::vector<double> part(n2);
          row_part(in, sw, 5, n2, part.data());
          for (uint32_t i2 = 5; i2 < n2; ++i2) {
            int64_t w1;
            const int64_t acc = interior_acc<false>(rw, i2, n2, wt, w1, nullptr, 0, nullptr,
                                                    with_prev ? &pw : nullptr);
            const Recent recent(rw.r, i2);
            ASSERT_EQ(recent.w1, w1);
            ASSERT_EQ(recent.acc(part[i2], sw), acc)
                << "n2 " << n2 << " cell " << i0 << "," << i1 << "," << i2;
            ASSERT_EQ(recent.centred(part[i2], sw),
                      interior_prediction<false>(rw, i2, n2, wt, nullptr, 0, nullptr,
                                                 with_prev ? &pw : nullptr));
            ASSERT_EQ(fraction_prediction(recent.w1, recent.acc(part[i2], sw)),
                      fraction_prediction(w1, acc));
          }
        }
      }
  }
}

TEST(Predictor, EveryReadableCodecVersionHasItsRowOfFeatures) {
  for (int v = 0; v < 256; ++v) {
    const auto version = static_cast<uint8_t>(v);
    EXPECT_EQ(table_codec_known(version), v >= 3 && v <= 5) << v;
    if (table_codec_known(version)) {
      EXPECT_EQ(codec_features(version).version, version);
    }
  }
  EXPECT_EQ(kCodecVersion, 5);
  // Each version may use what the one before it could, and more.
  for (uint8_t v = kOldestTableCodec + 1; v <= kCodecVersion; ++v) {
    const CodecFeatures &a = codec_features(v - 1), &b = codec_features(v);
    for (const auto m : {&CodecFeatures::mask_row_repeats, &CodecFeatures::north_first_fills,
                         &CodecFeatures::extended_boxes, &CodecFeatures::anchored_edges,
                         &CodecFeatures::row_varying_weights, &CodecFeatures::refined_cells,
                         &CodecFeatures::parabola_sigma})
      EXPECT_TRUE(!(a.*m) || b.*m) << int{v};
  }
  EXPECT_EQ(allowed_channel_flags(codec_features(3)), kFraction | kSmoothedEdges);
  EXPECT_EQ(allowed_channel_flags(codec_features(5)),
            kFraction | kSmoothedEdges | kExtendedBoxes | kAnchoredEdges);
}
