// Store benchmark: file sizes of MERL-resolution isotropic tables of synthetic glossy materials
// (smooth, and with 1 % multiplicative noise) against half-float ZIP OpenEXR and the MERL binary,
// measured in the same run; decode time; precision check.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <half.h>

#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "bench_tables.hpp"
#include "gonio/store/codec.hpp"
#include "gonio/store/merl.hpp"
#include "gonio/store/store.hpp"
#include "gonio/store/tabulated.hpp"

using namespace gonio::store;

namespace fs = std::filesystem;
using namespace gonio;
using namespace gonio::bench;

namespace {

std::size_t write_half_zip(const IsotropicTable& t, const fs::path& path) {
  const int w = t.n_phi_d, h = t.n_theta_h * t.n_theta_d;
  std::vector<std::vector<half>> px(3, std::vector<half>(t.cells()));
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i)
      px[c][i] = half(static_cast<float>(cell_valid(t.values[c][i]) ? t.values[c][i] : -1.0));
  Imf::Header hd(w, h);
  hd.compression() = Imf::ZIP_COMPRESSION;
  const char* names[3] = {"R", "G", "B"};
  for (auto n : names) hd.channels().insert(n, Imf::Channel(Imf::HALF));
  Imf::OutputFile f(path.c_str(), hd);
  Imf::FrameBuffer fb;
  for (int c = 0; c < 3; ++c)
    fb.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(px[c].data()), sizeof(half),
                                   sizeof(half) * w));
  f.setFrameBuffer(fb);
  f.writePixels(h);
  return fs::file_size(path);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// CPU time of the calling thread: "on one core" even when other processes share the machine.

struct Result {
  bool ok = true;
};

void run_case(const char* name, const IsotropicTable& t, double precision, bool noisy,
              const fs::path& dir, Result& res) {
  const fs::path merl = dir / "t.binary", exr = dir / "t_half_zip.exr", store = dir / "t.exr";
  write_merl(merl, t);
  const double merl_size = static_cast<double>(fs::file_size(merl));
  const double half_size = static_cast<double>(write_half_zip(t, exr));
  StoreContents sc;
  sc.isotropic = t;
  EncodeOptions opts;
  opts.precision = precision;
  write_store(store, sc, opts);
  const double store_size = static_cast<double>(fs::file_size(store));

  PrecisionInfo info;
  const auto t_enc = std::chrono::steady_clock::now();
  const auto payload = encode_table(t, opts, &info);
  const double encode_s = seconds_since(t_enc);
  // Best of 5, and the first of them: its output lands in memory the process has not used yet,
  // whose page faults can cost as much as the decoding on a machine where faults are slow.
  double best = 1e9, best_wall = 1e9, first = 0;
  IsotropicTable back;
  for (int k = 0; k < 5; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_seconds();
    back = decode_isotropic_table(payload, "bench");
    const double cpu = thread_cpu_seconds() - c0;
    if (k == 0) first = cpu;
    best = std::min(best, cpu);
    best_wall = std::min(best_wall, seconds_since(t0));
  }
  // Where the bytes go: the same values without the sigma grid, at the same value step.
  double sigma_share = 0;
  if (noisy && info.contains("value_log_step")) {
    IsotropicTable plain = t;
    plain.sigma.clear();
    EncodeOptions po;
    po.precision = std::expm1(info["value_log_step"][0].get<double>() / 2) * (1 + 1e-9);
    sigma_share = 1.0 - static_cast<double>(encode_table(plain, po).size()) / payload.size();
  }
  const auto t1 = std::chrono::steady_clock::now();
  const StoreContents rd = read_store(store);
  const double read_s = seconds_since(t1);

  double max_rel = 0, max_step_over_sigma = 0;
  bool invalid_kept = true;
  std::size_t valid = 0;
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i], b = rd.isotropic->values[c][i];
      if (!cell_valid(a)) {
        invalid_kept = invalid_kept && !cell_valid(b);
        continue;
      }
      ++valid;
      max_rel = std::max(max_rel, std::abs(b - a) / a);
      if (noisy)
        max_step_over_sigma = std::max(max_step_over_sigma, std::abs(b - a) / t.sigma[c][i]);
    }
  const double bits = store_size * 8 / valid;
  const double r_half = half_size / store_size, r_merl = merl_size / store_size;
  std::printf("%-26s store %9.0f B (%.2f bit/valid value)  half-ZIP %9.0f B  MERL %9.0f B\n", name,
              store_size, bits, half_size, merl_size);
  std::printf("%-26s ratio vs half-ZIP %.2fx (target %.1fx)  vs MERL %.1fx (target %.0fx)\n", "",
              r_half, noisy ? 1.8 : 2.0, r_merl, noisy ? 19.0 : 45.0);
  if (noisy)
    std::printf("%-26s max |error|/sigma %.3f (bound 0.125), max relative error %.2e\n", "",
                max_step_over_sigma, max_rel);
  else
    std::printf("%-26s max relative error %.3e (declared %.1e)\n", "", max_rel, precision);
  if (sigma_share > 0)
    std::printf("%-26s sigma grid %.1f%% of the payload\n", "", 100 * sigma_share);
  std::printf(
      "%-26s decode payload best %.1f ms CPU, %.1f ms wall (target 50 ms; first of 5 %.1f ms CPU), "
      "read_store %.1f ms wall, invalid kept %s\n",
      "", best * 1e3, best_wall * 1e3, first * 1e3, read_s * 1e3, invalid_kept ? "yes" : "NO");
  std::printf("%-26s encode %.2f s wall (%zu B payload)\n", "", encode_s, payload.size());
  const bool pass = r_half >= (noisy ? 1.8 : 2.0) && r_merl >= (noisy ? 19.0 : 45.0) &&
                    invalid_kept && (noisy ? max_step_over_sigma <= 0.125 : max_rel <= precision) &&
                    best <= 0.050;
  std::printf("%-26s %s\n", "", pass ? "PASS" : "MISS");
  res.ok = res.ok && pass;
}

}  // namespace

int main(int argc, char** argv) {
  // Optional argument: run only the cases whose name contains it.
  const std::string only = argc > 1 ? argv[1] : "";
  const fs::path dir =
      fs::temp_directory_path() / ("gonio_bench_store_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  Result res;
  struct Case {
    const char* name;
    Material m;
  };
  const Case cases[] = {
      {"ggx a=0.15 gold-ish", ggx_material(0.15, {0.9, 0.7, 0.4}, {0.05, 0.03, 0.02})},
      {"phong ns=300 + fresnel", phong_material(300, {0.3, 0.3, 0.3}, {0.4, 0.2, 0.1})},
      {"two ggx lobes", two_lobes()},
  };
  unsigned seed = 1;
  for (const auto& c : cases) {
    const std::string smooth_name = std::string(c.name) + " smooth";
    const std::string noisy_name = std::string(c.name) + " 1% noise";
    if (smooth_name.find(only) != std::string::npos) {
      const IsotropicTable smooth = tabulate(c.m, 0, seed);
      run_case(smooth_name.c_str(), smooth, 2.5e-4, false, dir, res);
    }
    if (noisy_name.find(only) != std::string::npos) {
      const IsotropicTable noisy = tabulate(c.m, 0.01, seed);
      run_case(noisy_name.c_str(), noisy, 2.5e-4, true, dir, res);
    }
    ++seed;
  }
  fs::remove_all(dir);
  std::printf("overall: %s\n",
              res.ok ? "all size/precision/decode targets met" : "some targets missed");
  return 0;
}
