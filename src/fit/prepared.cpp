// Building the fitter's compact view of a sample set and its stratified subsample; the table of
// losses and FitOptions::validate.
#include "prepared.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <numeric>

#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"
#include "parallel.hpp"

namespace gonio::fit {

namespace {
// The fitter's losses. How to add one: see fit_losses() in gonio/fit/fit.hpp.
constexpr FitLoss kFitLosses[] = {
    {"linear", FitLossKind::Linear,
     "r = y_model - y, weighted by 1 / sigma_y when the data has sigma"},
    {"log", FitLossKind::Log, "r = log(1 + y_model) - log(1 + y): relative errors of bright lobes"},
    {"cbrt", FitLossKind::Cbrt, "r = cbrt(y_model) - cbrt(y): between linear and log"},
};
}  // namespace

std::span<const FitLoss> fit_losses() {
  return kFitLosses;
}

const FitLoss* find_fit_loss(std::string_view name) {
  for (const FitLoss& loss : kFitLosses)
    if (loss.name == name) return &loss;
  return nullptr;
}

std::string fit_loss_names() {
  std::string out;
  for (const FitLoss& loss : kFitLosses) out += (out.empty() ? "" : ", ") + std::string(loss.name);
  return out;
}

void FitOptions::validate() const {
  if (!(max_theta_deg > 0 && max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg",
                        "must be in (0, 90] degrees, got " + std::to_string(max_theta_deg));
  if (!std::isfinite(ns_max)) throw InvalidOption("ns_max", "must be finite");
  if (!(ns_min > 0 && ns_min <= ns_max))
    throw InvalidOption("ns_min", "must be > 0 and at most ns_max, got " + std::to_string(ns_min) +
                                      " with ns_max " + std::to_string(ns_max));
  (void)detail::parse_loss(loss);
  if (robust && !(robust->scale > 0 && std::isfinite(robust->scale)))
    throw InvalidOption("robust", "scale must be positive and finite");
}

}  // namespace gonio::fit

namespace gonio::fit::detail {

LossKind parse_loss(const std::string& name) {
  if (const FitLoss* loss = find_fit_loss(name)) return loss->kind;
  throw InvalidOption("loss", "must be one of " + fit_loss_names() + ", got '" + name + "'");
}

double PreparedData::total_weight() const {
  if (omega.empty()) return static_cast<double>(n);
  return std::accumulate(omega.begin(), omega.end(), 0.0);
}

ChannelParams ChannelParams::from(const PhongModel& m) {
  ChannelParams p;
  p.variant = m.variant;
  p.shared_ns = m.shared_ns();
  p.ka = m.ka;
  p.kd = m.kd;
  p.ks = m.ks;
  p.ns.resize(m.channels());
  for (std::size_t c = 0; c < m.channels(); ++c) p.ns[c] = m.ns_of(c);
  return p;
}

namespace {

// sin and cos of x within about 1 ulp, inline and free of library calls for |x| <= 1e5 (the
// angles of sample files): reduction by pi/2 in three parts (Cody-Waite; the first part has 33
// bits so n * part is exact) and the fdlibm kernels on |r| <= pi/4. Larger |x| use libm.
inline void sincos_of(double x, double& s, double& c) {
  if (!(std::abs(x) <= 1e5)) {
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  constexpr double k2OverPi = 6.36619772367581382433e-01;
  constexpr double kP1 = 1.57079632673412561417e+00, kP2 = 6.07710050630396597660e-11,
                   kP3 = 2.02226624871116645580e-21;
  // Round to nearest (even) by adding and removing 1.5 * 2^52: what nearbyint gives in the
  // default rounding mode for |x * 2/pi| < 2^51, without its library call.
  constexpr double kShift = 6755399441055744.0;
  const double n = (x * k2OverPi + kShift) - kShift;
  const double r = ((x - n * kP1) - n * kP2) - n * kP3;
  const double z = r * r;
  const double sp =
      -1.66666666666666324348e-01 +
      z * (8.33333333332248946124e-03 +
           z * (-1.98412698298579493134e-04 +
                z * (2.75573137070700676789e-06 +
                     z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10))));
  const double cp =
      4.16666666666666019037e-02 +
      z * (-1.38888888888741095749e-03 +
           z * (2.48015872894767294178e-05 +
                z * (-2.75573143513906633035e-07 +
                     z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11))));
  const double sr = r + r * z * sp;
  const double hz = 0.5 * z, w = 1.0 - hz;
  const double cr = w + (((1.0 - w) - hz) + z * z * cp);
  const auto q = static_cast<unsigned>(static_cast<long long>(n)) & 3u;
  const double s0 = (q & 1u) ? cr : sr, c0 = (q & 1u) ? sr : cr;
  s = (q & 2u) ? -s0 : s0;
  c = ((q + 1u) & 2u) ? -c0 : c0;
}

// log x for finite x > 0 within 1 ulp, inline and free of library calls (fdlibm's __ieee754_log:
// x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)), log(1 + f) = 2 atanh(s), s = f / (2 + f),
// by a degree-14 polynomial in s). Subnormal x use libm.
inline double log_of(double x) {
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  if (bits < (std::uint64_t{1} << 52)) return std::log(x);
  // Bias the mantissa so that 1 + f lands in [sqrt(2)/2, sqrt(2)): add the distance from
  // sqrt(2) to 2 in the high mantissa bits before taking the exponent.
  constexpr std::uint64_t kSqrt2Offset = 0x00095f6400000000ull;  // fdlibm: 0x95f64 in the high word
  const std::uint64_t shifted = bits + kSqrt2Offset;
  const auto k = static_cast<int>(shifted >> 52) - 1023;
  const std::uint64_t mbits = bits - (static_cast<std::uint64_t>(k) << 52);
  double m;
  std::memcpy(&m, &mbits, sizeof m);
  const double f = m - 1.0;
  const double hfsq = 0.5 * f * f;
  const double s = f / (2.0 + f);
  const double z = s * s, w = z * z;
  const double t1 = w * (3.999999999940941908e-01 +
                         w * (2.222219843214978396e-01 + w * 1.531383769920937332e-01));
  const double t2 = z * (6.666666666666735130e-01 +
                         w * (2.857142874366239149e-01 +
                              w * (1.818357216161805012e-01 + w * 1.479819860511658591e-01)));
  const double R = t2 + t1;
  const double dk = k;
  constexpr double kLn2Hi = 6.93147180369123816490e-01, kLn2Lo = 1.90821492927058770002e-10;
  return dk * kLn2Hi - ((hfsq - (s * (hfsq + R) + dk * kLn2Lo)) - f);
}

}  // namespace

PreparedData prepare(const SampleSet& data, const FitOptions& opts, int threads,
                     PrepareReport& report) {
  opts.validate();
  PreparedData d;
  d.loss = parse_loss(opts.loss);
  d.channels = data.channel_count();
  const std::size_t C = d.channels;
  if (C == 0) throw Error("cannot fit: the data has no channels");
  if (data.empty()) throw Error("cannot fit: the data has no samples");
  const std::size_t N = data.size();
  const bool weighted = d.loss == LossKind::Linear && data.has_sigma();
  const double max_theta = deg_to_rad(opts.max_theta_deg) * (1 + 1e-12);

  // Pass 1 (parallel): geometry for every sample, and whether it is used.
  SampleBuffer cos_i(N), log_cr(N);
  std::vector<unsigned char, UninitAllocator<unsigned char>> used(N);
  auto ti = data.theta_i(), pi_ = data.phi_i(), to = data.theta_o(), po = data.phi_o();
  // Values and sigmas are checked in the same pass; the first bad one (in sample order per
  // channel) is then found and named by the serial loop below.
  std::vector<const double*> vals(C), sigs;
  for (std::size_t c = 0; c < C; ++c) vals[c] = data.value(c).data();
  if (data.has_sigma())
    for (std::size_t c = 0; c < C; ++c) sigs.push_back(data.sigma(c).data());
  std::atomic<bool> any_bad{false};
  std::atomic<std::size_t> excluded{0};  // above max_theta
  parallel_for((N + kBlockSize - 1) / kBlockSize, threads, [&](std::size_t b) {
    const std::size_t end = std::min(N, (b + 1) * kBlockSize);
    for (std::size_t k = b * kBlockSize; k < end; ++k) {
      const double a = ti[k], o = to[k], dphi = po[k] - pi_[k];
      if (!std::isfinite(a) || !std::isfinite(o) || !std::isfinite(dphi))
        throw Error("cannot fit: sample " + std::to_string(k) + " has a non-finite angle");
      double ci, si, co, so, sd, cd;
      sincos_of(a, si, ci);
      sincos_of(o, so, co);
      sincos_of(dphi, sd, cd);
      const double cr = ci * co - si * so * cd;
      cos_i[k] = ci > 0 ? ci : 0.0;
      log_cr[k] = cr > 0 ? log_of(cr) : kNoLobe;
      used[k] = a <= max_theta && o <= max_theta && a >= 0 && o >= 0;
    }
    std::size_t unused = 0;
    for (std::size_t k = b * kBlockSize; k < end; ++k) unused += used[k] ? 0 : 1;
    if (unused > 0) excluded += unused;
    bool bad = false;
    for (std::size_t c = 0; c < C; ++c) {
      const double* v = vals[c];
      for (std::size_t k = b * kBlockSize; k < end; ++k) bad |= !std::isfinite(v[k]);
    }
    for (const double* s : sigs)
      for (std::size_t k = b * kBlockSize; k < end; ++k) bad |= !(std::isfinite(s[k]) && s[k] >= 0);
    if (bad) any_bad = true;
  });
  for (std::size_t c = 0; c < C && any_bad; ++c) {
    auto v = data.value(c);
    for (std::size_t k = 0; k < N; ++k)
      if (!std::isfinite(v[k]))
        throw Error("cannot fit: sample " + std::to_string(k) + " channel '" +
                    data.channels()[c].name + "' has a non-finite value");
    if (data.has_sigma()) {
      auto s = data.sigma(c);
      for (std::size_t k = 0; k < N; ++k)
        if (!std::isfinite(s[k]) || s[k] < 0)
          throw Error("cannot fit: sample " + std::to_string(k) + " channel '" +
                      data.channels()[c].name + "' has an invalid sigma");
    }
  }
  std::size_t excluded_sigma = 0;
  if (weighted) {
    for (std::size_t k = 0; k < N; ++k) {
      if (!used[k]) continue;
      for (std::size_t c = 0; c < C; ++c)
        if (!(data.sigma(c)[k] * cos_i[k] > 0)) {
          used[k] = 0;
          ++excluded_sigma;
          break;
        }
    }
  }
  report.excluded_theta += excluded;
  report.excluded_sigma += excluded_sigma;
  const std::size_t n = N - excluded - excluded_sigma;
  if (n == 0)
    throw Error("cannot fit: no sample is usable (" + std::to_string(report.excluded_theta) +
                " above max_theta " + std::to_string(opts.max_theta_deg) + " deg, " +
                std::to_string(report.excluded_sigma) + " with zero sigma)");
  d.n = n;
  const bool all_used = n == N;
  if (all_used) {
    d.cos_i = std::move(cos_i);
    d.log_cr = std::move(log_cr);
  } else {
    d.source_index.reserve(n);
    for (std::size_t k = 0; k < N; ++k)
      if (used[k]) d.source_index.push_back(k);
    d.cos_i.resize(n);
    d.log_cr.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      d.cos_i[j] = cos_i[d.source_index[j]];
      d.log_cr[j] = log_cr[d.source_index[j]];
    }
    SampleBuffer().swap(cos_i);
    SampleBuffer().swap(log_cr);
  }
  auto src = [&](std::size_t j) { return all_used ? j : d.source_index[j]; };

