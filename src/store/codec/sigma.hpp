// Private to the store codec: how a table payload keeps sigma (the sigma modes), the steps of
// sigma units, and sigma mode 3, where sigma follows the decoded values (a smoothed log of the
// values plus a sparse stream of corrections) and a value step a little coarser than the finest
// leaves a few cells with half-step refinements.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "format.hpp"
#include "gonio/store/codec.hpp"
#include "predictor.hpp"
#include "quantise.hpp"

namespace gonio::store::codec {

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
inline UnitSteps unit_steps(int shift) {
  const double p = std::ldexp(1.0, -shift);
  return {2.0 * std::log1p(p), kSigmaStepFraction / (1.0 + p), ratio_table(shift)};
}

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

// The fine unit of sigma precision 2^-shift.
inline double fine_unit(int shift) {
  return std::log1p(std::ldexp(1.0, -shift)) * (1.0 - 1e-7) / kFineTolerance;
}

// ---- sigma mode 3: refined cells (refined_cells)
// --------------------------------------------------- A value step s a little coarser than the
// finest any cell needs saves log2(s / s_finest) bits at every value; the cells whose rounding on
// it would be more than an eighth of their sigma off (large positive noise) are listed with a
// half-step refinement instead, at about 16 bits each.
constexpr int kRefinementContexts = 3;  // 0 refined cells in the channel, 1 gap, 2 direction
struct RefinedStep {
  double step;
  std::vector<uint32_t> cells;  // in scan order
};

// T of every valid cell of a grid (`ratio`: value log step / fine unit), as the encoder's codec
// version smooths (parabola_sigma).
void smoothed_logs(const int32_t* q, const uint8_t* st, const GridDims& g, double ratio,
                   int32_t* t);

// Codes one channel's sigma against the smoothed logs `t` of its decoded values.
void encode_follow(IntEncoder& enc, const std::vector<double>& sigma, const uint8_t* st,
                   const int32_t* t, std::size_t cells, double fine);

// The decoder's side: one channel's sigma from its decoded values `q` (states `st`, integer
// range `range`; `ratio`: value log step / fine unit). `quadratic`: the payload's
// parabola_sigma.
void decode_follow(IntDecoder& dec, const int32_t* q, const uint8_t* st, const GridDims& g,
                   const GridRange& range, double ratio, double fine, bool quadratic,
                   std::vector<double>& sigma);

// Among a few steps a little coarser than `finest`, the one whose estimated cost (values plus
// refinements) is least, and the cells it leaves to refine.
RefinedStep refined_step(const std::vector<double>& v, const std::vector<double>& sigma,
                         const std::vector<uint8_t>& st, double finest);

// One channel's refinements: their count, then per cell the gap from the previous one and
// whether it lies half a step above its integer (1) or below (0).
void encode_refinements(IntEncoder& enc, const std::vector<uint32_t>& cells,
                        const std::vector<int32_t>& q, const std::vector<double>& v, double step);

// One channel's refinements, applied to its dequantised values.
void decode_refinements(IntDecoder& dec, const int32_t* q, const uint8_t* st, std::size_t cells,
                        double step, std::vector<double>& values);

}  // namespace gonio::store::codec
