// Planar table payloads (isotropic and anisotropic tables alike): the choice of sigma mode and
// steps, then the value and sigma grids in the layout of that mode (docs/store-format.md,
// Quantisation and Sigma modes), and the decoder's way back to values and sigma.
#include "planar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "grid.hpp"
#include "quantise.hpp"
#include "sigma.hpp"

namespace gonio::store::codec {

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

void decode_planar(ByteReader& r, const GridDims& g, std::size_t nc, uint8_t codec,
                   uint8_t sigma_mode, std::vector<std::vector<double>>& values,
                   std::vector<std::vector<double>>& sigma) {
  const CodecFeatures& features = codec_features(codec);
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
    if (features.refined_cells) refinements.emplace(r.block(), kRefinementContexts, kTableProbBits);
    const double fine = fine_unit(follow_shift);
    sigma.assign(nc, {});
    decode_grid(value_grid, g, nc, codec, [&](std::size_t c, const int32_t* q, const uint8_t* st) {
      const GridRange range = grid_range(q, g.cells());
      dequantise(q, st, g.cells(), range, steps[c], values[c]);
      if (refinements) decode_refinements(*refinements, q, st, g.cells(), steps[c], values[c]);
      decode_follow(dec, q, st, g, range, steps[c] / fine, fine, features.parabola_sigma, sigma[c]);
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

}  // namespace gonio::store::codec
