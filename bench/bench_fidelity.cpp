// Fidelity benchmark of the exports on the 40 realistic materials of data_realistic/nbrdf/
// (neural fits of MERL measurements, evaluated by tests/support/nbrdf.hpp and tabulated here as
// MERL tables of 90 x 90 x 180 cells). For each material and export target: E of gonio's export
// fitted to the table (fit/model_fit.hpp), E of the best the target's model reaches by an
// independent dense multi-start search in this file (random starts over the whole parameter box,
// each refined by its own projected Gauss-Newton on the bench's own formulas of the targets'
// models, written from their specifications and checked against core's on random points), their
// ratio (target <= 1.1), and the wall time of the export with its ratio to the 1 s target.
// Usage: bench_fidelity [--materials N] [--material NAME] [--starts K] [--no-search]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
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
#include "gonio/core/models.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/output/export.hpp"

#include "../tests/support/nbrdf.hpp"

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

// The 40 materials of data_realistic/nbrdf/, in the order of their names.
std::vector<test::NeuralBrdf> load_networks() {
  const std::filesystem::path dir =
      std::filesystem::path(GONIO_SOURCE_DIR) / "data_realistic" / "nbrdf";
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".json") files.push_back(e.path());
  if (files.empty()) throw std::runtime_error(dir.string() + ": no networks");
  std::sort(files.begin(), files.end());
  std::vector<test::NeuralBrdf> out;
  for (const auto& f : files) out.emplace_back(f);
  return out;
}

// The network tabulated at the MERL cell centres; cells below the horizon are left out.
SampleSet tabulate(const test::NeuralBrdf& net) {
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
        net.eval(wi, wo, std::span<double>(&f[cell * 3], 3));
        dirs[cell] = DirectionPair::from_vectors(wi, wo);
      }
  });
  SampleSet s(rgb_channels(), false);
  s.reserve(static_cast<std::size_t>(merl::kCells));
  for (std::size_t cell = 0; cell < dirs.size(); ++cell)
    if (f[cell * 3] >= 0) s.push_back(dirs[cell], std::span<const double>(&f[cell * 3], 3));
  return s;
}

