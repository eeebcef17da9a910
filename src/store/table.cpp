// Isotropic and anisotropic BRDF tables: cell geometry, conversion to and from samples.
#include "gonio/store/table.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "gonio/core/error.hpp"

namespace gonio::store {

namespace {
void check_planar(const std::vector<std::vector<double>>& v, std::size_t channels,
                  std::size_t cells, const char* what) {
  if (v.size() != channels)
    throw Error(std::string("table ") + what + " has " + std::to_string(v.size()) +
                " channels, expected " + std::to_string(channels));
  for (const auto& c : v)
    if (c.size() != cells)
      throw Error(std::string("table ") + what + " channel has " + std::to_string(c.size()) +
                  " cells, expected " + std::to_string(cells));
}
}  // namespace

IsotropicTable IsotropicTable::make(std::vector<Channel> channels, int n_theta_h, int n_theta_d,
                                    int n_phi_d, ThetaHMapping mapping) {
  if (n_theta_h <= 0 || n_theta_d <= 0 || n_phi_d <= 0)
    throw Error("isotropic table dimensions must be positive");
  IsotropicTable t;
  t.n_theta_h = n_theta_h;
  t.n_theta_d = n_theta_d;
  t.n_phi_d = n_phi_d;
  t.theta_h_mapping = mapping;
  t.channels = std::move(channels);
  t.values.assign(t.channels.size(), std::vector<double>(t.cells(), -1.0));
  return t;
}

double IsotropicTable::theta_h_centre(int i) const {
  const double u = (i + 0.5) / n_theta_h;
  return theta_h_mapping == ThetaHMapping::Merl ? u * u * (kPi / 2.0) : u * (kPi / 2.0);
}
double IsotropicTable::theta_d_centre(int i) const {
  return (i + 0.5) * (kPi / 2.0) / n_theta_d;
}
double IsotropicTable::phi_d_centre(int i) const {
  return (i + 0.5) * kPi / n_phi_d;
}

bool IsotropicTable::cell_directions(int h, int d, int p, Vec3& wi, Vec3& wo) const {
  from_half_diff({theta_h_centre(h), 0.0, theta_d_centre(d), phi_d_centre(p)}, wi, wo);
  return wi.z() > 0.0 && wo.z() > 0.0;
}

double IsotropicTable::theta_h_coord(double theta_h) const {
  if (!(theta_h > 0.0)) return 0.0;
  const double u = theta_h / (kPi / 2.0);
  return (theta_h_mapping == ThetaHMapping::Merl ? std::sqrt(u) : u) * n_theta_h;
}
double IsotropicTable::theta_d_coord(double theta_d) const {
  if (!(theta_d > 0.0)) return 0.0;
  return theta_d / (kPi / 2.0) * n_theta_d;
}
double IsotropicTable::phi_d_coord(double phi_d) const {
  double p = std::fmod(phi_d, kPi);
  if (p < 0) p += kPi;
  if (!(p > 0.0)) return 0.0;
  return p / kPi * n_phi_d;
}

std::size_t IsotropicTable::cell_of(double theta_h, double theta_d, double phi_d) const {
  const int h = std::clamp(static_cast<int>(theta_h_coord(theta_h)), 0, n_theta_h - 1);
  const int d = std::clamp(static_cast<int>(theta_d_coord(theta_d)), 0, n_theta_d - 1);
  const int p = std::clamp(static_cast<int>(phi_d_coord(phi_d)), 0, n_phi_d - 1);
  return index(h, d, p);
}

void IsotropicTable::check_shape() const {
  check_planar(values, channels.size(), cells(), "values");
  if (!sigma.empty()) check_planar(sigma, channels.size(), cells(), "sigma");
}

AnisotropicTable AnisotropicTable::make(std::vector<Channel> channels, int n_theta_i, int n_phi_i,
                                        int n_theta_o, int n_phi_o) {
  if (n_theta_i <= 0 || n_phi_i <= 0 || n_theta_o <= 0 || n_phi_o <= 0)
    throw Error("anisotropic table dimensions must be positive");
  AnisotropicTable t;
  t.n_theta_i = n_theta_i;
  t.n_phi_i = n_phi_i;
  t.n_theta_o = n_theta_o;
  t.n_phi_o = n_phi_o;
  t.channels = std::move(channels);
  t.values.assign(t.channels.size(), std::vector<double>(t.cells(), -1.0));
  return t;
}

void AnisotropicTable::check_shape() const {
  check_planar(values, channels.size(), cells(), "values");
  if (!sigma.empty()) check_planar(sigma, channels.size(), cells(), "sigma");
}

namespace {

// Cell i's values (and sigma) into v and sg; false when any channel is invalid there.
template <class Table>
bool cell_samples(const Table& t, std::size_t i, std::vector<double>& v, std::vector<double>& sg) {
  for (std::size_t c = 0; c < t.channels.size(); ++c) {
    if (!cell_valid(t.values[c][i])) return false;
    v[c] = t.values[c][i];
    if (t.has_sigma()) sg[c] = t.sigma[c][i];
  }
  return true;
}

}  // namespace

SampleSet table_samples(const IsotropicTable& t) {
  t.check_shape();
  const std::size_t nc = t.channels.size();
  SampleSet s(t.channels, t.has_sigma());
  s.reserve(t.cells());  // at most one sample a cell: the columns never grow by copying
  std::vector<double> v(nc), sg(t.has_sigma() ? nc : 0);
  t.for_each_cell_above_horizon([&](int, int, int, std::size_t i, const Vec3& wi, const Vec3& wo) {
    if (cell_samples(t, i, v, sg)) s.push_back(DirectionPair::from_vectors(wi, wo), v, sg);
  });
  return s;
}

SampleSet table_samples(const AnisotropicTable& t) {
  t.check_shape();
  const std::size_t nc = t.channels.size();
  SampleSet s(t.channels, t.has_sigma());
  s.reserve(t.cells());
  std::vector<double> v(nc), sg(t.has_sigma() ? nc : 0);
  for (int a = 0; a < t.n_theta_i; ++a)
    for (int b = 0; b < t.n_phi_i; ++b)
      for (int c2 = 0; c2 < t.n_theta_o; ++c2)
        for (int d = 0; d < t.n_phi_o; ++d) {
          if (!cell_samples(t, t.index(a, b, c2, d), v, sg)) continue;
          s.push_back({t.theta_centre(a, t.n_theta_i), t.phi_centre(b, t.n_phi_i),
                       t.theta_centre(c2, t.n_theta_o), t.phi_centre(d, t.n_phi_o)},
                      v, sg);
        }
  return s;
}

IsotropicTable bin_to_merl(const SampleSet& samples) {
  const std::size_t nc = samples.channel_count();
  IsotropicTable t = IsotropicTable::make(samples.channels());
  std::vector<std::vector<double>> sum(nc, std::vector<double>(t.cells(), 0.0));
  std::vector<uint32_t> count(t.cells(), 0);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const DirectionPair d = samples.direction(i);
    const HalfDiff hd = to_half_diff(d.wi(), d.wo());
    const std::size_t cell = t.cell_of(hd.theta_h, hd.theta_d, hd.phi_d);
    for (std::size_t c = 0; c < nc; ++c) sum[c][cell] += samples.value(c)[i];
    count[cell]++;
  }
  for (std::size_t cell = 0; cell < t.cells(); ++cell) {
    if (!count[cell]) continue;
    for (std::size_t c = 0; c < nc; ++c)
      t.values[c][cell] = std::max(0.0, sum[c][cell] / count[cell]);
  }
  return t;
}

}  // namespace gonio::store
