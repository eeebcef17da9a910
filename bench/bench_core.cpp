// Core benchmarks: reading a 1,000,000-row CSV sample file (3 channels with sigma) with
// gonio's reader against a naive std::getline + std::stod reader in the same run, and writing it.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gonio/core/csv.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/core/random.hpp"
#include "gonio/core/synth.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// The obvious reader: getline per line, split with a stringstream, std::stod per field.
std::size_t naive_read(const std::filesystem::path& path, std::vector<std::vector<double>>& cols) {
  std::ifstream in(path);
  std::string line, field;
  bool header = true;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header) {
      std::istringstream h(line);
      while (std::getline(h, field, ',')) cols.emplace_back();
      header = false;
      continue;
    }
    std::istringstream ls(line);
    std::size_t c = 0;
    while (std::getline(ls, field, ',')) cols[c++].push_back(std::stod(field));
    ++rows;
  }
  return rows;
}

struct Timing {
  double wall = 1e300;  // seconds, best of the repeats
  double cpu = 1e300;   // process CPU seconds, best of the repeats (robust on a busy machine)
};

template <class F>
Timing best_of(int repeats, F&& f) {
  Timing t;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    const std::clock_t c0 = std::clock();
    f();
    t.cpu = std::min(t.cpu, static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    t.wall = std::min(t.wall, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t rows = 1'000'000;
  if (argc > 1) rows = std::stoull(argv[1]);
  using namespace gonio;
  // Realistic content: random geometries, three channels, values with noise and sigma.
  SampleSet set(rgb_channels(), true);
  set.reserve(rows);
  const CounterRng rng(1, stream_id("bench"));
  for (std::size_t k = 0; k < rows; ++k) {
    const DirectionPair d{std::acos(rng.uniform(k, 0)), 2 * kPi * rng.uniform(k, 1),
                          std::acos(rng.uniform(k, 2)), 2 * kPi * rng.uniform(k, 3)};
    const double v[3] = {rng.uniform(k, 4), 0.5 * rng.uniform(k, 5), 10 * rng.uniform(k, 6)};
    const double s[3] = {0.01 * v[0] + 1e-4, 0.01 * v[1] + 1e-4, 0.01 * v[2] + 1e-4};
    set.push_back(d, v, s);
  }
  const auto path = std::filesystem::temp_directory_path() / "gonio_bench_core.csv";
  const Timing t_write = best_of(1, [&] { write_csv(path, set); });
  const auto bytes = std::filesystem::file_size(path);

  std::size_t got = 0;
  const Timing t_gonio = best_of(3, [&] { got = read_csv(path).size(); });
  std::size_t naive_rows = 0;
  const Timing t_naive = best_of(1, [&] {
    std::vector<std::vector<double>> cols;
    naive_rows = naive_read(path, cols);
  });
  std::filesystem::remove(path);
  if (got != rows || naive_rows != rows) {
    std::fprintf(stderr, "row count mismatch: gonio %zu, naive %zu, expected %zu\n", got,
                 naive_rows, rows);
    return 1;
  }
  const double n = static_cast<double>(rows);
  std::printf("csv file: %zu rows x (4 angles + 3 channels + 3 sigma), %.1f MB\n", rows,
              static_cast<double>(bytes) / 1e6);
  auto line = [&](const char* what, const Timing& t) {
    std::printf("%-36s wall %.3f s (%.2f Mrows/s)  cpu %.3f s (%.2f Mrows/s)\n", what, t.wall,
                n / t.wall / 1e6, t.cpu, n / t.cpu / 1e6);
  };
  line("csv write (gonio::write_csv)", t_write);
  line("csv read  (gonio::read_csv)", t_gonio);
  line("csv read  (baseline getline+stod)", t_naive);
  std::printf("read speed-up over the baseline: %.1fx wall, %.1fx cpu\n",
              t_naive.wall / t_gonio.wall, t_naive.cpu / t_gonio.cpu);
  return 0;
}
