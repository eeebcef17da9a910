// Lookup benchmark: interpolated lookups in a MERL-resolution isotropic RGB table (90 x 90 x 180,
// a glossy two-lobe material), in million lookups per second of one core (thread CPU time), against
// the target of 20 M/s and against the nearest-cell lookup measured in the same run.
// Cases: nearest cell by angles (the baseline), trilinear by Rusinkiewicz angles (lookup and
// lookup_many), and trilinear from directions including the reciprocity fold (eval per pair and
// eval_many). Random direction pairs (uniform over the hemisphere pair) are the hard case and the
// headline; the pixel rows of a rendered sphere are a coherent case, printed for information.
#include <time.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "bench_tables.hpp"
#include "gonio/store/table.hpp"
#include "gonio/store/tabulated.hpp"

using namespace gonio::store;

using namespace gonio;
using namespace gonio::bench;

namespace {

constexpr double kTarget = 20e6;  // lookups per second per core (issue 5)

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double load_average() {
  double l[1] = {0};
  std::FILE* f = std::fopen("/proc/loadavg", "r");
  if (f) {
    if (std::fscanf(f, "%lf", &l[0]) != 1) l[0] = -1;
    std::fclose(f);
  }
  return l[0];
}

// Anonymous memory of this process on transparent huge pages, MB (-1 when unknown).
double huge_page_mb() {
  std::FILE* f = std::fopen("/proc/self/smaps_rollup", "r");
  if (!f) return -1;
  char line[256];
  double kb = -1;
  while (std::fgets(line, sizeof line, f))
    if (std::sscanf(line, "AnonHugePages: %lf kB", &kb) == 1) break;
  std::fclose(f);
  return kb < 0 ? -1 : kb / 1024;
}

struct Pairs {
  std::vector<Vec3> wi, wo;
  std::vector<double> th, td, pd;  // Rusinkiewicz angles (std::acos / atan2) of the same pairs
  void finish() {
    th.resize(wi.size());
    td.resize(wi.size());
    pd.resize(wi.size());
    for (std::size_t i = 0; i < wi.size(); ++i) {
      const HalfDiff hd = to_half_diff(wi[i], wo[i]);
      th[i] = hd.theta_h;
      td[i] = hd.theta_d;
      pd[i] = hd.phi_d;
    }
  }
};

// Uniform over the hemisphere pair (z uniform in (0, 1], azimuth uniform).
Pairs random_pairs(std::size_t n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  auto dir = [&] {
    const double z = std::max(1.0 - u(rng), 1e-6), ph = 2 * kPi * u(rng), s = std::sqrt(1 - z * z);
    return Vec3(s * std::cos(ph), s * std::sin(ph), z);
  };
  Pairs p;
  p.wi.reserve(n);
  p.wo.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.wi.push_back(dir());
    p.wo.push_back(dir());
  }
  p.finish();
  return p;
}

// The pairs an orthographic camera on +z sees on a unit sphere lit by a distant light, pixel row
// by pixel row (local frames from a tangent field following the rows); pixels whose light or view
// is below the local horizon are left out.
Pairs pixel_rows(std::size_t n) {
  const Vec3 light = Vec3(0.6, 0.35, 0.72).normalized(), view(0, 0, 1);
  const int res = static_cast<int>(std::sqrt(static_cast<double>(n) * 4 / kPi * 1.6)) + 1;
  Pairs p;
  for (int y = 0; y < res && p.wi.size() < n; ++y)
    for (int x = 0; x < res && p.wi.size() < n; ++x) {
      const double px = (x + 0.5) / res * 2 - 1, py = (y + 0.5) / res * 2 - 1;
      const double r2 = px * px + py * py;
      if (r2 >= 1) continue;
      const Vec3 nrm(px, py, std::sqrt(1 - r2));
      const Vec3 t = Vec3(nrm.z(), 0, -nrm.x()).normalized();
      const Vec3 b = nrm.cross(t);
      const Vec3 wi(light.dot(t), light.dot(b), light.dot(nrm));
      const Vec3 wo(view.dot(t), view.dot(b), view.dot(nrm));
      if (wi.z() <= 0 || wo.z() <= 0) continue;
      p.wi.push_back(wi);
      p.wo.push_back(wo);
    }
  p.finish();
  return p;
}

struct Timing {
  double cpu = 1e30, wall = 1e30;
};

constexpr std::size_t kChunk = 256;  // pairs per batch call (a renderer's tile row)

struct Cases {
  const TabulatedBrdf& brdf;
  const Pairs& p;
  std::vector<double> out = std::vector<double>(kChunk * 3);
  double sink = 0;

  void nearest() {
    double fr[3];
    for (std::size_t i = 0; i < p.wi.size(); ++i) {
      brdf.nearest(p.th[i], p.td[i], p.pd[i], fr);
      sink += fr[0];
    }
  }
  void lookup() {
    double fr[3];
    for (std::size_t i = 0; i < p.wi.size(); ++i) {
      brdf.lookup(p.th[i], p.td[i], p.pd[i], fr);
      sink += fr[1];
    }
  }
  void lookup_many() {
    const std::size_t n = p.wi.size();
    for (std::size_t i = 0; i < n; i += kChunk) {
      const std::size_t m = std::min(kChunk, n - i);
      brdf.lookup_many({p.th.data() + i, m}, {p.td.data() + i, m}, {p.pd.data() + i, m}, out);
      sink += out[1];
    }
  }
  void eval() {
    double fr[3];
    for (std::size_t i = 0; i < p.wi.size(); ++i) {
      brdf.eval(p.wi[i], p.wo[i], fr);
      sink += fr[2];
    }
  }
  void eval_many() {
    const std::size_t n = p.wi.size();
    for (std::size_t i = 0; i < n; i += kChunk) {
      const std::size_t m = std::min(kChunk, n - i);
      brdf.eval_many({p.wi.data() + i, m}, {p.wo.data() + i, m}, out);
      sink += out[2];
    }
  }
};