// --- The targets' formulas, written here from their specifications and renderers' sources -------
// (docs/models.md cites them), independent of core's model code: the search below evaluates only
// these, and main() checks them against core's models on random points. Each gives
// y = pi f_r cos_i of one channel for the local parameter vector p (the parameters in the order
// of the model's table row) and the directions wi (to the light) and wo (to the viewer), N = +z.
namespace independent {

struct Frame {
  double nl, nv, nh, vh;  // N.wi, N.wo, N.h, wo.h with h the half vector
  Vec3 wi, wo;
};
Frame frame(const Vec3& wi, const Vec3& wo) {
  const Vec3 h = (wi + wo).normalized();
  return {wi.z(), wo.z(), h.z(), wo.dot(h), wi, wo};
}
double pow5(double x) {
  return x * x * x * x * x;
}
// Trowbridge-Reitz (GGX) distribution.
double ggx_d(double nh, double a) {
  const double a2 = a * a, d = nh * nh * (a2 - 1) + 1;
  return nh > 0 ? a2 / (kPi * d * d) : 0.0;
}
// Smith's Lambda for GGX.
double lambda(double c, double a) {
  const double tan2 = (1 - c * c) / (c * c);
  return 0.5 * (std::sqrt(1 + a * a * tan2) - 1);
}
// glTF Sample Renderer's V_GGX (height-correlated Smith over 4 N.L N.V).
double gltf_v(double nl, double nv, double a) {
  const double a2 = a * a;
  return 0.5 / (nl * std::sqrt(nv * nv * (1 - a2) + a2) + nv * std::sqrt(nl * nl * (1 - a2) + a2));
}
// Fresnel reflectance of a dielectric of relative index eta > 1, from outside (Snell + Fresnel's
// equations), which is Mitsuba 3's fresnel_conductor with k = 0.
double fresnel_dielectric(double ci, double eta) {
  const double ct = std::sqrt(std::max(0.0, 1 - (1 - ci * ci) / (eta * eta)));
  const double rs = (ci - eta * ct) / (ci + eta * ct), rp = (eta * ci - ct) / (eta * ci + ct);
  return 0.5 * (rs * rs + rp * rp);
}
// pbrt-v4's FrComplex (util/scattering.h) in complex arithmetic.
double fr_complex(double ci, std::complex<double> eta) {
  const double sin2_i = 1 - ci * ci;
  const std::complex<double> sin2_t = sin2_i / (eta * eta), cos_t = std::sqrt(1.0 - sin2_t);
  const std::complex<double> parl = (eta * ci - cos_t) / (eta * ci + cos_t);
  const std::complex<double> perp = (ci - eta * cos_t) / (ci + eta * cos_t);
  return 0.5 * (std::norm(parl) + std::norm(perp));
}

// glTF 2.0 Appendix B with KHR_materials_ior and KHR_materials_specular (white specularColor):
// p = base_color, metallic, roughness, specular, ior.
double gltf(const double* p, const Frame& f) {
  const double a = p[2] * p[2], dv = ggx_d(f.nh, a) * gltf_v(f.nl, f.nv, a);
  const double f0 = std::pow((p[4] - 1) / (p[4] + 1), 2), x = pow5(1 - std::abs(f.vh));
  const double fr = f0 + (1 - f0) * x;
  const double dielectric = (1 - p[3] * fr) * p[0] / kPi + p[3] * fr * dv;
  const double metal = (p[0] + (1 - p[0]) * x) * dv;
  return kPi * f.nl * ((1 - p[1]) * dielectric + p[1] * metal);
}
// three.js MeshPhongMaterial (BRDF_Lambert + BRDF_BlinnPhong): p = kd, ks, ns.
double mtl(const double* p, const Frame& f) {
  const double fresnel = p[1] + (1 - p[1]) * pow5(1 - f.vh);
  const double blinn =
      fresnel * 0.25 * (p[2] * 0.5 + 1) / kPi * std::pow(std::max(0.0, f.nh), p[2]);
  return kPi * f.nl * (p[0] / kPi + blinn);
}
// Mitsuba 3 blendbsdf(diffuse, roughconductor GGX, k = 0): p = diffuse, specular, eta, alpha.
double mitsuba3(const double* p, const Frame& f) {
  auto g1 = [&](double c) { return 2 / (1 + std::sqrt(1 + p[3] * p[3] * (1 - c * c) / (c * c))); };
  const double spec =
      fresnel_dielectric(f.vh, p[2]) * ggx_d(f.nh, p[3]) * g1(f.nl) * g1(f.nv) / (4 * f.nl * f.nv);
  return kPi * f.nl * (p[0] / kPi + p[1] * spec);
}
// pbrt-v4 mix(diffuse, conductor by reflectance): p = diffuse, reflectance, amount, roughness.
double pbrt(const double* p, const Frame& f) {
  const double r = std::clamp(p[1], 1e-12, 1 - 1e-12), k = 2 * std::sqrt(r) / std::sqrt(1 - r);
  const double g2 = 1 / (1 + lambda(f.nl, p[3]) + lambda(f.nv, p[3]));
  const double spec = fr_complex(f.vh, {1.0, k}) * ggx_d(f.nh, p[3]) * g2 / (4 * f.nl * f.nv);
  return kPi * f.nl * ((1 - p[2]) * p[0] / kPi + p[2] * spec);
}
// Normalized Phong (Mitsuba 0.6 phong) plus the ambient term: p = ka, kd, ks, ns.
double phong_normalized(const double* p, const Frame& f) {
  const Vec3 mirror = 2 * f.wi.z() * Vec3::UnitZ() - f.wi;
  const double lobe = std::pow(std::max(0.0, f.wo.dot(mirror)), p[3]);
  return p[0] + kPi * f.nl * (p[1] / kPi + p[2] * (p[3] + 2) / (2 * kPi) * lobe);
}
// Lambert + GGX, height-correlated Smith, Schlick Fresnel: p = kd, f0, alpha.
double ggx(const double* p, const Frame& f) {
  const double g2 = 1 / (1 + lambda(f.nl, p[2]) + lambda(f.nv, p[2]));
  const double fresnel = p[1] + (1 - p[1]) * pow5(1 - f.vh);
  return kPi * f.nl * (p[0] / kPi + ggx_d(f.nh, p[2]) * g2 * fresnel / (4 * f.nl * f.nv));
}

}  // namespace independent

using Formula = double (*)(const double* p, const independent::Frame& f);

