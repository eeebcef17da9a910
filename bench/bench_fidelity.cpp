// Fidelity benchmark of the exports on 40 realistic materials (bench/data/nbrdf: neural fits of
// MERL measurements, tabulated here as MERL tables of 90 x 90 x 180 cells). For each material and
// export target: E of gonio's export fitted to the table (fit/model_fit.hpp), E of the best the
// target's model reaches by an independent dense multi-start search in this file (random starts
// over the whole parameter box, each refined by its own projected Gauss-Newton), their ratio
// (target <= 1.1) and the wall time of the export (target <= 1 s).
// Usage: bench_fidelity [--materials N] [--material NAME] [--starts K] [--no-search]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "gonio/core/geometry.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/fit/models.hpp"
#include "gonio/output/export.hpp"

namespace {

using namespace gonio;

double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// One material's network: three dense layers.
struct Network {
  std::string name;
  std::vector<std::vector<std::vector<double>>> w;  // layer, input, output
  std::vector<std::vector<double>> b;

  void eval(const Vec3& wi, const Vec3& wo, double* rgb) const {
    const HalfDiff hd = to_half_diff(wi, wo);
    double pd = std::fmod(hd.phi_d, kPi);
    if (pd < 0) pd += kPi;
    std::vector<double> x = {std::sin(hd.theta_h),
                             0.0,
                             std::cos(hd.theta_h),
                             std::sin(hd.theta_d) * std::cos(pd),
                             std::sin(hd.theta_d) * std::sin(pd),
                             std::cos(hd.theta_d)};
    for (std::size_t l = 0; l < w.size(); ++l) {
      std::vector<double> y = b[l];
      for (std::size_t i = 0; i < x.size(); ++i)
        for (std::size_t o = 0; o < y.size(); ++o) y[o] += x[i] * w[l][i][o];
      if (l + 1 < w.size())
        for (double& v : y) v = std::max(0.0, v);
      x = y;
    }
    for (int c = 0; c < 3; ++c) rgb[c] = std::max(0.0, std::exp(x[c]) - 1.0);
  }
};

std::vector<Network> load_networks() {
  const std::filesystem::path path =
      std::filesystem::path(GONIO_SOURCE_DIR) / "bench/data/nbrdf/nbrdf_weights.json";
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  const nlohmann::json j = nlohmann::json::parse(in);
  std::vector<Network> out;
  for (const auto& [name, layers] : j.at("materials").items()) {
    Network n;
    n.name = name;
    for (const auto& l : layers) {
      n.w.push_back(l.at("weights").get<std::vector<std::vector<double>>>());
      n.b.push_back(l.at("bias").get<std::vector<double>>());
    }
    out.push_back(std::move(n));
  }
  return out;
}

// The network tabulated at the MERL cell centres; cells below the horizon are left out.
SampleSet tabulate(const Network& net) {
  std::vector<double> f(static_cast<std::size_t>(merl::kCells) * 3, -1.0);
  std::vector<DirectionPair> dirs(static_cast<std::size_t>(merl::kCells));
  parallel_for(merl::kThetaH, 0, [&](std::size_t ih) {
    for (int id = 0; id < merl::kThetaD; ++id)
      for (int ip = 0; ip < merl::kPhiD; ++ip) {
        const std::size_t cell = static_cast<std::size_t>(
            ip + merl::kPhiD * (id + merl::kThetaD * static_cast<int>(ih)));
        Vec3 wi, wo;
        from_half_diff({merl::theta_h_centre(static_cast<int>(ih)), 0, merl::theta_d_centre(id),
                        merl::phi_d_centre(ip)},
                       wi, wo);
        if (wi.z() <= 0 || wo.z() <= 0) continue;
        net.eval(wi, wo, &f[cell * 3]);
        dirs[cell] = DirectionPair::from_vectors(wi, wo);
      }
  });
  SampleSet s(rgb_channels(), false);
  s.reserve(static_cast<std::size_t>(merl::kCells));
  for (std::size_t cell = 0; cell < dirs.size(); ++cell)
    if (f[cell * 3] >= 0) s.push_back(dirs[cell], std::span<const double>(&f[cell * 3], 3));
  return s;
}

// The independent search's view of the data: geometry, cube-root targets and weights of a
// stratified subsample (every k-th sample) within 80 degrees.
struct View {
  std::vector<fit::PairGeometry> geo;
  std::vector<double> t, w;  // t: 3 per sample
};

View view_of(const SampleSet& data, const std::vector<double>& weights, std::size_t m) {
  std::vector<std::size_t> used;
  const double lim = deg_to_rad(80.0) + 1e-12;
  for (std::size_t i = 0; i < data.size(); ++i)
    if (data.theta_i()[i] <= lim && data.theta_o()[i] <= lim) used.push_back(i);
  View v;
  const double stride = std::max(1.0, static_cast<double>(used.size()) / static_cast<double>(m));
  for (double x = 0.5 * stride; x < static_cast<double>(used.size()); x += stride) {
    const std::size_t i = used[static_cast<std::size_t>(x)];
    const DirectionPair d = data.direction(i);
    v.geo.push_back(fit::PairGeometry::from(d.wi(), d.wo()));
    for (std::size_t c = 0; c < 3; ++c)
      v.t.push_back(std::cbrt(kPi * data.value(c)[i] * std::cos(d.theta_i)));
    v.w.push_back(weights[i]);
  }
  return v;
}

// The cost 1/2 sum w (cbrt(y_model) - t)^2 and, with grad, J'r and J'J in the global layout.
double cost_of(const View& v, const fit::ModelValues& m, std::vector<double>* g,
               std::vector<double>* H) {
  const std::size_t P = m.size(), L = m.model->params.size();
  std::vector<std::vector<double>> loc(3);
  std::vector<std::vector<std::size_t>> gi(3, std::vector<std::size_t>(L));
  for (std::size_t c = 0; c < 3; ++c) {
    loc[c] = m.local(c);
    std::size_t at = 0;
    for (std::size_t j = 0; j < L; ++j) {
      gi[c][j] = at + (m.model->params[j].per_channel ? c : 0);
      at += m.model->params[j].per_channel ? 3 : 1;
    }
  }
  if (g) g->assign(P, 0.0), H->assign(P * P, 0.0);
  std::vector<double> grad(L);
  double cost = 0;
  for (std::size_t k = 0; k < v.geo.size(); ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      const double y = g ? m.model->gradient(loc[c].data(), v.geo[k], grad.data())
                         : m.model->value(loc[c].data(), v.geo[k]);
      const double cy = std::cbrt(y), r = cy - v.t[k * 3 + c];
      cost += 0.5 * v.w[k] * r * r;
      if (!g) continue;
      const double d = 1.0 / (3.0 * std::max(cy * cy, 1e-12));
      for (std::size_t a = 0; a < L; ++a) {
        (*g)[gi[c][a]] += v.w[k] * d * grad[a] * r;
        for (std::size_t b = 0; b < L; ++b)
          (*H)[gi[c][a] * P + gi[c][b]] += v.w[k] * d * grad[a] * d * grad[b];
      }
    }
  return cost;
}

// Projected Gauss-Newton with step halving (damped by a Levenberg term), from x.
double refine(const View& v, fit::ModelValues& m, const std::vector<double>& lo,
              const std::vector<double>& hi, int iterations) {
  const std::size_t P = m.size();
  std::vector<double> g, H;
  double cost = cost_of(v, m, &g, &H), mu = 1e-3;
  for (int it = 0; it < iterations; ++it) {
    std::vector<std::size_t> act;
    for (std::size_t i = 0; i < P; ++i)
      if (H[i * P + i] > 0 && !(m.values[i] <= lo[i] && g[i] > 0) &&
          !(m.values[i] >= hi[i] && g[i] < 0))
        act.push_back(i);
    if (act.empty()) break;
    bool better = false;
    for (int tries = 0; tries < 10 && !better; ++tries) {
      // Solve (H + mu diag H) dx = -g on the active set by Cholesky (small, dense).
      const std::size_t A = act.size();
      std::vector<double> M(A * A), rhs(A);
      for (std::size_t a = 0; a < A; ++a) {
        rhs[a] = -g[act[a]];
        for (std::size_t b = 0; b < A; ++b) M[a * A + b] = H[act[a] * P + act[b]];
        M[a * A + a] *= 1 + mu;
      }
      bool ok = true;
      for (std::size_t i = 0; i < A && ok; ++i) {
        for (std::size_t k = 0; k < i; ++k) M[i * A + i] -= M[i * A + k] * M[i * A + k];
        if (!(M[i * A + i] > 0)) ok = false;
        if (!ok) break;
        M[i * A + i] = std::sqrt(M[i * A + i]);
        for (std::size_t j = i + 1; j < A; ++j) {
          for (std::size_t k = 0; k < i; ++k) M[j * A + i] -= M[j * A + k] * M[i * A + k];
          M[j * A + i] /= M[i * A + i];
        }
      }
      if (!ok) {
        mu *= 10;
        continue;
      }
      for (std::size_t i = 0; i < A; ++i) {
        for (std::size_t k = 0; k < i; ++k) rhs[i] -= M[i * A + k] * rhs[k];
        rhs[i] /= M[i * A + i];
      }
      for (std::size_t i = A; i-- > 0;) {
        for (std::size_t k = i + 1; k < A; ++k) rhs[i] -= M[k * A + i] * rhs[k];
        rhs[i] /= M[i * A + i];
      }
      fit::ModelValues trial = m;
      for (std::size_t a = 0; a < A; ++a)
        trial.values[act[a]] = std::clamp(m.values[act[a]] + rhs[a], lo[act[a]], hi[act[a]]);
      const double c = cost_of(v, trial, nullptr, nullptr);
      if (c < cost) {
        const double gain = cost - c;
        m = trial;
        cost = cost_of(v, m, &g, &H);
        mu = std::max(mu * 0.3, 1e-9);
        better = true;
        if (gain < 1e-9 * cost) return cost;
      } else {
        mu *= 10;
      }
    }
    if (!better) break;
  }
  return cost;
}

// The best of `starts` random starting points (log-uniform for wide ranges, uniform otherwise),
// each refined on a small subsample; the best few refined further on a larger one.
fit::ModelValues dense_search(const SampleSet& data, const std::vector<double>& weights,
                              const fit::FitModel& model, int starts, std::uint32_t seed) {
  const View small = view_of(data, weights, 4096), large = view_of(data, weights, 32768);
  fit::ModelValues base(model, 3);
  std::vector<double> lo, hi;
  // Renderers have no ambient term: the exports hold ka at 0, and so does the search.
  for (const auto& p : model.params)
    for (int k = 0; k < (p.per_channel ? 3 : 1); ++k) {
      lo.push_back(p.name == "ka" ? 0.0 : p.lower);
      hi.push_back(p.name == "ka" ? 0.0 : p.upper);
    }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::pair<double, fit::ModelValues>> found;
  for (int s = 0; s < starts; ++s) {
    fit::ModelValues m = base;
    for (std::size_t i = 0; i < m.size(); ++i) {
      const double a = lo[i], b = hi[i];
      m.values[i] = a > 0 && b / a > 100 ? a * std::pow(b / a, u(rng)) : a + (b - a) * u(rng);
    }
    const double c = refine(small, m, lo, hi, 30);
    found.emplace_back(c, m);
  }
  std::sort(found.begin(), found.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  fit::ModelValues best = found[0].second;
  double best_cost = 1e300;
  for (std::size_t k = 0; k < found.size() && k < 3; ++k) {
    fit::ModelValues m = found[k].second;
    const double c = refine(large, m, lo, hi, 60);
    if (c < best_cost) {
      best_cost = c;
      best = m;
    }
  }
  return best;
}

struct TargetRow {
  const char* format;
  const char* model;
};
constexpr TargetRow kTargets[] = {{"gltf", "gltf"},
                                  {"mtl", "mtl"},
                                  {"mitsuba3", "mitsuba3"},
                                  {"pbrt", "pbrt"},
                                  {"mitsuba", "phong-normalized"},
                                  {"brdf-explorer", "ggx"}};

}  // namespace

int main(int argc, char** argv) {
  std::size_t max_materials = 40;
  std::string only;
  int starts = 24;
  bool search = true;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--materials") && i + 1 < argc)
      max_materials = std::stoul(argv[++i]);
    else if (!std::strcmp(argv[i], "--material") && i + 1 < argc)
      only = argv[++i];
    else if (!std::strcmp(argv[i], "--starts") && i + 1 < argc)
      starts = std::stoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-search"))
      search = false;
    else {
      std::fprintf(
          stderr,
          "usage: bench_fidelity [--materials N] [--material NAME] [--starts K] [--no-search]\n");
      return 2;
    }
  }
  const std::vector<Network> nets = load_networks();
  const auto dir = std::filesystem::temp_directory_path() / "gonio_bench_fidelity";
  std::filesystem::create_directories(dir);
  std::printf("%-28s %-14s %10s %10s %7s %8s %8s\n", "material", "target", "E export", "E search",
              "ratio", "time s", "cpu s");
  double worst_ratio = 0, worst_time = 0;
  std::size_t done = 0, over_ratio = 0, over_time = 0;
  for (const Network& net : nets) {
    if (!only.empty() && net.name != only) continue;
    if (done++ >= max_materials) break;
    const SampleSet data = tabulate(net);
    const std::vector<double> weights = fit::solid_angle_weights(data);
    for (const TargetRow& t : kTargets) {
      const output::ExportFormat f = output::parse_export_format(t.format);
      const double t0 = now(), c0 = cpu_now();
      const output::ExportReport rep =
          output::export_data(data, net.name, f, dir / output::default_file_name(f, net.name));
      const double seconds = now() - t0, cpu = cpu_now() - c0;
      const double e_export = rep.conversion ? rep.conversion->fidelity : -1;
      double e_best = -1, ratio = 0;
      if (search) {
        const fit::ModelValues best =
            dense_search(data, weights, *fit::find_fit_model(t.model), starts, 1234);
        e_best = fit::fidelity(data, best);
        ratio = e_export / std::min(e_best, e_export);
        if (ratio > 1.1) {  // what the search found, to compare with the export's file
          std::printf("  search's values:");
          const auto names = best.names(rgb_channels());
          for (std::size_t i = 0; i < best.size(); ++i)
            std::printf(" %s=%.4g", names[i].c_str(), best.values[i]);
          std::printf("\n");
        }
        worst_ratio = std::max(worst_ratio, ratio);
        over_ratio += ratio > 1.1 ? 1 : 0;
      }
      worst_time = std::max(worst_time, seconds);
      over_time += seconds > 1.0 ? 1 : 0;
      std::printf("%-28s %-14s %10.5f %10.5f %7.3f %8.3f %8.3f\n", net.name.c_str(), t.format,
                  e_export, e_best, ratio, seconds, cpu);
      std::fflush(stdout);
    }
  }
  std::printf(
      "summary: %zu materials x %zu targets; worst ratio %.3f (%zu above 1.1), worst export "
      "time %.3f s (%zu above 1 s)\n",
      std::min(done, max_materials), std::size(kTargets), worst_ratio, over_ratio, worst_time,
      over_time);
  return 0;
}
