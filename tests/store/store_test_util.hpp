// Helpers shared by the store tests: temporary directories and small synthetic tables.
#pragma once

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "gonio/store/table.hpp"

namespace gonio::test {

inline std::filesystem::path temp_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() /
           ("gonio_store_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

inline std::vector<uint8_t> read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

inline void write_bytes(const std::filesystem::path& p, const std::vector<uint8_t>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// A smooth glossy isotropic table (Blinn-like lobe plus diffuse); below-horizon cells invalid.
inline store::IsotropicTable glossy_table(int nh, int nd, int np, double noise = 0,
                                          unsigned seed = 1) {
  store::IsotropicTable t = store::IsotropicTable::make(rgb_channels(), nh, nd, np);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  if (noise > 0) t.sigma.assign(3, std::vector<double>(t.cells(), 0.0));
  t.for_each_cell_above_horizon([&](int h, int d, int, std::size_t i, const Vec3&, const Vec3&) {
    const double ch = std::cos(t.theta_h_centre(h));
    const double f = std::pow(1 - std::cos(t.theta_d_centre(d)), 5);
    for (int c = 0; c < 3; ++c) {
      const double v = (0.1 + 0.1 * c) / kPi + (0.5 + f) * 20.0 * std::pow(ch, 80.0 + 20 * c);
      t.values[c][i] = noise > 0 ? v * (1 + noise * g(rng)) : v;
      if (noise > 0) t.sigma[c][i] = noise * v;
    }
  });
  return t;
}

}  // namespace gonio::test