// The independent search's view of the data: geometry, cube-root targets and weights of a
// stratified subsample (every k-th sample) within 80 degrees.
struct View {
  std::vector<independent::Frame> geo;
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
    v.geo.push_back(independent::frame(d.wi(), d.wo()));
    for (std::size_t c = 0; c < 3; ++c)
      v.t.push_back(std::cbrt(kPi * data.value(c)[i] * std::cos(d.theta_i)));
    v.w.push_back(weights[i]);
  }
  return v;
}

// The cost 1/2 sum w (cbrt(y_model) - t)^2 and, with grad, J'r and J'J in the global layout; the
// derivatives by forward differences of the bench's own formula.
double cost_of(const View& v, Formula y_of, const ModelValues& m, std::vector<double>* g,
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
  std::vector<double> grad(L), p(L);
  double cost = 0;
  for (std::size_t k = 0; k < v.geo.size(); ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      const double y = y_of(loc[c].data(), v.geo[k]);
      const double cy = std::cbrt(y), r = cy - v.t[k * 3 + c];
      cost += 0.5 * v.w[k] * r * r;
      if (!g) continue;
      p = loc[c];
      for (std::size_t a = 0; a < L; ++a) {
        const double step = 1e-7 * (std::abs(p[a]) + 1e-3);
        p[a] = loc[c][a] + step;
        grad[a] = (y_of(p.data(), v.geo[k]) - y) / step;
        p[a] = loc[c][a];
      }
      const double d = 1.0 / (3.0 * std::max(cy * cy, 1e-12));
      for (std::size_t a = 0; a < L; ++a) {
        (*g)[gi[c][a]] += v.w[k] * d * grad[a] * r;
        for (std::size_t b = 0; b < L; ++b)
          (*H)[gi[c][a] * P + gi[c][b]] += v.w[k] * d * grad[a] * d * grad[b];
      }
    }
  return cost;
}

// E of the bench's formula at m over the view (every sample within 80 degrees, weighted towards
// uniform solid angle).
double fidelity_of(const View& v, Formula y_of, const ModelValues& m) {
  double num = 0, den = 0;
  std::vector<std::vector<double>> loc(3);
  for (std::size_t c = 0; c < 3; ++c) loc[c] = m.local(c);
  for (std::size_t k = 0; k < v.geo.size(); ++k)
    for (std::size_t c = 0; c < 3; ++c) {
      const double r = std::cbrt(y_of(loc[c].data(), v.geo[k])) - v.t[k * 3 + c];
      num += v.w[k] * r * r;
      den += v.w[k] * v.t[k * 3 + c] * v.t[k * 3 + c];
    }
  return std::sqrt(num / den);
}

