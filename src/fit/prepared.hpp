// The fitter's compact view of a sample set: per used sample the two cosines the Phong model
// needs (as cos_i and log cos_r), the per-channel targets in the loss's units and the weights.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "gonio/core/memory.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/fit.hpp"

namespace gonio::fit::detail {

using LossKind = FitLossKind;
// The kind of a loss of the table (fit_losses()); throws InvalidOption for an unknown name.
LossKind parse_loss(const std::string& name);

// log cos_r for samples whose mirror cosine is <= 0 (no lobe).
inline constexpr double kNoLobe = -1e30;

// 2^(j/128), j = 0..127, for exp_bounded.
struct Exp2Table {
  double v[128];
};
inline const Exp2Table kExp2Table = [] {
  Exp2Table t{};
  for (int j = 0; j < 128; ++j) t.v[j] = std::exp2(j / 128.0);
  return t;
}();

// e^x for |x| <= 700, within about 2 ulp of the exact value: x = (128 e + j) ln2 / 128 + r with
// |r| <= ln2 / 256 (Cody-Waite reduction), e^x = 2^e 2^(j/128) e^r, e^r by its degree-5 Taylor
// polynomial (truncation < 1e-18 relative). Inline and free of library calls so the hot loops
// pipeline it.
inline double exp_bounded(double x) {
  constexpr double k128OverLn2 = 184.6649652337873, kShift = 6755399441055744.0;  // 1.5 * 2^52
  constexpr double kHi = 0.0054152123482253955, kLo = -1.0082281460997769e-13;    // ln2 / 128
  const double n = (x * k128OverLn2 + kShift) - kShift;  // round to nearest
  const double r = (x - n * kHi) - n * kLo;
  const double p = r + r * r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0))));
  const auto ni = static_cast<std::int64_t>(n);
  const double t = kExp2Table.v[ni & 127];
  const auto bits = static_cast<std::uint64_t>((ni >> 7) + 1023) << 52;
  double scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return (t + t * p) * scale;
}

// cos_r^ns from log cos_r: exactly 0 without a lobe; exponents below -700 are clamped (the lobe
// is then < 1e-304 instead of its exact, even tinier value).
inline double lobe_of(double ns, double log_cr) {
  const double e = exp_bounded(std::clamp(ns * log_cr, -700.0, 700.0));
  return log_cr > kNoLobe ? e : 0.0;
}

// Memory for large per-sample arrays: blocks of 1 MB and more come from core's huge-page storage
// (gonio/core/memory.hpp: aligned to 2 MB and, where the system has transparent huge pages on
// request, backed by them; each first touch of a 4 KB page faults into the kernel, which on
// virtual machines costs microseconds).
inline constexpr std::size_t kLargeBlock = std::size_t{1} << 20;

// std::allocator that leaves value-initialised elements uninitialised: large per-sample arrays
// are written once in parallel instead of being zeroed first on one thread.
template <class T>
struct UninitAllocator : std::allocator<T> {
  using value_type = T;
  template <class U>
  struct rebind {
    using other = UninitAllocator<U>;
  };
  UninitAllocator() = default;
  template <class U>
  UninitAllocator(const UninitAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n * sizeof(T) < kLargeBlock) return std::allocator<T>::allocate(n);
    return static_cast<T*>(gonio::detail::huge_page_allocate(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < kLargeBlock)
      std::allocator<T>::deallocate(p, n);
    else
      gonio::detail::huge_page_free(p);
  }
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};
using SampleBuffer = std::vector<double, UninitAllocator<double>>;

struct PreparedData {
  std::size_t n = 0;         // samples used
  std::size_t channels = 0;  // C
  LossKind loss = LossKind::Linear;
  SampleBuffer cos_i, log_cr;
  // y = pi f_r cos_i per channel: either read from the source columns (raw_f, when every sample
  // is used: y = pi cos_i f) or stored compactly (y).
  std::vector<const double*> raw_f;
  std::vector<std::vector<double>> y;
  // Per channel targets in the loss's units (log1p(y) or cbrt(y)); empty for linear.
  std::vector<std::vector<double>> target;
  // Per channel residual weights 1 / sigma_y (linear loss with sigma); empty otherwise.
  std::vector<std::vector<double>> weight;
  // Per channel standard deviation of each residual propagated from the data's sigma, for the
  // losses that do not weight by sigma (log, cbrt): |d r / d y| sigma_y. Empty otherwise.
  std::vector<std::vector<double>> noise;
  // Per sample weights of a stratified subsample; empty means 1.
  std::vector<double> omega;
  // Index of each used sample in the source set; empty when all are used in order.
  std::vector<std::size_t> source_index;

  double y_of(std::size_t c, std::size_t k) const {
    return raw_f.empty() ? y[c][k] : kPi * cos_i[k] * raw_f[c][k];
  }
  double omega_of(std::size_t k) const { return omega.empty() ? 1.0 : omega[k]; }
  double total_weight() const;  // sum of omega (n for the full data)
};

struct PrepareReport {
  std::size_t excluded_theta = 0;  // above max_theta
  std::size_t excluded_sigma = 0;  // sigma_y == 0 under the sigma-weighted linear loss
};

