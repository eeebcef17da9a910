// Benchmark of the Phong fitter on MERL-sized data (1,458,000 samples x 3 channels): wall time
// and peak memory of fit_phong with default settings (initialisation included), against the
// naive Ceres formulation (one AutoDiffCostFunction residual per sample and channel) on the
// same data, with both final costs. Usage: bench_fit [--samples N] [--no-naive] [--repeat K]
#include <ceres/ceres.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "gonio/core/phong.hpp"
#include "gonio/core/random.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::fit;

namespace {

using namespace gonio;

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Peak resident set (VmHWM) and current resident set (VmRSS) in bytes.
std::size_t proc_status(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t len = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, len, key) == 0) return std::stoull(line.substr(len + 1)) * 1024;
  return 0;
}
// Resets VmHWM to the current RSS (Linux: write 5 to clear_refs).
void reset_peak() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a;
  in >> a;
  return a;
}

SampleSet make_data(std::size_t n, const PhongModel& truth, double rel) {
  SampleSet s(rgb_channels(), false);
  s.set_allow_negative(true);
  s.reserve(n);
  const CounterRng rng(7, stream_id("bench.fit"));
  std::vector<double> v(3);
  for (std::size_t k = 0; k < n; ++k) {
    const DirectionPair d{std::acos(rng.uniform(k, 0)), 2 * kPi * rng.uniform(k, 1),
                          std::acos(rng.uniform(k, 2)), 2 * kPi * rng.uniform(k, 3)};
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    for (std::size_t c = 0; c < 3; ++c) {
      const double y = truth.eval_y(c, g) * (1 + rel * rng.normal(k, 4 + c));
      v[c] = y / (kPi * std::max(g.cos_i, 1e-12));
    }
    s.push_back(d, v);
  }
  return s;
}

// The floor for one fit pass: a single-threaded pass over precomputed (cos_i, log cos_r)
// evaluating the classic model and accumulating the per-channel Gauss-Newton sums, as every
// refinement iteration must. Returns the best of `repeat` timings in seconds.
double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double one_pass_seconds(const SampleSet& data, const PhongModel& m, int repeat, double& sink,
                        double& cpu_best) {
  const std::size_t n = data.size();
  std::vector<double> ci(n), lc(n), y(3 * n);
  for (std::size_t k = 0; k < n; ++k) {
    const DirectionPair d = data.direction(k);
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    ci[k] = std::max(g.cos_i, 0.0);
    lc[k] = g.cos_r > 0 ? std::log(g.cos_r) : -1e30;
    for (std::size_t c = 0; c < 3; ++c) y[3 * k + c] = kPi * ci[k] * data.value(c)[k];
  }
  double best = 1e30;
  cpu_best = 1e30;
  for (int r = 0; r < repeat; ++r) {
    const double t0 = now(), c0 = thread_cpu_seconds();
    double acc[3][14] = {};
    for (std::size_t k = 0; k < n; ++k) {
      const double lobe = lc[k] > -1e29 ? std::exp(m.ns[0] * lc[k]) : 0.0;
      for (std::size_t c = 0; c < 3; ++c) {
        const double r0 = m.ka[c] + m.kd[c] * ci[k] + m.ks[c] * lobe - y[3 * k + c];
        const double j[4] = {1.0, ci[k], lobe, m.ks[c] * lobe * lc[k]};
        double* h = acc[c];
        int q = 0;
        for (int a = 0; a < 4; ++a)
          for (int b = a; b < 4; ++b) h[q++] += j[a] * j[b];
        for (int a = 0; a < 4; ++a) h[10 + a] += j[a] * r0;
      }
    }
    best = std::min(best, now() - t0);
    cpu_best = std::min(cpu_best, thread_cpu_seconds() - c0);
    for (auto& row : acc)
      for (double v : row) sink += v;
  }
  return best;
}

// The naive formulation: one residual y_m - y per sample and channel.
struct SampleResidual {
  double ci, cr, y;
  template <class T>
  bool operator()(const T* ka, const T* kd, const T* ks, const T* ns, T* r) const {
    T lobe = T(0);
    if (cr > 0) lobe = ceres::pow(T(cr), ns[0]);
    r[0] = ka[0] + kd[0] * ci + ks[0] * lobe - y;
    return true;
  }
};

struct NaiveResult {
  PhongModel model;
  double cost = 0, seconds = 0;
  int iterations = 0;
  std::size_t peak = 0;
};

