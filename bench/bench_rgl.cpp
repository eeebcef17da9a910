// RGL .bsdf export benchmark: for each of the 40 realistic materials (neural fits of MERL
// measurements, data_realistic/nbrdf/), the material tabulated as a MERL table (what
// `gonio export TABLE.binary --to rgl` starts from), exported with the default options, then
// measured: the file's size, the export time, its fidelity E against the table through the
// test-only independent reader (other pairs than the exporter's own estimate), and the round trip
// (gonio's reader tabulating the file back into a MERL table), and what the exporter chose: N,
// the incident elevations, the NDF's source (lobe theta_d), the warp (the paper's VNDF per
// elevation, or one shared) and whether the values were fitted to the measure. Targets:
// E <= 0.02 at <= 8 MB, except the mirror-like metals (chrome, ss440, tungsten-carbide: aim below
// 0.05).
// bench_rgl [MATERIAL...] (default: all 40).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "../tests/support/nbrdf.hpp"
#include "../tests/store/rgl_reference_reader.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/rgl.hpp"
#include "gonio/store/tabulated.hpp"

using namespace gonio::store;

namespace fs = std::filesystem;
using namespace gonio;

namespace {

bool mirror_like(const std::string& name) {
  return name == "chrome" || name == "ss440" || name == "tungsten-carbide";
}

IsotropicTable tabulate(const test::NeuralBrdf& n) {
  IsotropicTable t = IsotropicTable::make(rgb_channels());
  parallel_for(static_cast<std::size_t>(t.n_theta_h), resolve_threads(0), [&](std::size_t h) {
    std::vector<double> fr(3);
    for (int d = 0; d < t.n_theta_d; ++d)
      for (int p = 0; p < t.n_phi_d; ++p) {
        Vec3 wi, wo;
        if (!t.cell_directions(static_cast<int>(h), d, p, wi, wo)) continue;
        n.eval_angles(t.theta_h_centre(static_cast<int>(h)), t.theta_d_centre(d), t.phi_d_centre(p),
                      fr);
        for (int c = 0; c < 3; ++c) t.values[c][t.index(static_cast<int>(h), d, p)] = fr[c];
      }
  });
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path dir = fs::path(GONIO_SOURCE_DIR) / "data_realistic" / "nbrdf";
  std::vector<std::string> names;
  for (int k = 1; k < argc; ++k) names.emplace_back(argv[k]);
  if (names.empty()) {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".json") names.push_back(e.path().stem().string());
    std::sort(names.begin(), names.end());
  }
  const fs::path out_dir = fs::temp_directory_path() / "gonio_bench_rgl";
  fs::create_directories(out_dir);
  std::printf("%-26s %5s %4s %5s %6s %4s %8s %8s %8s %8s %7s  %s\n", "material", "N", "nti", "lobe",
              "warp", "fit", "MB", "E est", "E indep", "E trip", "time s", "target");
  int failures = 0;
  double worst = 0, fastest = 1e30, slowest = 0;
  for (const std::string& name : names) {
    const test::NeuralBrdf network(dir / (name + ".json"));
    Dataset data;
    data.isotropic = tabulate(network);
    const TabulatedBrdf table(*data.isotropic);
    const fs::path file = out_dir / (name + "_rgb.bsdf");
    const store::RglExportReport rep = store::export_rgl(data, file, store::RglExportOptions{});
    const std::vector<uint8_t> bytes = [&] {
      std::ifstream in(file, std::ios::binary);
      return std::vector<uint8_t>{std::istreambuf_iterator<char>(in), {}};
    }();
    const test::ReferenceRglReader reader(bytes);
    const double e_indep = store::fidelity_error(reader, table, 100000, 80.0, 4242);
    const Dataset back = read_dataset(file);
    const TabulatedBrdf round_trip(*back.isotropic);
    const double e_trip = store::fidelity_error(round_trip, table, 100000, 80.0, 4242);
    const double target = mirror_like(name) ? 0.05 : 0.02;
    const bool ok = e_indep <= target && rep.bytes <= 8'000'000;
    failures += !ok;
    if (!mirror_like(name)) worst = std::max(worst, e_indep);
    fastest = std::min(fastest, rep.seconds);
    slowest = std::max(slowest, rep.seconds);
    std::printf("%-26s %5d %4zu %5.0f %6s %4s %8.2f %8.4f %8.4f %8.4f %7.2f  %s\n", name.c_str(),
                rep.resolution, rep.theta_i_deg.size(), rep.ndf_lobe_theta_d_deg,
                rep.data_warp     ? "data"
                : rep.shared_warp ? "shared"
                                  : "paper",
                rep.fitted ? "yes" : "no", static_cast<double>(rep.bytes) / 1e6, rep.error, e_indep,
                e_trip, rep.seconds, ok ? "ok" : (target < 0.03 ? "ABOVE 0.02" : "ABOVE 0.05"));
    std::fflush(stdout);
    fs::remove(file);
  }
  std::printf(
      "worst E (independent reader) of the non-mirror materials: %.4f; %d of %zu above "
      "their target; export %.2f - %.2f s\n",
      worst, failures, names.size(), fastest, slowest);
  return 0;
}
