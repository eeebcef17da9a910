// fit_model: preparation in one pass (every sample's solid-angle cell; geometry and cube-root
// targets of a fixed number of stratified pairs), a search over each model's starting points that
// solves the per-channel parameters channel by channel, a bounded Levenberg-Marquardt refinement
// on the normal equations summed in one multi-threaded pass, the covariance, the fidelity E on the
// prepared pairs, and the warnings.
#include "gonio/fit/model_fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>

#include "gonio/core/error.hpp"
#include "parallel.hpp"

namespace gonio::fit {

namespace {

using detail::reduce_blocks;
using detail::resolve_threads;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::size_t kScanSamples = 1024;
constexpr std::size_t kCandidateSamples = 4096;
// Levenberg-Marquardt stops when a step lowers the cost by less than this fraction: E moves by
// about half of it, far below what a renderer shows.
constexpr double kRelativeGain = 1e-6;

// cbrt(x) for finite x within a few ulp, inline and without a library call: the exponent divided
// by three on the bits gives a start within 4%, three Newton steps converge (the hot loops of the
// fidelity and the residuals take one per sample and channel).
inline double fast_cbrt(double x) {
  if (x == 0 || !std::isfinite(x)) return std::cbrt(x);
  const double a = std::abs(x);
  if (a < 1e-290 || a > 1e290) return std::cbrt(x);
  std::uint64_t bits;
  std::memcpy(&bits, &a, sizeof bits);
  bits = bits / 3 + 0x2A9F7893782DA1CEull;
  double y;
  std::memcpy(&y, &bits, sizeof y);
  for (int i = 0; i < 3; ++i) y = y - (y - a / (y * y)) / 3.0;
  y = y - (y * y * y - a) / (3.0 * y * y);
  return x < 0 ? -y : y;
}

std::string fmt(double v, int digits = 4) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

// The fitter's view of the data: geometry, y = pi f cos_i per channel, the targets in the loss's
// units and the weights (mean 1 over the samples used).
struct Prepared {
  std::size_t n = 0, channels = 0;
  bool cbrt = true;
  std::vector<PairGeometry> geo;
  std::vector<double> target;  // n x C, sample-major
  std::vector<double> weight;  // n
  std::size_t excluded = 0;
  std::size_t valid = 0;  // the samples usable (n of them, stratified, are prepared)

