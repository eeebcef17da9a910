// The fitter's hot loops: one pass over the prepared samples evaluating the model (core's Phong
// formula, gonio/core/phong.hpp, with the fast lobe of prepared.hpp) and accumulating the cost,
// or the cost with its gradient and Gauss-Newton matrix.
#include <cmath>

#include "gonio/core/error.hpp"

#include "parallel.hpp"
#include "prepared.hpp"

namespace gonio::fit::detail {
namespace {

constexpr std::size_t kLocal = 14;  // per channel: 10 entries of the 4x4 block + 4 gradient

// rho(s) and rho'(s) of the robust loss (identity when none).
struct Robust {
  int kind = 0;  // 0 none, 1 huber, 2 cauchy
  double b = 1;  // scale squared
  explicit Robust(const std::optional<RobustLoss>& r) {
    if (r) {
      kind = r->kind == RobustLoss::Kind::Huber ? 1 : 2;
      b = r->scale * r->scale;
    }
  }
  void eval(double s, double& rho, double& rho1) const {
    if (kind == 0) {
      rho = s;
      rho1 = 1;
    } else if (kind == 1) {
      if (s <= b) {
        rho = s;
        rho1 = 1;
      } else {
        const double r = std::sqrt(s);
        rho = 2 * std::sqrt(b) * r - b;
        rho1 = std::sqrt(b) / r;
      }
    } else {
      const double q = 1 + s / b;
      rho = b * std::log(q);
      rho1 = 1 / q;
    }
  }
};

// What a pass accumulates: the cost; the cost, J'J and J'r; or the gradient covariance.
enum class Pass { Cost, Jacobian, Noise };

// NC > 0: the channel count, known at compile time; the parameters and the sums then live in
// local arrays the compiler can keep in registers (the output `acc` could alias the data).
// Good: also the goodness-of-fit sums (linear loss only), kGoodnessWidth per channel after the
// cost.
template <PhongVariant V, LossKind L, Pass Mode, std::size_t NC = 0, bool Good = false>
void accumulate(const PreparedData& d, const ChannelParams& p, const Robust& robust,
                std::size_t begin, std::size_t end, double* acc) {
  const std::size_t C = NC > 0 ? NC : d.channels;
  const bool weighted = !d.weight.empty();
  const bool has_omega = !d.omega.empty();
  constexpr bool Jac = Mode != Pass::Cost;
  constexpr std::size_t kL = NC > 0 ? NC : 1;
  static_assert(!Good || (L == LossKind::Linear && Mode == Pass::Jacobian));
  [[maybe_unused]] double sums[Jac ? kL * kLocal : 1] = {};
  [[maybe_unused]] double good[Good ? kL * kGoodnessWidth : 1] = {};
  double* Gs = acc + (Jac ? C * kLocal : 0) + 1;
  if constexpr (NC > 0 && Good) Gs = good;
  const ParamView<NC> view(p);
  const double *ka = view.ka, *kd = view.kd, *ks = view.ks, *nsv = view.ns;
  double* H = acc;
  if constexpr (NC > 0) H = sums;
  const bool shared = p.shared_ns;
  double cost = 0;
  for (std::size_t k = begin; k < end; ++k) {
    const double ci = d.cos_i[k], lc = d.log_cr[k];
    const double omega = has_omega ? d.omega[k] : 1.0;
    double lobe = shared ? lobe_of(nsv[0], lc) : 0.0;
    // One division per sample: f_r = y / (pi cos_i) for every channel.
    [[maybe_unused]] const bool lit = ci > 0;
    [[maybe_unused]] double inv_pi_ci = 0;
    if constexpr (Good) inv_pi_ci = lit ? 1.0 / (kPi * ci) : 0.0;
    for (std::size_t c = 0; c < C; ++c) {
      const double ns = nsv[c];
      if (!shared) lobe = lobe_of(ns, lc);
      const double dks = phong_lobe_term<V>(ns, ci, lobe);
      const double dns = phong_ns_term<V>(ks[c], ns, ci, lobe, lc);
      const double ym = phong_value(ka[c], kd[c], ks[c], ci, dks);
      double r, s;
      if constexpr (L == LossKind::Linear) {
        const double w = weighted ? d.weight[c][k] : 1.0;
        const double y = d.y_of(c, k), dy = ym - y;
        r = w * dy;
        s = w;
        if constexpr (Good) {
          add_goodness(Gs + c * kGoodnessWidth, dy, inv_pi_ci, lit, y, lc * ns);
        }
      } else if constexpr (L == LossKind::Log) {
        r = std::log1p(ym) - d.target[c][k];
        s = 1.0 / (1.0 + ym);
      } else {
        const double cb = std::cbrt(ym);
        r = cb - d.target[c][k];
        s = 1.0 / (3.0 * std::max(cb * cb, 1e-8));
      }
      const double sq = r * r;
      double rho = sq, rho1 = 1.0;
      if (robust.kind != 0) robust.eval(sq, rho, rho1);
      cost += omega * rho;
      if constexpr (Jac) {
        double a = omega * rho1;
        if constexpr (Mode == Pass::Noise) {
          const double nz = d.noise[c][k];
          a *= rho1 * omega * nz * nz;
        }
        const double j0 = s, j1 = s * ci, j2 = s * dks, j3 = s * dns;
        double* h = H + c * kLocal;
        const double a0 = a * j0, a1 = a * j1, a2 = a * j2, a3 = a * j3;
        h[0] += a0 * j0;
        h[1] += a0 * j1;
        h[2] += a0 * j2;
        h[3] += a0 * j3;
        h[4] += a1 * j1;
        h[5] += a1 * j2;
        h[6] += a1 * j3;
        h[7] += a2 * j2;
        h[8] += a2 * j3;
        h[9] += a3 * j3;
        h[10] += a0 * r;
        h[11] += a1 * r;
        h[12] += a2 * r;
        h[13] += a3 * r;
      }
    }
  }
  if constexpr (NC > 0 && Jac)
    for (std::size_t i = 0; i < NC * kLocal; ++i) acc[i] += sums[i];
  acc[Jac ? C * kLocal : 0] += 0.5 * cost;
  if constexpr (NC > 0 && Good)
    for (std::size_t i = 0; i < NC * kGoodnessWidth; ++i) acc[C * kLocal + 1 + i] += good[i];
}

// The Jacobian pass of the common case: the linear loss without weights (no sigma, no subsample
// weights), no robust loss and one ns shared by the NC channels. The Jacobian rows of a sample
// are then (1, cos_i, b2, ks_c b3) in every channel c, with b2 and b3 shared: the products of
// the basis are summed once per sample, and only the residual sums per channel. The same
// quantities as accumulate() up to rounding.
template <PhongVariant V, std::size_t NC, bool Good>
void accumulate_shared_unweighted(const PreparedData& d, const ChannelParams& p, std::size_t begin,
                                  std::size_t end, double* acc) {
  const ParamView<NC> view(p);
  const double *ka = view.ka, *kd = view.kd, *ks = view.ks;
  const double ns = view.ns[0];
  const bool raw = !d.raw_f.empty();
  const double* src[NC];
  for (std::size_t c = 0; c < NC; ++c) src[c] = raw ? d.raw_f[c] : d.y[c].data();
  double S[10] = {};      // sums of the products of the basis (1, cos_i, b2, b3)
  double g[NC][5] = {};   // per channel: sums of r, cos_i r, b2 r, b3 r, r^2
  double gf[NC][3] = {};  // per channel: sums of (r / (pi cos_i))^2, |y|, [y != 0]
  double lit_count = 0, peak_count = 0;
  for (std::size_t k = begin; k < end; ++k) {
    const double ci = d.cos_i[k], lc = d.log_cr[k];
    const double lobe = lobe_of(ns, lc);
    const double b2 = phong_lobe_term<V>(ns, ci, lobe);
    const double b3 = phong_ns_term<V>(1.0, ns, ci, lobe, lc);  // per unit ks
    S[0] += 1.0;
    S[1] += ci;
    S[2] += b2;
    S[3] += b3;
    S[4] += ci * ci;
    S[5] += ci * b2;
    S[6] += ci * b3;
    S[7] += b2 * b2;
    S[8] += b2 * b3;
    S[9] += b3 * b3;
    [[maybe_unused]] double inv_pi_ci = 0;
    if constexpr (Good) {
      const bool lit = ci > 0;
      inv_pi_ci = lit ? 1.0 / (kPi * ci) : 0.0;
      lit_count += lit ? 1.0 : 0.0;
      peak_count += lc * ns >= -0.6931471805599453 ? 1.0 : 0.0;
    }
    for (std::size_t c = 0; c < NC; ++c) {
      const double y = raw ? kPi * ci * src[c][k] : src[c][k];
      const double r = phong_value(ka[c], kd[c], ks[c], ci, b2) - y;
      g[c][0] += r;
      g[c][1] += ci * r;
      g[c][2] += b2 * r;
      g[c][3] += b3 * r;
      g[c][4] += r * r;
      if constexpr (Good) {
        const double rf = r * inv_pi_ci;
        gf[c][0] += rf * rf;
        gf[c][1] += std::abs(y);
        gf[c][2] += y != 0 ? 1.0 : 0.0;
      }
    }
  }
  double cost = 0;
  for (std::size_t c = 0; c < NC; ++c) {
    double* h = acc + c * kLocal;
    const double k1 = ks[c];
    h[0] += S[0];
    h[1] += S[1];
    h[2] += S[2];
    h[3] += k1 * S[3];
    h[4] += S[4];
    h[5] += S[5];
    h[6] += k1 * S[6];
    h[7] += S[7];
    h[8] += k1 * S[8];
    h[9] += k1 * k1 * S[9];
    h[10] += g[c][0];
    h[11] += g[c][1];
    h[12] += g[c][2];
    h[13] += k1 * g[c][3];
    cost += g[c][4];
    if constexpr (Good) {
      double* G = acc + NC * kLocal + 1 + c * kGoodnessWidth;
      G[0] += g[c][4];
      G[1] += gf[c][0];
      G[2] += lit_count;
      G[3] += gf[c][1];
      G[4] += gf[c][2];
      G[5] += peak_count;
    }
  }
  acc[NC * kLocal] += 0.5 * cost;
}

template <Pass Mode>
std::vector<double> run(const PreparedData& d, const ChannelParams& p, const FitOptions& opts,
                        int threads, bool with_goodness = false) {
  const Robust robust(opts.robust);
  const bool good = Mode == Pass::Jacobian && with_goodness && d.loss == LossKind::Linear;
  const bool shared_unweighted = d.loss == LossKind::Linear && d.weight.empty() &&
                                 d.omega.empty() && robust.kind == 0 && p.shared_ns &&
                                 d.channels == 3;
  const std::size_t width =
      (Mode != Pass::Cost ? d.channels * kLocal + 1 : 1) + (good ? d.channels * kGoodnessWidth : 0);
  auto body = [&](std::size_t b, std::size_t e, double* acc) {
    const bool classic = p.variant == PhongVariant::Classic;
    if constexpr (Mode == Pass::Jacobian) {
      if (shared_unweighted) {
        if (good)
          return classic
                     ? accumulate_shared_unweighted<PhongVariant::Classic, 3, true>(d, p, b, e, acc)
                     : accumulate_shared_unweighted<PhongVariant::Normalized, 3, true>(d, p, b, e,
                                                                                       acc);
        return classic
                   ? accumulate_shared_unweighted<PhongVariant::Classic, 3, false>(d, p, b, e, acc)
                   : accumulate_shared_unweighted<PhongVariant::Normalized, 3, false>(d, p, b, e,
                                                                                      acc);
      }
      if (good) {
        using enum PhongVariant;
        constexpr auto Lin = LossKind::Linear;
        if (d.channels == 3)
          return classic ? accumulate<Classic, Lin, Mode, 3, true>(d, p, robust, b, e, acc)
                         : accumulate<Normalized, Lin, Mode, 3, true>(d, p, robust, b, e, acc);
        return classic ? accumulate<Classic, Lin, Mode, 0, true>(d, p, robust, b, e, acc)
                       : accumulate<Normalized, Lin, Mode, 0, true>(d, p, robust, b, e, acc);
      }
    }
    // The common case, three channels under the linear loss, with the channel loop unrolled.
    if (d.loss == LossKind::Linear && d.channels == 3)
      return classic ? accumulate<PhongVariant::Classic, LossKind::Linear, Mode, 3>(d, p, robust, b,
                                                                                    e, acc)
                     : accumulate<PhongVariant::Normalized, LossKind::Linear, Mode, 3>(d, p, robust,
                                                                                       b, e, acc);
    switch (d.loss) {
      case LossKind::Linear:
        return classic ? accumulate<PhongVariant::Classic, LossKind::Linear, Mode>(d, p, robust, b,
                                                                                   e, acc)
                       : accumulate<PhongVariant::Normalized, LossKind::Linear, Mode>(d, p, robust,
                                                                                      b, e, acc);
      case LossKind::Log:
        return classic
                   ? accumulate<PhongVariant::Classic, LossKind::Log, Mode>(d, p, robust, b, e, acc)
                   : accumulate<PhongVariant::Normalized, LossKind::Log, Mode>(d, p, robust, b, e,
                                                                               acc);
      case LossKind::Cbrt:
        return classic ? accumulate<PhongVariant::Classic, LossKind::Cbrt, Mode>(d, p, robust, b, e,
                                                                                 acc)
                       : accumulate<PhongVariant::Normalized, LossKind::Cbrt, Mode>(d, p, robust, b,
                                                                                    e, acc);
    }
  };
  return reduce_blocks(d.n, width, threads, body);
}

}  // namespace

double evaluate_cost(const PreparedData& d, const ChannelParams& p, const FitOptions& opts,
                     int threads) {
  return run<Pass::Cost>(d, p, opts, threads)[0];
}

namespace {

NormalEquations assemble(const std::vector<double>& acc, const PreparedData& d,
                         const ChannelParams& p) {
  const std::size_t C = d.channels;
  const std::size_t P = parameter_count(C, p.shared_ns);
  NormalEquations ne;
  ne.size = P;
  ne.jtj.assign(P * P, 0.0);
  ne.jtr.assign(P, 0.0);
  ne.cost = acc[C * kLocal];
  static constexpr int kPair[4][4] = {{0, 1, 2, 3}, {1, 4, 5, 6}, {2, 5, 7, 8}, {3, 6, 8, 9}};
  for (std::size_t c = 0; c < C; ++c) {
    const double* h = acc.data() + c * kLocal;
    std::size_t g[4];
    for (std::size_t j = 0; j < 4; ++j) g[j] = global_index(C, p.shared_ns, c, j);
    for (std::size_t a = 0; a < 4; ++a) {
      ne.jtr[g[a]] += h[10 + a];
      for (std::size_t b = 0; b < 4; ++b) ne.jtj[g[a] * P + g[b]] += h[kPair[a][b]];
    }
  }
  return ne;
}

}  // namespace

NormalEquations evaluate_normal_equations(const PreparedData& d, const ChannelParams& p,
                                          const FitOptions& opts, int threads, bool with_goodness) {
  const std::vector<double> acc = run<Pass::Jacobian>(d, p, opts, threads, with_goodness);
  NormalEquations ne = assemble(acc, d, p);
  const std::size_t g0 = d.channels * kLocal + 1;
  if (acc.size() > g0) ne.goodness.assign(acc.begin() + static_cast<std::ptrdiff_t>(g0), acc.end());
  return ne;
}

NormalEquations evaluate_gradient_covariance(const PreparedData& d, const ChannelParams& p,
                                             const FitOptions& opts, int threads) {
  if (d.noise.empty()) throw Error("internal: no propagated noise for the gradient covariance");
  return assemble(run<Pass::Noise>(d, p, opts, threads), d, p);
}

}  // namespace gonio::fit::detail
