// Scattered sample payloads: per sample the four angles (deltas on the angle step) and per
// channel the value, log-quantised to the declared precision or in quarter steps of its sigma
// kept on a log grid, coded by rANS (docs/store-format.md, Samples). The layout has not changed
// since codec version 1.
#include <bit>
#include <cmath>

#include "format.hpp"
#include "gonio/store/codec.hpp"
#include "quantise.hpp"
#include "sigma.hpp"

namespace gonio::store {

using namespace codec;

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

}  // namespace gonio::store