  Prepared subset(std::size_t m) const {
    if (m == 0 || m >= n) return *this;
    Prepared s;
    s.n = m;
    s.channels = channels;
    s.cbrt = cbrt;
    s.valid = valid;
    s.excluded = excluded;
    s.geo.resize(m);
    s.target.resize(m * channels);
    s.weight.resize(m);
    const double stride = static_cast<double>(n) / static_cast<double>(m);
    double total = 0;
    for (std::size_t k = 0; k < m; ++k) {
      const auto i =
          std::min(n - 1, static_cast<std::size_t>((static_cast<double>(k) + 0.5) * stride));
      s.geo[k] = geo[i];
      for (std::size_t c = 0; c < channels; ++c)
        s.target[k * channels + c] = target[i * channels + c];
      s.weight[k] = weight[i];
      total += weight[i];
    }
    for (double& w : s.weight) w *= static_cast<double>(m) / total;
    return s;
  }
};

// The half/difference grid of the solid-angle weights: the MERL grid for table-sized data, else
// coarser so that cells hold a few samples.
struct WeightGrid {
  int nh = 2, nd = 2, np = 2;
};

WeightGrid weight_grid(std::size_t n) {
  const double full = static_cast<double>(merl::kCells);
  const double s = static_cast<double>(n) >= 0.5 * full
                       ? 1.0
                       : std::clamp(std::cbrt(static_cast<double>(n) / (4 * full)), 0.02, 1.0);
  WeightGrid g;
  g.nh = std::max(2, static_cast<int>(std::lround(merl::kThetaH * s)));
  g.nd = std::max(2, static_cast<int>(std::lround(merl::kThetaD * s)));
  g.np = std::max(2, static_cast<int>(std::lround(merl::kPhiD * s)));
  return g;
}

// The grid cell of a direction pair: Rusinkiewicz's half/difference angles (core's to_half_diff)
// computed without trigonometric rotations, whose cosines and sines are the half vector's own
// components; phi_d folded into [0, pi) as a MERL table holds it.
inline int weight_cell(const WeightGrid& g, const Vec3& wi, const Vec3& wo) {
  const Vec3 s = wi + wo;
  const double len = s.norm();
  const Vec3 h = len > 0 ? Vec3(s / len) : Vec3::UnitZ();
  const double rho = std::sqrt(h.x() * h.x() + h.y() * h.y());  // sin theta_h
  const double theta_h = std::atan2(rho, h.z());
  double cp = 1, sp = 0;  // cos phi_h, sin phi_h
  if (rho > 0) {
    cp = h.x() / rho;
    sp = h.y() / rho;
  } else {
    const double phi_h = std::atan2(h.y(), h.x());
    cp = std::cos(phi_h);
    sp = std::sin(phi_h);
  }
  // d = rotate_y(rotate_z(wi, -phi_h), -theta_h)
  const double x1 = cp * wi.x() + sp * wi.y(), y1 = -sp * wi.x() + cp * wi.y();
  const double x2 = h.z() * x1 - rho * wi.z(), z2 = rho * x1 + h.z() * wi.z();
  const double theta_d = std::atan2(std::sqrt(x2 * x2 + y1 * y1), z2);
  double pd = std::fmod(std::atan2(y1, x2), kPi);
  if (pd < 0) pd += kPi;
  const double u = std::sqrt(std::max(0.0, theta_h) / (kPi / 2));
  const int ih = std::clamp(static_cast<int>(u * g.nh), 0, g.nh - 1);
  const int id = std::clamp(static_cast<int>(theta_d / (kPi / 2) * g.nd), 0, g.nd - 1);
  const int ip = std::clamp(static_cast<int>(pd / kPi * g.np), 0, g.np - 1);
  return (ih * g.nd + id) * g.np + ip;
}

// Per sample, the measure of its cell divided by the number of samples in the cell, scaled to
// mean 1 (solid_angle_weights).
std::vector<double> weights_of_cells(const std::vector<int>& cell, const WeightGrid& g) {
  const std::size_t n = cell.size();
  std::vector<double> w(n, 1.0);
  std::vector<std::uint32_t> count(static_cast<std::size_t>(g.nh) * g.nd * g.np, 0);
  for (std::size_t i = 0; i < n; ++i) ++count[static_cast<std::size_t>(cell[i])];
  // dwi dwo = 4 cos(theta_d) sin(theta_h) sin(theta_d) dtheta_h dphi_h dtheta_d dphi_d,
  // integrated over each cell's theta_h and theta_d ranges (the phi factors are constant).
  std::vector<double> mh(static_cast<std::size_t>(g.nh)), md(static_cast<std::size_t>(g.nd));
  for (int i = 0; i < g.nh; ++i)
    mh[static_cast<std::size_t>(i)] =
        std::cos(std::pow(static_cast<double>(i) / g.nh, 2) * kPi / 2) -
        std::cos(std::pow((i + 1.0) / g.nh, 2) * kPi / 2);
  for (int i = 0; i < g.nd; ++i)
    md[static_cast<std::size_t>(i)] =
        (std::pow(std::sin((i + 1.0) / g.nd * kPi / 2), 2) -
         std::pow(std::sin(static_cast<double>(i) / g.nd * kPi / 2), 2)) /
        2;
  double total = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int c = cell[i];
    const auto ih = static_cast<std::size_t>(c / (g.nd * g.np)),
               id = static_cast<std::size_t>((c / g.np) % g.nd);
    w[i] = mh[ih] * md[id] / count[static_cast<std::size_t>(c)];
    total += w[i];
  }
  if (total > 0)
    for (double& v : w) v *= static_cast<double>(n) / total;
  return w;
}

// One pass over the samples: each one's directions give its grid cell (for the weights: every
// sample counts in its cell) and, for the samples prepared, the geometry and the targets. With
// max_pairs > 0 at most that many of the usable samples are prepared, stratified (every k-th in
// the data's order), so that what follows costs the same on any size of data.
Prepared prepare(const SampleSet& data, double max_theta_deg, bool solid_angle, bool cbrt,
                 int threads, std::size_t max_pairs = 0) {
  Prepared d;
  d.channels = data.channel_count();
  d.cbrt = cbrt;
  if (d.channels == 0) throw Error("the data has no channels");
  const double max_theta = deg_to_rad(max_theta_deg) + 1e-12;
  constexpr std::size_t kUnused = std::numeric_limits<std::size_t>::max();
  std::vector<std::size_t> used, slot(data.size(), kUnused);
  used.reserve(data.size());
  const auto ti = data.theta_i(), to = data.theta_o();
  for (std::size_t i = 0; i < data.size(); ++i) {
    bool ok = ti[i] <= max_theta && to[i] <= max_theta;
    for (std::size_t c = 0; ok && c < d.channels; ++c) ok = std::isfinite(data.value(c)[i]);
    if (ok) {
      slot[i] = used.size();
      used.push_back(i);
    } else {
      ++d.excluded;
    }
  }
  d.valid = used.size();
  if (d.valid == 0)
    throw Error("no valid samples: none has both polar angles at most " + fmt(max_theta_deg) +
                " degrees and finite values");
  if (max_pairs > 0 && max_pairs < used.size()) {
    // Every (valid / max_pairs)-th usable sample, as Prepared::subset picks them.
    std::vector<std::size_t> picked(max_pairs);
    const double stride = static_cast<double>(used.size()) / static_cast<double>(max_pairs);
    for (std::size_t k = 0; k < max_pairs; ++k)
      picked[k] = used[std::min(used.size() - 1,
                                static_cast<std::size_t>((static_cast<double>(k) + 0.5) * stride))];
    for (std::size_t i : used) slot[i] = kUnused;
    for (std::size_t k = 0; k < max_pairs; ++k) slot[picked[k]] = k;
    used = std::move(picked);
  }
  d.n = used.size();
  d.geo.resize(d.n);
  d.target.resize(d.n * d.channels);
  d.weight.assign(d.n, 1.0);
  const WeightGrid grid = weight_grid(data.size());
  std::vector<int> cell(solid_angle ? data.size() : 0);
  constexpr std::size_t kBlock = 8192;
  parallel_for((data.size() + kBlock - 1) / kBlock, threads, [&](std::size_t b) {
    for (std::size_t i = b * kBlock; i < std::min(data.size(), (b + 1) * kBlock); ++i) {
      const std::size_t k = slot[i];
      if (k == kUnused && !solid_angle) continue;
      const DirectionPair dp = data.direction(i);
      const Vec3 wi = dp.wi(), wo = dp.wo();
      if (solid_angle) cell[i] = weight_cell(grid, wi, wo);
      if (k == kUnused) continue;
      d.geo[k] = PairGeometry::from(wi, wo);
      for (std::size_t c = 0; c < d.channels; ++c) {
        const double y = kPi * data.value(c)[i] * wi.z();
        d.target[k * d.channels + c] = cbrt ? fast_cbrt(y) : y;
      }
    }
  });
  if (solid_angle) {
    const std::vector<double> all_w = weights_of_cells(cell, grid);
    for (std::size_t k = 0; k < d.n; ++k) d.weight[k] = all_w[used[k]];
  }
  double total = 0;
  for (double w : d.weight) total += w;
  if (!(total > 0)) throw Error("no valid samples: every sample has zero weight");
  for (double& w : d.weight) w *= static_cast<double>(d.n) / total;
  return d;
}

// Which global parameters are free, their bounds, and the global index of each local parameter
// of each channel.
struct Layout {
  const ReflectanceModel* model = nullptr;
  std::size_t channels = 0, P = 0, L = 0;
  std::vector<std::size_t> global;  // C x L
  std::vector<double> lower, upper;
  std::vector<bool> free;
};

Layout layout_of(const ReflectanceModel& m, std::size_t C, const std::vector<FixedParam>& fixed,
                 std::vector<double>& x) {
  Layout lay;
  lay.model = &m;
  lay.channels = C;
  lay.L = m.params.size();
  lay.global.resize(C * lay.L);
  std::size_t at = 0;
  for (std::size_t j = 0; j < lay.L; ++j) {
    const ModelParam& p = m.params[j];
    const std::size_t count = p.per_channel ? C : 1;
    for (std::size_t c = 0; c < C; ++c) lay.global[c * lay.L + j] = at + (p.per_channel ? c : 0);
    bool held = false;
    double value = 0;
    for (const FixedParam& f : fixed)
      if (f.name == p.name) {
        held = true;
        value = f.value;
      }
    for (std::size_t k = 0; k < count; ++k) {
      lay.lower.push_back(p.lower);
      lay.upper.push_back(p.upper);
      lay.free.push_back(!held);
      if (held) x[at + k] = value;
    }
    at += count;
  }
  lay.P = at;
  return lay;
}

// The residual of one sample and channel and its derivative with respect to y_model.
inline double residual(const Prepared& d, double ym, double t, double* dr_dy) {
  if (!d.cbrt) {
    if (dr_dy) *dr_dy = 1.0;
    return ym - t;
  }
  const double cy = fast_cbrt(ym);
  if (dr_dy) *dr_dy = 1.0 / (3.0 * std::max(cy * cy, 1e-12));
  return cy - t;
}

struct Normal {
  double cost = 0;
  std::vector<double> g, H;  // P, P x P
};

// Cost 1/2 sum w r^2 and, with `with_jacobian`, J'r and J'J, over d in one parallel pass.
Normal normal_equations(const Prepared& d, const Layout& lay, const std::vector<double>& x,
                        bool with_jacobian, int threads) {
  const std::size_t C = d.channels, L = lay.L, P = lay.P;
  std::vector<std::vector<double>> locals(C, std::vector<double>(L));
  for (std::size_t c = 0; c < C; ++c)
    for (std::size_t j = 0; j < L; ++j) locals[c][j] = x[lay.global[c * L + j]];
  const std::size_t width = 1 + (with_jacobian ? P + P * P : 0);
  const std::vector<double> sums =
      reduce_blocks(d.n, width, threads, [&](std::size_t b, std::size_t e, double* acc) {
        std::vector<double> grad(L);
        for (std::size_t k = b; k < e; ++k) {
          const double w = d.weight[k];
          for (std::size_t c = 0; c < C; ++c) {
            const double t = d.target[k * C + c];
            if (!with_jacobian) {
              const double r =
                  residual(d, lay.model->value(locals[c].data(), d.geo[k]), t, nullptr);
              acc[0] += 0.5 * w * r * r;
              continue;
            }
            const double ym = lay.model->gradient(locals[c].data(), d.geo[k], grad.data());
            double dr = 0;
            const double r = residual(d, ym, t, &dr);
            acc[0] += 0.5 * w * r * r;
            const std::size_t* gi = &lay.global[c * L];
            double* g = acc + 1;
            double* H = acc + 1 + P;
            for (std::size_t a = 0; a < L; ++a) {
              const double ja = dr * grad[a];
              if (ja == 0) continue;
              g[gi[a]] += w * ja * r;
              for (std::size_t bb = 0; bb < L; ++bb)
                H[gi[a] * P + gi[bb]] += w * ja * dr * grad[bb];
            }
          }
        }
      });
  Normal ne;
  ne.cost = sums[0];
  if (with_jacobian) {
    ne.g.assign(sums.begin() + 1, sums.begin() + 1 + static_cast<long>(P));
    ne.H.assign(sums.begin() + 1 + static_cast<long>(P), sums.end());
  }
  return ne;
}

struct LmResult {
  std::vector<double> x;
  double cost = kInf;
  int iterations = 0;
  bool converged = false;
  Normal at_solution;
};

// Bounded Levenberg-Marquardt on the free parameters of `mask` (a subset of lay.free): a
// parameter at a bound whose gradient points out of the box is held for that step.
LmResult levenberg_marquardt(const Prepared& d, const Layout& lay, std::vector<double> x,
                             const std::vector<bool>& mask, int max_iterations, int threads) {
  const std::size_t P = lay.P;
  for (std::size_t i = 0; i < P; ++i) x[i] = std::clamp(x[i], lay.lower[i], lay.upper[i]);
  LmResult out;
  Normal ne = normal_equations(d, lay, x, true, threads);
  double lambda = 1e-3;
  int it = 0;
  bool stop = false;  // the last step gained too little to go on
  for (; it < max_iterations; ++it) {
    std::vector<std::size_t> act;
    for (std::size_t i = 0; i < P; ++i) {
      if (!mask[i] || !(ne.H[i * P + i] > 0)) continue;
      if (x[i] <= lay.lower[i] && ne.g[i] > 0) continue;
      if (x[i] >= lay.upper[i] && ne.g[i] < 0) continue;
      act.push_back(i);
    }
    if (act.empty()) {
      out.converged = true;
      break;
    }
    const auto A = static_cast<Eigen::Index>(act.size());
    bool improved = false;
    for (int tries = 0; tries < 12 && !improved; ++tries) {
      Eigen::MatrixXd M(A, A);
      Eigen::VectorXd g(A);
      for (Eigen::Index a = 0; a < A; ++a) {
        g(a) = ne.g[act[a]];
        for (Eigen::Index b = 0; b < A; ++b) M(a, b) = ne.H[act[a] * P + act[b]];
        M(a, a) += lambda * ne.H[act[a] * P + act[a]] + 1e-300;
      }
      const Eigen::VectorXd step = M.ldlt().solve(-g);
      std::vector<double> xn = x;
      for (Eigen::Index a = 0; a < A; ++a)
        xn[act[a]] = std::clamp(x[act[a]] + step(a), lay.lower[act[a]], lay.upper[act[a]]);
      if (xn == x) break;
      const double cn = normal_equations(d, lay, xn, false, threads).cost;
      if (std::isfinite(cn) && cn < ne.cost) {
        const double gain = ne.cost - cn;
        x = xn;
        ne = normal_equations(d, lay, x, true, threads);
        lambda = std::max(lambda * 0.25, 1e-9);
        improved = true;
        if (gain <= kRelativeGain * ne.cost) {
          out.converged = true;
          stop = true;
        }
      } else {
        lambda *= 8;
      }
    }
    if (!improved) {
      out.converged = true;
      break;
    }
    if (stop) {
      ++it;
      break;
    }
  }
  out.x = x;
  out.cost = ne.cost;
  out.iterations = it;
  out.at_solution = std::move(ne);
  return out;
}

// The search: for each starting point, the per-channel parameters solved channel by channel with
// the shared ones held; per group of starts that share their shared values, each channel keeps
// its best; the groups ranked by the summed cost.
std::vector<std::vector<double>> search(const Prepared& d, const Layout& lay,
                                        const std::vector<double>& held_x, int threads,
                                        std::size_t keep) {
  const ReflectanceModel& m = *lay.model;
  const std::size_t C = d.channels, L = lay.L;
  const auto starts = m.starts();
  // One channel's data as a single-channel problem.
  std::vector<Prepared> single(C);
  for (std::size_t c = 0; c < C; ++c) {
    Prepared& s = single[c];
    s.n = d.n;
    s.channels = 1;
    s.cbrt = d.cbrt;
    s.geo = d.geo;
    s.weight = d.weight;
    s.target.resize(d.n);
    for (std::size_t k = 0; k < d.n; ++k) s.target[k] = d.target[k * C + c];
  }
  // The single-channel layout: local = global, shared parameters held.
  std::vector<std::vector<double>> best_local(starts.size() * C);
  std::vector<double> cost(starts.size() * C, kInf);
  parallel_for(starts.size() * C, threads, [&](std::size_t task) {
    const std::size_t si = task / C, c = task % C;
    std::vector<double> x = starts[si];
    std::vector<FixedParam> none;
    Layout one = layout_of(m, 1, none, x);
    std::vector<bool> mask(L, false);
    for (std::size_t j = 0; j < L; ++j) {
      const std::size_t g = lay.global[c * L + j];
      if (!lay.free[g]) x[j] = held_x[g];
      mask[j] = m.params[j].per_channel && lay.free[g];
    }
    const LmResult r = levenberg_marquardt(single[c], one, x, mask, 8, 1);
    best_local[task] = r.x;
    cost[task] = r.cost;
  });
  // Groups by the shared part.
  std::map<std::vector<double>, std::vector<std::size_t>> groups;
  for (std::size_t si = 0; si < starts.size(); ++si) {
    std::vector<double> key;
    for (std::size_t j = 0; j < L; ++j)
      if (!m.params[j].per_channel) key.push_back(starts[si][j]);
    groups[key].push_back(si);
  }
  std::vector<std::pair<double, std::vector<double>>> ranked;
  for (const auto& [key, members] : groups) {
    std::vector<double> x = held_x;
    double total = 0;
    for (std::size_t c = 0; c < C; ++c) {
      std::size_t best = members[0];
      for (std::size_t si : members)
        if (cost[si * C + c] < cost[best * C + c]) best = si;
      total += cost[best * C + c];
      for (std::size_t j = 0; j < L; ++j) {
        const std::size_t g = lay.global[c * L + j];
        if (lay.free[g]) x[g] = best_local[best * C + c][j];
      }
    }
    ranked.emplace_back(total, x);
  }
  std::sort(ranked.begin(), ranked.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::vector<double>> out;
  for (std::size_t i = 0; i < ranked.size() && i < keep; ++i) out.push_back(ranked[i].second);
  return out;
}

// Covariance s^2 H^-1 over the free parameters, by eigen-decomposition of the scaled matrix;
// parameters in directions the data does not determine get infinity.
void covariance(const Normal& ne, const Layout& lay, double scale2, double h_scale,
                ModelFitResult& r, std::vector<std::string>& warnings) {
  const std::size_t P = lay.P;
  r.stddev.assign(P, 0.0);
  r.correlation.assign(P, std::vector<double>(P, 0.0));
  for (std::size_t i = 0; i < P; ++i) r.correlation[i][i] = 1.0;
  std::vector<std::size_t> live;
  for (std::size_t i = 0; i < P; ++i) {
    if (!lay.free[i]) continue;
    if (ne.H[i * P + i] > 0 && std::isfinite(ne.H[i * P + i]))
      live.push_back(i);
    else
      r.stddev[i] = kInf;
  }
  const auto L = static_cast<Eigen::Index>(live.size());
  if (L == 0) return;
  Eigen::MatrixXd Hn(L, L);
  Eigen::VectorXd dinv(L);
  for (Eigen::Index a = 0; a < L; ++a) dinv(a) = 1.0 / std::sqrt(ne.H[live[a] * P + live[a]]);
  for (Eigen::Index a = 0; a < L; ++a)
    for (Eigen::Index b = 0; b < L; ++b) Hn(a, b) = ne.H[live[a] * P + live[b]] * dinv(a) * dinv(b);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Hn);
  Eigen::MatrixXd inv = Eigen::MatrixXd::Zero(L, L);
  std::vector<bool> undetermined(static_cast<std::size_t>(L), false);
  for (Eigen::Index k = 0; k < L; ++k) {
    if (eig.eigenvalues()(k) > 1e-10) {
      inv +=
          eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose() / eig.eigenvalues()(k);
    } else {
      for (Eigen::Index a = 0; a < L; ++a)
        if (std::abs(eig.eigenvectors()(a, k)) > 0.1)
          undetermined[static_cast<std::size_t>(a)] = true;
    }
  }
  std::string names;
  for (Eigen::Index a = 0; a < L; ++a) {
    const auto ia = static_cast<std::size_t>(a);
    if (undetermined[ia]) {
      r.stddev[live[ia]] = kInf;
      names += (names.empty() ? "" : ", ") + r.parameter_names[live[ia]];
      continue;
    }
    r.stddev[live[ia]] = std::sqrt(std::max(0.0, inv(a, a) * dinv(a) * dinv(a) * scale2 / h_scale));
    for (Eigen::Index b = 0; b < L; ++b) {
      if (undetermined[static_cast<std::size_t>(b)] || a == b) continue;
      const double c = inv(a, b) / std::sqrt(inv(a, a) * inv(b, b));
      r.correlation[live[ia]][live[static_cast<std::size_t>(b)]] =
          std::isfinite(c) ? std::clamp(c, -1.0, 1.0) : 0.0;
    }
  }
  if (!names.empty())
    warnings.push_back("the data cannot separate " + names + ": their uncertainty is unbounded");
}

double fidelity_of(const Prepared& d, const ModelValues& m, int threads) {
  const std::size_t C = d.channels;
  std::vector<std::vector<double>> locals(C);
  for (std::size_t c = 0; c < C; ++c) locals[c] = m.local(c);
  const std::vector<double> s =
      reduce_blocks(d.n, 2, threads, [&](std::size_t b, std::size_t e, double* acc) {
        for (std::size_t k = b; k < e; ++k)
          for (std::size_t c = 0; c < C; ++c) {
            const double cm = fast_cbrt(m.model->value(locals[c].data(), d.geo[k]));
            const double t = d.target[k * C + c];
            acc[0] += d.weight[k] * (cm - t) * (cm - t);
            acc[1] += d.weight[k] * t * t;
          }
      });
  return s[1] > 0 ? std::sqrt(s[0] / s[1]) : std::sqrt(s[0]);
}

}  // namespace