NaiveResult naive_fit(const SampleSet& data, const PhongModel& start, const FitOptions& o) {
  NaiveResult out;
  reset_peak();
  const double t0 = now();
  std::vector<double> ka = start.ka, kd = start.kd, ks = start.ks, ns = start.ns;
  ceres::Problem problem;
  for (std::size_t k = 0; k < data.size(); ++k) {
    const DirectionPair d = data.direction(k);
    const PhongGeometry g = PhongGeometry::from(d.wi(), d.wo());
    for (std::size_t c = 0; c < 3; ++c) {
      const double y = kPi * g.cos_i * data.value(c)[k];
      auto* cost = new ceres::AutoDiffCostFunction<SampleResidual, 1, 1, 1, 1, 1>(
          new SampleResidual{g.cos_i, g.cos_r, y});
      problem.AddResidualBlock(cost, nullptr, &ka[c], &kd[c], &ks[c], &ns[0]);
    }
  }
  for (std::size_t c = 0; c < 3; ++c)
    for (double* p : {&ka[c], &kd[c], &ks[c]}) problem.SetParameterLowerBound(p, 0, 0.0);
  problem.SetParameterLowerBound(&ns[0], 0, o.ns_min);
  problem.SetParameterUpperBound(&ns[0], 0, o.ns_max);
  ceres::Solver::Options so;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-10;
  so.gradient_tolerance = 1e-16;
  so.num_threads = 2;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.seconds = now() - t0;
  out.peak = proc_status("VmHWM:");
  out.model = start;
  out.model.ka = ka;
  out.model.kd = kd;
  out.model.ks = ks;
  out.model.ns = ns;
  out.cost = summary.final_cost;
  out.iterations = static_cast<int>(summary.iterations.size()) - 1;
  std::printf("naive: linear solver %s, %d residual blocks, %s\n",
              ceres::LinearSolverTypeToString(summary.linear_solver_type_used),
              summary.num_residual_blocks, summary.message.c_str());
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t n = 1458000;
  bool naive = true;
  int repeat = 5;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--samples") && i + 1 < argc)
      n = std::stoull(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-naive"))
      naive = false;
    else if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
      repeat = std::stoi(argv[++i]);
  }
  PhongModel truth(PhongVariant::Classic, 3, true);
  truth.ka = {0.01, 0.02, 0.015};
  truth.kd = {0.5, 0.3, 0.2};
  truth.ks = {0.4, 0.35, 0.3};
  truth.ns = {60};
  const SampleSet data = make_data(n, truth, 0.01);
  const double data_bytes = static_cast<double>(n) * (4 + 3) * sizeof(double);
  std::printf(
      "data: %zu samples x 3 channels, classic Phong truth (ns 60) with 1%% noise, %.1f MB\n", n,
      data_bytes / 1e6);

  FitOptions o;
  o.print_warnings = false;
  std::vector<double> times, cpu;
  FitResult ours;
  const std::size_t rss_before = proc_status("VmRSS:");
  std::size_t peak = 0;
  for (int r = 0; r < repeat; ++r) {
    reset_peak();
    const double t0 = now(), c0 = cpu_seconds();
    ours = fit_phong(data, o);
    times.push_back(now() - t0);
    cpu.push_back(cpu_seconds() - c0);
    peak = std::max(peak, proc_status("VmHWM:"));
  }
  std::sort(times.begin(), times.end());
  std::sort(cpu.begin(), cpu.end());
  const double t_best = times[0], t_median = times[times.size() / 2];
  double sink = 0;
  double cpu_pass = 0;
  const double t_pass = one_pass_seconds(data, ours.model, repeat, sink, cpu_pass);
  std::printf("load average %s (other processes share the cores: the best run is the figure)\n",
              load_average().c_str());
  std::printf(
      "fit_phong (default options, %d thread(s)), %d runs: best %.1f ms, median %.1f ms, "
      "%d iterations, cost %.12g\n",
      static_cast<int>(std::thread::hardware_concurrency()), repeat, 1e3 * t_best, 1e3 * t_median,
      ours.info.iterations, ours.info.cost);
  std::printf("  against the target 200 ms: %.2f x of it (target <= 1)\n", t_best / 0.2);
  std::printf(
      "  against one single-threaded model-and-sums pass over the data (best %.1f ms, same run):"
      " %.1f passes (sums checksum %.6g)\n",
      1e3 * t_pass, t_best / t_pass, sink);
  std::printf(
      "  CPU time (all threads): best %.1f ms, median %.1f ms = %.1f CPU times of the pass "
      "(%.1f ms CPU); on 2 idle cores at least %.1f ms wall\n",
      1e3 * cpu[0], 1e3 * cpu[cpu.size() / 2], cpu[0] / cpu_pass, 1e3 * cpu_pass, 1e3 * cpu[0] / 2);
  std::printf(
      "fit_phong memory: sample data %.1f MB, RSS before %.1f MB, peak %.1f MB = %.2f x the "
      "sample data (target <= 2), increase %.1f MB = %.2f x the sample data\n",
      data_bytes / 1e6, rss_before / 1e6, peak / 1e6, peak / data_bytes,
      (static_cast<double>(peak) - static_cast<double>(rss_before)) / 1e6,
      (static_cast<double>(peak) - static_cast<double>(rss_before)) / data_bytes);
  std::printf("fitted: ka %.5f %.5f %.5f kd %.5f %.5f %.5f ks %.5f %.5f %.5f ns %.4f\n",
              ours.model.ka[0], ours.model.ka[1], ours.model.ka[2], ours.model.kd[0],
              ours.model.kd[1], ours.model.kd[2], ours.model.ks[0], ours.model.ks[1],
              ours.model.ks[2], ours.model.ns[0]);
  if (!naive) return 0;

  const PhongModel start = initial_phong(data, o);
  const NaiveResult nv = naive_fit(data, start, o);
  const double naive_cost = phong_cost(data, nv.model, o);
  std::printf(
      "naive Ceres (one AutoDiff residual per sample and channel, started from our "
      "initialisation, which its time leaves out): %.2f s, %d iterations, peak %.1f MB = %.2f x "
      "the sample data, "
      "cost %.12g (Ceres: %.12g)\n",
      nv.seconds, nv.iterations, nv.peak / 1e6, nv.peak / data_bytes, naive_cost, nv.cost);
  std::printf("speed ratio naive / fit_phong (best): %.0f x (target >= 100)\n",
              nv.seconds / t_best);
  std::printf(
      "final costs: fit_phong %.12g, naive %.12g, relative difference %.2e (target <= 1e-6)\n",
      ours.info.cost, naive_cost,
      std::abs(ours.info.cost - naive_cost) / std::max(naive_cost, 1e-300));
  return 0;
}