struct Row {
  const char* name;
  void (Cases::*run)();
  Timing t;
};

// Runs every case once per round, rounds interleaved so a burst of load hits all cases alike;
// keeps the best CPU and wall time of each.
std::vector<Row> measure(const TabulatedBrdf& brdf, const Pairs& p, int rounds, double& sink) {
  std::vector<Row> rows = {
      {"nearest cell by angles (baseline)", &Cases::nearest, {}},
      {"trilinear by angles, lookup()", &Cases::lookup, {}},
      {"trilinear by angles, lookup_many()", &Cases::lookup_many, {}},
      {"trilinear from (wi, wo), eval()", &Cases::eval, {}},
      {"trilinear from (wi, wo), eval_many()", &Cases::eval_many, {}},
  };
  Cases c{brdf, p};
  for (int r = 0; r < rounds; ++r)
    for (auto& row : rows) {
      const double w0 = wall_seconds(), c0 = thread_cpu_seconds();
      (c.*row.run)();
      row.t.cpu = std::min(row.t.cpu, thread_cpu_seconds() - c0);
      row.t.wall = std::min(row.t.wall, wall_seconds() - w0);
    }
  sink += c.sink;
  return rows;
}

double rate(const Pairs& p, const Timing& t) {
  return static_cast<double>(p.wi.size()) / t.cpu;
}

void print(const char* title, const Pairs& p, const std::vector<Row>& rows) {
  std::printf("%s, %zu pairs per round\n", title, p.wi.size());
  std::printf("  %-40s %8s %8s %10s %11s\n", "", "M/s CPU", "M/s wall", "vs 20 M/s", "vs nearest");
  const double base = rate(p, rows[0].t);
  for (const auto& r : rows)
    std::printf("  %-40s %8.1f %8.1f %9.2fx %10.2fx\n", r.name, rate(p, r.t) / 1e6,
                static_cast<double>(p.wi.size()) / r.t.wall / 1e6, rate(p, r.t) / kTarget,
                rate(p, r.t) / base);
}

// Largest difference between the batch and scalar paths and between eval and lookup by the
// reference angles, relative to the value.
void check(const TabulatedBrdf& brdf, const Pairs& p) {
  const std::size_t n = std::min<std::size_t>(p.wi.size(), 1 << 16);
  std::vector<double> many(n * 3), lmany(n * 3);
  brdf.eval_many({p.wi.data(), n}, {p.wo.data(), n}, many);
  brdf.lookup_many({p.th.data(), n}, {p.td.data(), n}, {p.pd.data(), n}, lmany);
  double batch = 0, angles = 0, lbatch = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double a[3], b[3];
    brdf.eval(p.wi[i], p.wo[i], a);
    brdf.lookup(p.th[i], p.td[i], p.pd[i], b);
    for (int c = 0; c < 3; ++c) {
      batch = std::max(batch, std::abs(many[i * 3 + c] - a[c]) / a[c]);
      lbatch = std::max(lbatch, std::abs(lmany[i * 3 + c] - b[c]) / b[c]);
      angles = std::max(angles, std::abs(a[c] - b[c]) / b[c]);
    }
  }
  std::printf(
      "  consistency over %zu pairs: eval_many vs eval %.1e, lookup_many vs lookup %.1e, eval "
      "(fast angles) vs lookup (std::acos / atan2 angles) %.1e (max relative difference)\n",
      n, batch, lbatch, angles);
}

}  // namespace

int main(int argc, char** argv) {
  const std::size_t n = argc > 1 ? std::stoul(argv[1]) : std::size_t{1} << 20;
  const int rounds = argc > 2 ? std::stoi(argv[2]) : 7;
  const double load0 = load_average();
  const IsotropicTable table = tabulate(two_lobes(), 0, 0);
  const TabulatedBrdf brdf(table);
  const Pairs rnd = random_pairs(n), rows = pixel_rows(n);
  std::printf(
      "bench_lookup: MERL-resolution isotropic RGB table %d x %d x %d (two GGX lobes), lookup "
      "table %.1f MB (float; %.0f MB of the process on huge pages), best of %d "
      "rounds; load average %.2f at start\n",
      table.n_theta_h, table.n_theta_d, table.n_phi_d,
      static_cast<double>(brdf.lookup_table_bytes()) / 1e6, huge_page_mb(), rounds, load0);
  double sink = 0;
  const auto r_rnd = measure(brdf, rnd, rounds, sink);
  const auto r_rows = measure(brdf, rows, rounds, sink);
  print("random directions (uniform over the hemisphere pair) -- the issue's case", rnd, r_rnd);
  check(brdf, rnd);
  print("pixel rows of a rendered sphere (coherent; for information only)", rows, r_rows);
  const double scalar = rate(rnd, r_rnd[3].t), batch = rate(rnd, r_rnd[4].t);
  std::printf(
      "target (issue 5: trilinear with reciprocity, 20 M/s per core, random directions, from "
      "(wi, wo)):\n  eval_many %.1f M/s (%.2fx): %s; eval per pair %.1f M/s (%.2fx): %s\n",
      batch / 1e6, batch / kTarget, batch >= kTarget ? "MET" : "MISSED", scalar / 1e6,
      scalar / kTarget, scalar >= kTarget ? "MET" : "MISSED");
  std::printf(
      "load average %.2f at end (figures are CPU time; a loaded machine still lowers them "
      "through shared caches and memory bandwidth)\n",
      load_average());
  if (sink == 42) std::printf(" ");
  return 0;
}