FixedParam parse_fixed(std::string_view text) {
  const auto eq = text.find('=');
  FixedParam f;
  if (eq == std::string_view::npos || eq == 0)
    throw InvalidOption("fixed", "expects NAME=VALUE, got '" + std::string(text) + "'");
  f.name = std::string(text.substr(0, eq));
  const std::string v(text.substr(eq + 1));
  std::size_t used = 0;
  try {
    f.value = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || !std::isfinite(f.value))
    throw InvalidOption("fixed",
                        "expects NAME=VALUE with a finite number, got '" + std::string(text) + "'");
  return f;
}

void ModelFitOptions::validate() const {
  const ReflectanceModel* m = find_reflectance_model(model);
  if (!m)
    throw InvalidOption("model", "names an unknown model '" + model +
                                     "' (known: " + reflectance_model_names() + ")");
  if (loss != "cbrt" && loss != "linear")
    throw InvalidOption("loss",
                        "must be cbrt or linear for model " + model + ", got '" + loss + "'");
  if (!(max_theta_deg > 0 && max_theta_deg <= 90))
    throw InvalidOption("max_theta_deg",
                        "must be in (0, 90] degrees, got " + std::to_string(max_theta_deg));
  if (max_iterations <= 0) throw InvalidOption("max_iterations", "must be positive");
  for (const FixedParam& f : fixed) {
    const ModelParam* p = nullptr;
    for (const ModelParam& q : m->params)
      if (q.name == f.name) p = &q;
    if (!p) {
      std::string known;
      for (const ModelParam& q : m->params)
        known += (known.empty() ? "" : ", ") + std::string(q.name);
      throw InvalidOption("fixed", "names '" + f.name + "', which model " + model +
                                       " does not have (known: " + known + ")");
    }
    if (!(f.value >= p->lower && f.value <= p->upper))
      throw InvalidOption("fixed", f.name + "=" + fmt(f.value, 6) + " is outside its bounds [" +
                                       fmt(p->lower, 6) + ", " + fmt(p->upper, 6) + "]");
  }
}

