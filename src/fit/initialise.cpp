// The initialisation: exact non-negative linear solves for fixed ns, a log-grid scan of ns and a
// golden-section refinement of the best candidates.
#include "initialise.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "gonio/core/error.hpp"
#include "parallel.hpp"

namespace gonio::fit::detail {

double nnls3(const std::array<double, 9>& G, const std::array<double, 3>& h, double yy,
             std::array<double, 3>& x) {
  double best = 0.5 * yy;
  x = {0, 0, 0};
  const double scale = std::max({G[0], G[4], G[8], 1e-300});
  for (int mask = 1; mask < 8; ++mask) {
    int idx[3], m = 0;
    for (int j = 0; j < 3; ++j)
      if (mask & (1 << j)) idx[m++] = j;
    // Cholesky of the m x m submatrix.
    double L[3][3] = {};
    bool ok = true;
    for (int a = 0; a < m && ok; ++a) {
      for (int b = 0; b <= a; ++b) {
        double s = G[idx[a] * 3 + idx[b]];
        for (int k = 0; k < b; ++k) s -= L[a][k] * L[b][k];
        if (a == b) {
          if (!(s > 1e-13 * std::max(G[idx[a] * 3 + idx[a]], 1e-300)) || !(s > 1e-300 * scale)) {
            ok = false;
            break;
          }
          L[a][a] = std::sqrt(s);
        } else {
          L[a][b] = s / L[b][b];
        }
      }
    }
    if (!ok) continue;
    double z[3] = {0, 0, 0}, sol[3] = {0, 0, 0};
    for (int a = 0; a < m; ++a) {
      double s = h[idx[a]];
      for (int k = 0; k < a; ++k) s -= L[a][k] * z[k];
      z[a] = s / L[a][a];
    }
    for (int a = m - 1; a >= 0; --a) {
      double s = z[a];
      for (int k = a + 1; k < m; ++k) s -= L[k][a] * sol[k];
      sol[a] = s / L[a][a];
    }
    bool feasible = true;
    for (int a = 0; a < m; ++a) feasible = feasible && sol[a] >= 0 && std::isfinite(sol[a]);
    if (!feasible) continue;
    std::array<double, 3> cand{0, 0, 0};
    for (int a = 0; a < m; ++a) cand[idx[a]] = sol[a];
    // Cost from the full quadratic (robust to rounding in the reduced form).
    double quad = 0, lin = 0;
    for (int a = 0; a < 3; ++a) {
      lin += h[a] * cand[a];
      for (int b = 0; b < 3; ++b) quad += cand[a] * G[a * 3 + b] * cand[b];
    }
    const double cost = 0.5 * (yy - 2 * lin + quad);
    if (cost < best) {
      best = cost;
      x = cand;
    }
  }
  return std::max(best, 0.0);
}

namespace {

// Squared linearisation weight of sample k, channel c.
double lin_weight2(const PreparedData& d, std::size_t c, std::size_t k, double cbrt_floor) {
  double w = 1.0;
  if (!d.weight.empty()) {
    w = d.weight[c][k];
  } else if (d.loss == LossKind::Log) {
    w = 1.0 / (1.0 + d.y_of(c, k));
  } else if (d.loss == LossKind::Cbrt) {
    const double cb = std::max(std::abs(std::cbrt(d.y_of(c, k))), cbrt_floor);
    w = 1.0 / (3.0 * cb * cb);
  }
  return d.omega_of(k) * w * w;
}

// Per channel: [S11 S1c S1B Scc ScB SBB h1 hc hB yy].
constexpr std::size_t kSums = 10;

double cbrt_floor_of(const PreparedData& d) {
  if (d.loss != LossKind::Cbrt) return 0;
  double s = 0;
  for (std::size_t c = 0; c < d.channels; ++c)
    for (std::size_t k = 0; k < d.n; ++k) s += std::abs(d.y_of(c, k));
  const double mean = s / static_cast<double>(std::max<std::size_t>(1, d.n * d.channels));
  return std::cbrt(std::max(0.05 * mean, 1e-12));
}

}  // namespace

// The profile sums of samples [b, e) under the linear loss without sigma weights, where the
// weight of a sample (omega, or 1) is the same in every channel: the six sums of the basis
// functions alone are accumulated once and copied to each channel. The same values, in the same
// order, as the general loop. NC > 0: the channel count, known at compile time.
// NS: also the sums of L = dB / dns (ns_sums), kNsSums per channel after the profile sums.
template <std::size_t NC, bool Classic, bool NS>
void unweighted_profile_block(const PreparedData& d, double ns, std::size_t b, std::size_t e,
                              double* acc) {
  const std::size_t C = NC > 0 ? NC : d.channels;
  constexpr std::size_t kL = NC > 0 ? NC : 1;
  const bool has_omega = !d.omega.empty();
  double basis[6] = {};
  [[maybe_unused]] double lsum[4] = {};  // L, cos_i L, B L, L^2
  [[maybe_unused]] double local[kL * 5] = {};
  double* hy = local;
  std::vector<double> dyn;
  if constexpr (NC == 0) {
    dyn.assign(C * 5, 0.0);
    hy = dyn.data();
  }
  // y from the raw columns (pi cos_i f) or stored.
  const bool raw = !d.raw_f.empty();
  for (std::size_t k = b; k < e; ++k) {
    const double ci = d.cos_i[k];
    const double lc = d.log_cr[k], lobe = lobe_of(ns, lc);
    constexpr PhongVariant V = Classic ? PhongVariant::Classic : PhongVariant::Normalized;
    const double B = phong_lobe_term<V>(ns, ci, lobe);
    [[maybe_unused]] double L = 0;
    if constexpr (NS) {
      L = phong_ns_term<V>(1.0, ns, ci, lobe, lc);  // per unit ks
      lsum[0] += L;
      lsum[1] += ci * L;
      lsum[2] += B * L;
      lsum[3] += L * L;
    }
    const double w2 = has_omega ? d.omega[k] : 1.0;
    basis[0] += w2;
    basis[1] += w2 * ci;
    basis[2] += w2 * B;
    basis[3] += w2 * ci * ci;
    basis[4] += w2 * ci * B;
    basis[5] += w2 * B * B;
    for (std::size_t c = 0; c < C; ++c) {
      const double y = raw ? kPi * ci * d.raw_f[c][k] : d.y[c][k];
      double* a = hy + c * 5;
      a[0] += w2 * y;
      a[1] += w2 * ci * y;
      a[2] += w2 * B * y;
      a[3] += w2 * y * y;
      if constexpr (NS) a[4] += L * y;
    }
  }
  for (std::size_t c = 0; c < C; ++c) {
    double* a = acc + c * kSums;
    for (std::size_t j = 0; j < 6; ++j) a[j] += basis[j];
    for (std::size_t j = 0; j < 4; ++j) a[6 + j] += hy[c * 5 + j];
    if constexpr (NS) {
      double* l = acc + C * kSums + c * kNsSums;
      for (std::size_t j = 0; j < 4; ++j) l[j] += lsum[j];
      l[4] += hy[c * 5 + 4];
    }
  }
}

ProfilePoint evaluate_profile(const PreparedData& d, PhongVariant variant, double ns, int threads,
                              bool ns_sums) {
  const std::size_t C = d.channels;
  const double floor = cbrt_floor_of(d);
  const bool classic = variant == PhongVariant::Classic;
  const bool unweighted = d.loss == LossKind::Linear && d.weight.empty();
  const bool with_ns = unweighted && ns_sums && d.omega.empty();
  const std::vector<double> s = reduce_blocks(
      d.n, C * kSums + (with_ns ? C * kNsSums : 0), threads,
      [&](std::size_t b, std::size_t e, double* acc) {
        if (with_ns) {
          if (C == 3)
            return classic ? unweighted_profile_block<3, true, true>(d, ns, b, e, acc)
                           : unweighted_profile_block<3, false, true>(d, ns, b, e, acc);
          return classic ? unweighted_profile_block<0, true, true>(d, ns, b, e, acc)
                         : unweighted_profile_block<0, false, true>(d, ns, b, e, acc);
        }
        if (unweighted) {
          if (C == 3)
            return classic ? unweighted_profile_block<3, true, false>(d, ns, b, e, acc)
                           : unweighted_profile_block<3, false, false>(d, ns, b, e, acc);
          return classic ? unweighted_profile_block<0, true, false>(d, ns, b, e, acc)
                         : unweighted_profile_block<0, false, false>(d, ns, b, e, acc);
        }
        for (std::size_t k = b; k < e; ++k) {
          const double ci = d.cos_i[k];
          const double B = phong_lobe_term(variant, ns, ci, lobe_of(ns, d.log_cr[k]));
          for (std::size_t c = 0; c < C; ++c) {
            const double w2 = lin_weight2(d, c, k, floor), y = d.y_of(c, k);
            double* a = acc + c * kSums;
            a[0] += w2;
            a[1] += w2 * ci;
            a[2] += w2 * B;
            a[3] += w2 * ci * ci;
            a[4] += w2 * ci * B;
            a[5] += w2 * B * B;
            a[6] += w2 * y;
            a[7] += w2 * ci * y;
            a[8] += w2 * B * y;
            a[9] += w2 * y * y;
          }
        }
      });
  ProfilePoint p;
  p.channel_cost.resize(C);
  p.coef.resize(C);
  for (std::size_t c = 0; c < C; ++c) {
    const double* a = s.data() + c * kSums;
    const std::array<double, 9> G{a[0], a[1], a[2], a[1], a[3], a[4], a[2], a[4], a[5]};
    const std::array<double, 3> h{a[6], a[7], a[8]};
    p.channel_cost[c] = nnls3(G, h, a[9], p.coef[c]);
    p.cost += p.channel_cost[c];
  }
  if (with_ns) {
    p.sums.assign(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(C * kSums));
    p.ns_sums.assign(s.begin() + static_cast<std::ptrdiff_t>(C * kSums), s.end());
  }
  return p;
}

NormalEquations seed_normal_equations(const ProfilePoint& p, const PhongModel& m) {
  const std::size_t C = m.channels();
  const std::size_t P = parameter_count(C, m.shared_ns());
  if (!m.shared_ns() || p.ns_sums.size() != C * kNsSums || p.sums.size() != C * kSums)
    throw Error("internal: seed normal equations need the ns sums of a shared-ns profile");
  NormalEquations ne;
  ne.size = P;
  ne.jtj.assign(P * P, 0.0);
  ne.jtr.assign(P, 0.0);
  for (std::size_t c = 0; c < C; ++c) {
    const double* a = p.sums.data() + c * kSums;  // [1, ci, B, ci^2, ci B, B^2, y, ci y, B y, y^2]
    const double* l = p.ns_sums.data() + c * kNsSums;  // [L, ci L, B L, L^2, L y]
    const double ka = m.ka[c], kd = m.kd[c], ks = m.ks[c];
    // Jacobian row (1, ci, B, ks L) of the residual ka + kd ci + ks B - y.
    const double H[4][4] = {{a[0], a[1], a[2], ks * l[0]},
                            {a[1], a[3], a[4], ks * l[1]},
                            {a[2], a[4], a[5], ks * l[2]},
                            {ks * l[0], ks * l[1], ks * l[2], ks * ks * l[3]}};
    const double g[4] = {
        ka * a[0] + kd * a[1] + ks * a[2] - a[6], ka * a[1] + kd * a[3] + ks * a[4] - a[7],
        ka * a[2] + kd * a[4] + ks * a[5] - a[8], ks * (ka * l[0] + kd * l[1] + ks * l[2] - l[4])};
    std::size_t gi[4];
    for (std::size_t j = 0; j < 4; ++j) gi[j] = global_index(C, true, c, j);
    for (std::size_t i = 0; i < 4; ++i) {
      ne.jtr[gi[i]] += g[i];
      for (std::size_t j = 0; j < 4; ++j) ne.jtj[gi[i] * P + gi[j]] += H[i][j];
    }
    const double x[3] = {ka, kd, ks};
    const double G[3][3] = {{a[0], a[1], a[2]}, {a[1], a[3], a[4]}, {a[2], a[4], a[5]}};
    double quad = 0, lin = 0;
    for (int i = 0; i < 3; ++i) {
      lin += x[i] * a[6 + i];
      for (int j = 0; j < 3; ++j) quad += x[i] * G[i][j] * x[j];
    }
    ne.cost += std::max(0.0, 0.5 * (a[9] - 2 * lin + quad));
  }
  ne.seed = true;
  return ne;
}

namespace {

// Golden-section search of f over [lo, hi] (in log ns), until the bracket is narrower than
// `tolerance` or after `iterations` steps.
template <class F>
double golden(double lo, double hi, const F& f, double tolerance, int iterations) {
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = lo, b = hi;
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double f1 = f(x1), f2 = f(x2);
  for (int i = 0; i < iterations && b - a > tolerance; ++i) {
    if (f1 <= f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - g * (b - a);
      f1 = f(x1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + g * (b - a);
      f2 = f(x2);
    }
  }
  return f1 <= f2 ? x1 : x2;
}

// The bracket width in log ns at which the golden-section search stops: ns to a relative 1e-5,
// far finer than the refinement that follows needs as its start.
constexpr double kGoldenTolerance = 1e-5;

// Candidate minima of a profile sampled on the grid: local minima within 2 % of the best, at
// most three, best first.
std::vector<std::size_t> candidates(const std::vector<double>& cost) {
  const std::size_t K = cost.size();
  std::vector<std::size_t> mins;
  for (std::size_t i = 0; i < K; ++i) {
    const bool left = i == 0 || cost[i] <= cost[i - 1];
    const bool right = i + 1 == K || cost[i] <= cost[i + 1];
    if (left && right) mins.push_back(i);
  }
  std::stable_sort(mins.begin(), mins.end(),
                   [&](std::size_t a, std::size_t b) { return cost[a] < cost[b]; });
  std::vector<std::size_t> out;
  for (std::size_t i : mins) {
    if (out.size() == 3) break;
    if (!out.empty() && cost[i] > cost[out[0]] * 1.02 + 1e-300) break;
    // Skip plateaus next to an accepted minimum.
    bool near = false;
    for (std::size_t j : out) near = near || (i > j ? i - j : j - i) <= 1;
    if (!near) out.push_back(i);
  }
  if (out.empty()) out.push_back(0);
  return out;
}

}  // namespace

PhongModel initial_model(const PreparedData& sub, const PreparedData* full, const FitOptions& opts,
                         int threads, std::optional<NormalEquations>* seed) {
  // The full-data profiles also sum what the Gauss-Newton quantities at their point need.
  const bool seedable = seed && full && full->loss == LossKind::Linear && full->weight.empty() &&
                        full->omega.empty() && !opts.robust && opts.shared_ns;
  const std::size_t C = sub.channels;
  const double u_lo = std::log(opts.ns_min), u_hi = std::log(opts.ns_max);
  const std::size_t K = u_hi > u_lo ? 48 : 1;
  std::vector<double> grid(K);
  for (std::size_t i = 0; i < K; ++i)
    grid[i] = K == 1 ? u_lo : u_lo + (u_hi - u_lo) * static_cast<double>(i) / (K - 1.0);
  std::vector<ProfilePoint> scan(K);
  parallel_for(K, threads, [&](std::size_t i) {
    scan[i] = evaluate_profile(sub, opts.variant, std::exp(grid[i]), 1);
  });
  const bool compare_on_full = full && full != &sub && full->loss == LossKind::Linear;

  // Refines the candidates of one profile (a channel, or the sum) and returns the best ns.
  // The full-data profile at the chosen ns, when the comparison of candidates computed it.
  std::optional<ProfilePoint> chosen_full;
  double chosen_full_ns = 0;
  auto best_ns = [&](const std::vector<double>& cost, auto&& channel_cost_of) {
    chosen_full.reset();
    if (K == 1) return std::exp(grid[0]);
    double best_u = grid[0], best_cost = std::numeric_limits<double>::infinity();
    std::vector<double> refined;
    for (std::size_t i : candidates(cost)) {
      const double lo = grid[i == 0 ? 0 : i - 1], hi = grid[std::min(K - 1, i + 1)];
      const double u = golden(
          lo, hi,
          [&](double v) {
            return channel_cost_of(evaluate_profile(sub, opts.variant, std::exp(v), threads));
          },
          kGoldenTolerance, 30);
      refined.push_back(u);
    }
    for (double u : refined) {
      const bool on_full = refined.size() > 1 && compare_on_full;
      ProfilePoint pp = on_full
                            ? evaluate_profile(*full, opts.variant, std::exp(u), threads, seedable)
                            : evaluate_profile(sub, opts.variant, std::exp(u), 1);
      const double c = channel_cost_of(pp);
      if (c < best_cost) {
        best_cost = c;
        best_u = u;
        if (on_full) {
          chosen_full = std::move(pp);
          chosen_full_ns = std::exp(u);
        } else {
          chosen_full.reset();
        }
      }
    }
    const double ns = std::clamp(std::exp(best_u), opts.ns_min, opts.ns_max);
    if (ns != chosen_full_ns) chosen_full.reset();
    return ns;
  };

  PhongModel m(opts.variant, C, opts.shared_ns);
  std::vector<double> ns_per_channel(C);
  std::vector<std::optional<ProfilePoint>> full_at_ns(C);
  if (opts.shared_ns) {
    std::vector<double> cost(K);
    for (std::size_t i = 0; i < K; ++i) cost[i] = scan[i].cost;
    m.ns[0] = best_ns(cost, [](const ProfilePoint& p) { return p.cost; });
    full_at_ns[0] = std::move(chosen_full);
    std::fill(ns_per_channel.begin(), ns_per_channel.end(), m.ns[0]);
  } else {
    for (std::size_t c = 0; c < C; ++c) {
      std::vector<double> cost(K);
      for (std::size_t i = 0; i < K; ++i) cost[i] = scan[i].channel_cost[c];
      m.ns[c] = best_ns(cost, [c](const ProfilePoint& p) { return p.channel_cost[c]; });
      ns_per_channel[c] = m.ns[c];
      full_at_ns[c] = std::move(chosen_full);
    }
  }
  // Coefficients at the chosen ns, from the most complete data available.
  const PreparedData& coef_data = full && full->loss == LossKind::Linear ? *full : sub;
  for (std::size_t c = 0; c < C; ++c) {
    if (c > 0 && opts.shared_ns) {
      continue;
    }
    // The full-data profile at this ns may already be at hand from the candidate comparison.
    const bool cached = &coef_data == full && full_at_ns[c].has_value();
    const ProfilePoint p = cached ? std::move(*full_at_ns[c])
                                  : evaluate_profile(coef_data, opts.variant, ns_per_channel[c],
                                                     threads, seedable && &coef_data == full);
    for (std::size_t cc = 0; cc < C; ++cc) {
      if (!opts.shared_ns && cc != c) continue;
      m.ka[cc] = p.coef[cc][0];
      m.kd[cc] = p.coef[cc][1];
      m.ks[cc] = p.coef[cc][2];
    }
    if (seedable && &coef_data == full && !p.ns_sums.empty()) *seed = seed_normal_equations(p, m);
  }
  return m;
}

}  // namespace gonio::fit::detail