// Projected Gauss-Newton with step halving (damped by a Levenberg term), from x.
double refine(const View& v, Formula y_of, ModelValues& m, const std::vector<double>& lo,
              const std::vector<double>& hi, int iterations) {
  const std::size_t P = m.size();
  std::vector<double> g, H;
  double cost = cost_of(v, y_of, m, &g, &H), mu = 1e-3;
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
      ModelValues trial = m;
      for (std::size_t a = 0; a < A; ++a)
        trial.values[act[a]] = std::clamp(m.values[act[a]] + rhs[a], lo[act[a]], hi[act[a]]);
      const double c = cost_of(v, y_of, trial, nullptr, nullptr);
      if (c < cost) {
        const double gain = cost - c;
        m = trial;
        cost = cost_of(v, y_of, m, &g, &H);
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
ModelValues dense_search(const SampleSet& data, const std::vector<double>& weights,
                         const ReflectanceModel& model, Formula y_of, int starts,
                         std::uint32_t seed) {
  const View small = view_of(data, weights, 4096), large = view_of(data, weights, 32768);
  ModelValues base(model, 3);
  std::vector<double> lo, hi;
  // Renderers have no ambient term: the exports hold ka at 0, and so does the search.
  for (const auto& p : model.params)
    for (int k = 0; k < (p.per_channel ? 3 : 1); ++k) {
      lo.push_back(p.name == "ka" ? 0.0 : p.lower);
      hi.push_back(p.name == "ka" ? 0.0 : p.upper);
    }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::pair<double, ModelValues>> found;
  for (int s = 0; s < starts; ++s) {
    ModelValues m = base;
    for (std::size_t i = 0; i < m.size(); ++i) {
      const double a = lo[i], b = hi[i];
      m.values[i] = a > 0 && b / a > 100 ? a * std::pow(b / a, u(rng)) : a + (b - a) * u(rng);
    }
    const double c = refine(small, y_of, m, lo, hi, 30);
    found.emplace_back(c, m);
  }
  std::sort(found.begin(), found.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  ModelValues best = found[0].second;
  double best_cost = 1e300;
  for (std::size_t k = 0; k < found.size() && k < 3; ++k) {
    ModelValues m = found[k].second;
    const double c = refine(large, y_of, m, lo, hi, 60);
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
  Formula formula;  // the bench's own
};
constexpr TargetRow kTargets[] = {{"gltf", "gltf", independent::gltf},
                                  {"mtl", "mtl", independent::mtl},
                                  {"mitsuba3", "mitsuba3", independent::mitsuba3},
                                  {"pbrt", "pbrt", independent::pbrt},
                                  {"mitsuba", "phong-normalized", independent::phong_normalized},
                                  {"brdf-explorer", "ggx", independent::ggx}};

// The largest relative difference between the bench's formula and core's model over random
// parameters within the bounds and random direction pairs within 80 degrees.
double formula_agreement(const TargetRow& t) {
  const ReflectanceModel& m = *find_reflectance_model(t.model);
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(0, 1);
  const double c80 = std::cos(deg_to_rad(80.0));
  double worst = 0;
  for (int k = 0; k < 20000; ++k) {
    std::vector<double> p;
    for (const ModelParam& q : m.params) {
      const double hi = std::min(q.upper, q.lower + (q.name == "ns" ? 500.0 : 10.0));
      p.push_back(q.lower + (hi - q.lower) * u(rng));
    }
    const DirectionPair d{std::acos(c80 + (1 - c80) * u(rng)), 2 * kPi * u(rng),
                          std::acos(c80 + (1 - c80) * u(rng)), 2 * kPi * u(rng)};
    const double mine = t.formula(p.data(), independent::frame(d.wi(), d.wo()));
    const double cores = m.value(p.data(), PairGeometry::from(d.wi(), d.wo()));
    worst = std::max(worst, std::abs(mine - cores) / std::max(std::abs(cores), 1e-300));
  }
  return worst;
}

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
  const std::vector<test::NeuralBrdf> nets = load_networks();
  const auto dir = std::filesystem::temp_directory_path() / "gonio_bench_fidelity";
  std::filesystem::create_directories(dir);
  // The bench's formulas against core's models: they must agree to rounding.
  for (const TargetRow& t : kTargets)
    std::printf(
        "formula check %-14s (%s): bench vs core, worst relative difference %.2e over "
        "20000 random points\n",
        t.format, t.model, formula_agreement(t));
  std::printf("%-28s %-14s %10s %10s %7s %8s %8s %8s\n", "material", "target", "E export",
              "E search", "ratio", "time s", "/ 1 s", "cpu s");
  double worst_ratio = 0, worst_time = 0;
  std::size_t done = 0, over_ratio = 0, over_time = 0;
  for (const test::NeuralBrdf& net : nets) {
    if (!only.empty() && net.name() != only) continue;
    if (done++ >= max_materials) break;
    const SampleSet data = tabulate(net);
    const std::vector<double> weights = fit::solid_angle_weights(data);
    const View everything = view_of(data, weights, data.size());
    for (const TargetRow& t : kTargets) {
      const output::ExportFormat f = output::parse_export_format(t.format);
      const double t0 = now(), c0 = cpu_now();
      const output::ExportReport rep =
          output::export_data(data, net.name(), f, dir / output::default_file_name(f, net.name()));
      const double seconds = now() - t0, cpu = cpu_now() - c0;
      const double e_export = rep.conversion ? rep.conversion->fidelity : -1;
      double e_best = -1, ratio = 0;
      if (search) {
        const ModelValues best =
            dense_search(data, weights, *find_reflectance_model(t.model), t.formula, starts, 1234);
        e_best = fidelity_of(everything, t.formula, best);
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
      std::printf("%-28s %-14s %10.5f %10.5f %7.3f %8.3f %8.3f %8.3f\n", net.name().c_str(),
                  t.format, e_export, e_best, ratio, seconds, seconds / 1.0, cpu);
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