std::vector<double> solid_angle_weights(const SampleSet& data) {
  const std::size_t n = data.size();
  if (n == 0) return {};
  const WeightGrid grid = weight_grid(n);
  std::vector<int> cell(n);
  parallel_for((n + 8191) / 8192, 0, [&](std::size_t b) {
    for (std::size_t i = b * 8192; i < std::min(n, (b + 1) * 8192); ++i) {
      const DirectionPair dp = data.direction(i);
      cell[i] = weight_cell(grid, dp.wi(), dp.wo());
    }
  });
  return weights_of_cells(cell, grid);
}

bool ambient_takes_diffuse(const std::vector<double>& ka, const std::vector<double>& kd) {
  double a = 0, b = 0;
  for (double v : ka) a += v;
  for (double v : kd) b += v;
  return a > 0.5 * b && a > 1e-4;
}

ModelFitResult fit_model(const SampleSet& data, const ModelFitOptions& opts) {
  opts.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const ReflectanceModel& m = *find_reflectance_model(opts.model);
  const int threads = resolve_threads(opts.threads);
  const Prepared full = prepare(data, opts.max_theta_deg, opts.solid_angle, opts.loss == "cbrt",
                                threads, opts.fidelity_pairs);
  const std::size_t C = full.channels;
  ModelValues start(m, C);
  std::vector<double> x = start.values;
  const Layout lay = layout_of(m, C, opts.fixed, x);
  const Prepared fitset = full.subset(opts.fit_samples);
  const Prepared mid = fitset.subset(kCandidateSamples);
  const Prepared scan = mid.subset(kScanSamples);

  // The best groups of the search, each refined on a mid-sized subsample; the best of those on
  // the fit set.
  const std::vector<std::vector<double>> candidates = search(scan, lay, x, threads, 4);
  LmResult pick;
  int iterations = 0;
  for (const auto& cand : candidates) {
    LmResult r = levenberg_marquardt(mid, lay, cand, lay.free, 25, threads);
    iterations += r.iterations;
    if (r.cost < pick.cost) pick = std::move(r);
  }
  LmResult best = fitset.n == mid.n ? std::move(pick)
                                    : levenberg_marquardt(fitset, lay, pick.x, lay.free,
                                                          opts.max_iterations, threads);
  if (fitset.n != mid.n) iterations += best.iterations;

  ModelFitResult r;
  r.model = start;
  r.model.values = best.x;
  r.channels = data.channels();
  r.parameter_names = r.model.names(r.channels);
  r.fixed = lay.free;
  for (std::size_t i = 0; i < r.fixed.size(); ++i) r.fixed[i] = !lay.free[i];
  std::vector<std::string> warnings;
  if (full.excluded > 0)
    warnings.push_back(std::to_string(full.excluded) + " sample(s) with a polar angle above " +
                       fmt(opts.max_theta_deg) + " degrees or a non-finite value were not used");
  std::size_t nfree = 0;
  for (bool f : lay.free) nfree += f ? 1 : 0;
  const std::size_t mres = fitset.n * C;
  const double scale2 = mres > nfree ? 2.0 * best.cost / static_cast<double>(mres - nfree) : kInf;
  // The subsample's normal equations stand for the full data's, scaled by n_full / n_fit.
  covariance(best.at_solution, lay, scale2,
             static_cast<double>(full.valid) / static_cast<double>(fitset.n), r, warnings);
  for (std::size_t i = 0; i < lay.P; ++i)
    if (lay.free[i] && (best.x[i] <= lay.lower[i] || best.x[i] >= lay.upper[i]) &&
        lay.lower[i] != lay.upper[i]) {
      const bool up = best.x[i] >= lay.upper[i];
      // Colours at 0 are common and need no warning; shapes at a bound do.
      if (!up && best.x[i] == 0) continue;
      warnings.push_back(r.parameter_names[i] + " reached its " + (up ? "upper" : "lower") +
                         " bound " + fmt(up ? lay.upper[i] : lay.lower[i]));
    }
  if ((m.name == "phong" || m.name == "phong-normalized") && lay.free[r.model.index("ka")] &&
      ambient_takes_diffuse(r.model.per_channel("ka"), r.model.per_channel("kd")))
    warnings.push_back(
        "the ambient term ka takes what is diffuse reflection (ka " + fmt(r.model.value("ka", 0)) +
        " against kd " + fmt(r.model.value("kd", 0)) +
        " in the first channel): a constant ka mimics the rise of real materials towards grazing "
        "angles; hold ka at 0");
  if (!best.converged) warnings.push_back("the optimiser did not converge");
  if (full.cbrt)
    r.fidelity = fidelity_of(full, r.model, threads);
  else
    r.fidelity = fidelity_of(
        prepare(data, opts.max_theta_deg, opts.solid_angle, true, threads, opts.fidelity_pairs),
        r.model, threads);
  r.info.loss = opts.loss;
  r.info.cost = best.cost;
  r.info.samples = full.valid;
  r.info.iterations = iterations;
  r.info.converged = best.converged;
  r.info.warnings = warnings;
  r.info.extra["max_theta_deg"] = opts.max_theta_deg;
  r.info.extra["excluded_samples"] = full.excluded;
  nlohmann::json fixed = nlohmann::json::object();
  for (const FixedParam& f : opts.fixed) fixed[f.name] = f.value;
  r.info.extra["goodness"] = {{"fidelity", r.fidelity},
                              {"fidelity_measure",
                               "E = sqrt(sum (cbrt(cos_i f_model) - cbrt(cos_i f_data))^2 / sum "
                               "cbrt(cos_i f_data)^2), polar angles <= " +
                                   fmt(opts.max_theta_deg) + " deg, uniform in solid angle"},
                              {"fit_samples", fitset.n},
                              {"fixed", fixed}};
  r.fidelity_pairs = full.n;
  r.info.extra["fidelity"] = fidelity_json(r.fidelity, opts.max_theta_deg, full.n);
  r.info.extra["parameters"] = r.parameter_names;
  if (opts.print_warnings)
    for (const auto& w : warnings) std::cerr << "gonio fit: warning: " << w << "\n";
  r.info.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

nlohmann::json fidelity_json(double e, double max_theta_deg, std::size_t pairs) {
  return {{"E", e},
          {"max_theta_deg", max_theta_deg},
          {"pairs", pairs},
          {"measure", std::string(kFidelityMeasure)}};
}

double fidelity(const SampleSet& data, const ModelValues& model, double max_theta_deg,
                bool solid_angle, int threads) {
  const int t = resolve_threads(threads);
  const Prepared d = prepare(data, max_theta_deg, solid_angle, true, t);
  if (model.channels != d.channels)
    throw Error("the model has " + std::to_string(model.channels) + " channel(s), the data " +
                std::to_string(d.channels));
  return fidelity_of(d, model, t);
}

MaterialDoc to_material(const ModelFitResult& r) {
  MaterialDoc doc = material_from_values(r.model, r.channels, r.stddev);
  FitInfo info = r.info;
  nlohmann::json corr = r.correlation;
  info.extra["correlation"] = corr;
  doc.fit = info;
  return doc;
}

std::string format_fit_table(const ModelFitResult& r) {
  std::ostringstream os;
  os << "model " << r.model.model->name << ": " << r.model.model->formula << "\n";
  for (std::size_t i = 0; i < r.parameter_names.size(); ++i) {
    os << "  " << std::left << std::setw(18) << r.parameter_names[i] << std::right << std::setw(12)
       << fmt(r.model.values[i], 6);
    if (r.fixed[i])
      os << "  (held)";
    else
      os << "  +- " << (std::isfinite(r.stddev[i]) ? fmt(r.stddev[i], 3) : std::string("inf"));
    os << "\n";
  }
  os << "  fidelity E " << fmt(r.fidelity, 4) << " over " << r.info.samples << " samples, "
     << r.info.iterations << " iterations, " << fmt(r.info.seconds, 3) << " s\n";
  for (const auto& w : r.info.warnings) os << "  warning: " << w << "\n";
  return os.str();
}

}  // namespace gonio::fit