  if (all_used && d.loss == LossKind::Linear) {
    for (std::size_t c = 0; c < C; ++c) d.raw_f.push_back(data.value(c).data());
  } else if (d.loss == LossKind::Linear) {
    d.y.assign(C, std::vector<double>(n));
    for (std::size_t c = 0; c < C; ++c) {
      auto v = data.value(c);
      for (std::size_t j = 0; j < n; ++j) d.y[c][j] = kPi * d.cos_i[j] * v[src(j)];
    }
  } else {
    d.target.assign(C, std::vector<double>(n));
    for (std::size_t c = 0; c < C; ++c) {
      auto v = data.value(c);
      for (std::size_t j = 0; j < n; ++j) {
        const double y = kPi * d.cos_i[j] * v[src(j)];
        if (d.loss == LossKind::Log) {
          if (!(y > -1))
            throw Error("cannot fit with the log loss: sample " + std::to_string(src(j)) +
                        " channel '" + data.channels()[c].name + "' has y = pi f_r cos_i <= -1");
          d.target[c][j] = std::log1p(y);
        } else {
          d.target[c][j] = std::cbrt(y);
        }
      }
    }
  }
  if (data.has_sigma() && d.loss != LossKind::Linear) {
    // Delta method: r = g(y_m) - g(y) moves by g'(y) sigma_y. For cbrt, g' is unbounded at
    // y = 0; below |y| = sigma_y the spread of cbrt(y + e) is about sigma_y^(1/3) / 3, which
    // max(|y|, sigma_y) in g' gives.
    d.noise.assign(C, std::vector<double>(n));
    for (std::size_t c = 0; c < C; ++c) {
      auto s = data.sigma(c);
      for (std::size_t j = 0; j < n; ++j) {
        const double sy = kPi * s[src(j)] * d.cos_i[j];
        if (d.loss == LossKind::Log) {
          d.noise[c][j] = sy / std::exp(d.target[c][j]);  // 1 / (1 + y)
        } else {
          const double t = d.target[c][j];
          const double a = std::cbrt(std::max(std::abs(t * t * t), sy));
          d.noise[c][j] = sy > 0 ? sy / (3.0 * a * a) : 0.0;
        }
      }
    }
  }
  if (weighted) {
    d.weight.assign(C, std::vector<double>(n));
    for (std::size_t c = 0; c < C; ++c) {
      auto s = data.sigma(c);
      for (std::size_t j = 0; j < n; ++j) d.weight[c][j] = 1.0 / (kPi * s[src(j)] * d.cos_i[j]);
    }
  }
  return d;
}