// Validates data and options and builds the compact view. Throws Error on bad input.
PreparedData prepare(const SampleSet& data, const FitOptions& opts, int threads,
                     PrepareReport& report);

// A deterministic stratified subsample of about `size` samples: every sample with cos_r close
// to 1 (the specular peak) is kept with weight 1, the rest are drawn uniformly with weight
// 1 / probability, so weighted sums estimate the full-data sums without bias.
PreparedData subsample(const PreparedData& full, std::size_t size, int threads = 1);

// Model parameters expanded per channel.
struct ChannelParams {
  PhongVariant variant = PhongVariant::Classic;
  bool shared_ns = true;
  std::vector<double> ka, kd, ks, ns;  // ns has C entries (repeated when shared)
  static ChannelParams from(const PhongModel& m);
};

// Read-only views of a ChannelParams for the hot loops. With the channel count NC fixed at compile
// time the values are copied into this object (so the compiler can keep them in registers); with
// NC = 0 the views point at p's vectors. Not copyable: the views may point into the object.
template <std::size_t NC>
struct ParamView {
  explicit ParamView(const ChannelParams& p)
      : ka(p.ka.data()), kd(p.kd.data()), ks(p.ks.data()), ns(p.ns.data()) {
    if constexpr (NC > 0) {
      for (std::size_t c = 0; c < NC; ++c) {
        local_[0][c] = p.ka[c];
        local_[1][c] = p.kd[c];
        local_[2][c] = p.ks[c];
        local_[3][c] = p.ns[c];
      }
      ka = local_[0];
      kd = local_[1];
      ks = local_[2];
      ns = local_[3];
    }
  }
  ParamView(const ParamView&) = delete;
  ParamView& operator=(const ParamView&) = delete;

  const double *ka, *kd, *ks, *ns;

 private:
  double local_[4][NC > 0 ? NC : 1] = {};
};

// Parameter vector layout: [ka_0..ka_C-1, kd..., ks..., ns (1 or C)].
inline std::size_t parameter_count(std::size_t channels, bool shared_ns) {
  return 3 * channels + (shared_ns ? 1 : channels);
}
// Global index of local parameter j (0 ka, 1 kd, 2 ks, 3 ns) of channel c.
inline std::size_t global_index(std::size_t channels, bool shared_ns, std::size_t c,
                                std::size_t j) {
  return j < 3 ? j * channels + c : 3 * channels + (shared_ns ? 0 : c);
}

// The Gauss-Newton quantities of the cost at one point, over all residuals.
struct NormalEquations {
  std::vector<double> jtj;  // P x P, row-major, symmetric
  std::vector<double> jtr;  // P (the gradient of the cost)
  double cost = 0;
  std::size_t size = 0;  // P
  // The goodness-of-fit sums at the same point when the pass computed them (linear loss), per
  // channel kGoodnessWidth entries: [sum (y_m - y)^2, sum (f_m - f)^2, samples with cos_i > 0,
  // sum |y|, samples with y != 0, samples with cos_r^ns >= 1/2]; empty otherwise.
  std::vector<double> goodness;
  // Computed from sums at hand instead of a pass over the residuals (the cost then carries more
  // rounding): good as a starting point, not as the reported optimum.
  bool seed = false;
};
inline constexpr std::size_t kGoodnessWidth = 6;

// Adds one sample of one channel to its kGoodnessWidth goodness sums (layout above): residual dy
// of y, 1 / (pi cos_i) (0 when unlit), the measured y, and log cos_r times ns.
inline void add_goodness(double* g, double dy, double inv_pi_ci, bool lit, double y, double lc_ns) {
  g[0] += dy * dy;
  const double rf = dy * inv_pi_ci;
  g[1] += rf * rf;
  g[2] += lit ? 1.0 : 0.0;
  g[3] += std::abs(y);
  g[4] += y != 0 ? 1.0 : 0.0;
  g[5] += lc_ns >= -0.6931471805599453 ? 1.0 : 0.0;  // cos_r^ns >= 1/2
}

// The cost 1/2 sum rho(r^2), one multi-threaded pass.
double evaluate_cost(const PreparedData& d, const ChannelParams& p, const FitOptions& opts,
                     int threads);
// Cost, gradient and Gauss-Newton matrix (robust weights rho' applied), one pass; with
// `with_goodness` under the linear loss also the goodness-of-fit sums (NormalEquations::goodness).
NormalEquations evaluate_normal_equations(const PreparedData& d, const ChannelParams& p,
                                          const FitOptions& opts, int threads,
                                          bool with_goodness = false);
// The covariance of the gradient from the propagated data noise (d.noise must be set):
// sum over residuals of rho'^2 noise^2 J_k J_k^T, in jtj (the "meat" of the sandwich
// covariance H^-1 M H^-1 of an estimator whose loss does not weight by sigma).
NormalEquations evaluate_gradient_covariance(const PreparedData& d, const ChannelParams& p,
                                             const FitOptions& opts, int threads);

}  // namespace gonio::fit::detail