PreparedData subsample(const PreparedData& full, std::size_t size, int threads) {
  const std::size_t N = full.n, C = full.channels;
  // Peak stratum: the samples with the largest cos_r, about a quarter of the budget, found by a
  // histogram of -log cos_r over keys that grow with it (the top bits of its IEEE pattern: 16
  // bins per octave).
  const std::size_t peak_budget = size / 4;
  constexpr std::size_t kKeys = std::size_t{1} << 15;
  auto key_of = [](double lc) -> std::uint16_t {
    if (lc <= kNoLobe) return kKeys - 1;
    const double x = std::max(-lc, 0x1p-1000);
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    return static_cast<std::uint16_t>(
        std::min<std::size_t>(static_cast<std::size_t>(bits >> 48), kKeys - 2));
  };
  // The keys, and their histogram (per worker, then summed: counts are exact in any order).
  const std::size_t blocks = (N + kBlockSize - 1) / kBlockSize;
  const std::size_t workers = std::max<std::size_t>(
      1, std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), blocks));
  std::vector<std::uint16_t, UninitAllocator<std::uint16_t>> key(N);
  std::vector<std::vector<std::size_t>> hists(workers);
  parallel_for(workers, static_cast<int>(workers), [&](std::size_t w) {
    std::vector<std::size_t>& h = hists[w];
    h.assign(kKeys, 0);
    for (std::size_t b = w * blocks / workers; b < (w + 1) * blocks / workers; ++b) {
      const std::size_t end = std::min(N, (b + 1) * kBlockSize);
      for (std::size_t k = b * kBlockSize; k < end; ++k) ++h[key[k] = key_of(full.log_cr[k])];
    }
  });
  std::vector<std::size_t>& hist = hists[0];
  for (std::size_t w = 1; w < workers; ++w)
    for (std::size_t i = 0; i < kKeys; ++i) hist[i] += hists[w][i];
  std::size_t last_peak_key = 0, peak_count = 0;
  bool any_peak = false;
  for (std::size_t b = 0; b + 1 < kKeys; ++b) {
    if (peak_count + hist[b] > peak_budget) break;
    peak_count += hist[b];
    last_peak_key = b;
    any_peak = true;
  }
  const std::size_t rest = N - peak_count;
  const double p =
      rest == 0 ? 1.0
                : std::min(1.0, static_cast<double>(size - peak_count) / static_cast<double>(rest));
  const CounterRng rng(0x5eed, stream_id("fit.subsample"));
  // The picks of each block (in sample order), then concatenated in block order.
  std::vector<std::vector<std::uint32_t>> picks(blocks);
  std::vector<std::vector<double>> omegas(blocks);
  parallel_for(blocks, threads, [&](std::size_t b) {
    const std::size_t end = std::min(N, (b + 1) * kBlockSize);
    for (std::size_t k = b * kBlockSize; k < end; ++k) {
      if (any_peak && key[k] <= last_peak_key) {
        picks[b].push_back(static_cast<std::uint32_t>(k - b * kBlockSize));
        omegas[b].push_back(1.0);
      } else if (rng.uniform(k) < p) {
        picks[b].push_back(static_cast<std::uint32_t>(k - b * kBlockSize));
        omegas[b].push_back(1.0 / p);
      }
    }
  });
  std::vector<std::size_t> pick;
  PreparedData s;
  pick.reserve(size + size / 8);
  s.omega.reserve(size + size / 8);
  for (std::size_t b = 0; b < blocks; ++b) {
    for (std::uint32_t i : picks[b]) pick.push_back(b * kBlockSize + i);
    s.omega.insert(s.omega.end(), omegas[b].begin(), omegas[b].end());
  }
  s.n = pick.size();
  s.channels = C;
  s.loss = full.loss;
  s.cos_i.resize(s.n);
  s.log_cr.resize(s.n);
  s.y.assign(C, std::vector<double>(s.n));
  if (!full.target.empty()) s.target.assign(C, std::vector<double>(s.n));
  if (!full.weight.empty()) s.weight.assign(C, std::vector<double>(s.n));
  for (std::size_t j = 0; j < s.n; ++j) {
    const std::size_t k = pick[j];
    s.cos_i[j] = full.cos_i[k];
    s.log_cr[j] = full.log_cr[k];
    for (std::size_t c = 0; c < C; ++c) {
      if (!full.target.empty()) {
        s.target[c][j] = full.target[c][k];
        const double t = full.target[c][k];
        s.y[c][j] = full.loss == LossKind::Log ? std::expm1(t) : t * t * t;
      } else {
        s.y[c][j] = full.y_of(c, k);
      }
      if (!full.weight.empty()) s.weight[c][j] = full.weight[c][k];
    }
  }
  return s;
}

}  // namespace gonio::fit::detail
