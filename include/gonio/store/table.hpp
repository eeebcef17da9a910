// Tabulated BRDFs: an isotropic table over the Rusinkiewicz angles (theta_h, theta_d, phi_d), the
// MERL layout being the 90 x 90 x 180 instance, and a 4D anisotropic table over
// (theta_i, phi_i, theta_o, phi_o). Values are f_r in 1/sr, planar per channel; a negative or NaN
// value marks an invalid (unmeasured or below-horizon) cell.
#pragma once

#include <cstddef>
#include <vector>

#include "gonio/core/geometry.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::store {

// How theta_h cells are spaced: MERL's square-root mapping (dense near the specular peak) or
// uniform in angle.
enum class ThetaHMapping { Merl = 0, Linear = 1 };

inline bool cell_valid(double v) {
  return v >= 0.0;
}  // false for NaN and negative

struct IsotropicTable {
  int n_theta_h = merl::kThetaH;
  int n_theta_d = merl::kThetaD;
  int n_phi_d = merl::kPhiD;  // phi_d covers [0, pi) (reciprocity folds the rest)
  ThetaHMapping theta_h_mapping = ThetaHMapping::Merl;
  std::vector<Channel> channels;
  std::vector<std::vector<double>> values;  // [channel][cell]
  std::vector<std::vector<double>> sigma;   // empty, or the same shape as values

  // A table of the given size with every cell invalid (-1).
  static IsotropicTable make(std::vector<Channel> channels, int n_theta_h = merl::kThetaH,
                             int n_theta_d = merl::kThetaD, int n_phi_d = merl::kPhiD,
                             ThetaHMapping mapping = ThetaHMapping::Merl);

  std::size_t cells() const { return static_cast<std::size_t>(n_theta_h) * n_theta_d * n_phi_d; }
  std::size_t index(int h, int d, int p) const {
    return static_cast<std::size_t>(p) +
           static_cast<std::size_t>(n_phi_d) * (d + static_cast<std::size_t>(n_theta_d) * h);
  }
  bool has_sigma() const { return !sigma.empty(); }
  bool is_merl_layout() const {
    return n_theta_h == merl::kThetaH && n_theta_d == merl::kThetaD && n_phi_d == merl::kPhiD &&
           theta_h_mapping == ThetaHMapping::Merl;
  }

  // Centre angles (radians) of cell indices along each axis.
  double theta_h_centre(int i) const;
  double theta_d_centre(int i) const;
  double phi_d_centre(int i) const;
  // Continuous cell coordinates (cell i spans [i, i + 1)); phi_d is folded into [0, pi).
  double theta_h_coord(double theta_h) const;
  double theta_d_coord(double theta_d) const;
  double phi_d_coord(double phi_d) const;
  // Index of the cell holding the angles (the nearest-cell lookup).
  std::size_t cell_of(double theta_h, double theta_d, double phi_d) const;
  // The directions of cell (h, d, p)'s centre (phi_h = 0); false when either is not above the
  // horizon (such cells stay invalid in a tabulation).
  bool cell_directions(int h, int d, int p, Vec3& wi, Vec3& wo) const;
  // Calls f(h, d, p, index, wi, wo) for every cell whose centre directions are above the horizon,
  // in the table's order.
  template <class F>
  void for_each_cell_above_horizon(F&& f) const {
    Vec3 wi, wo;
    for (int h = 0; h < n_theta_h; ++h)
      for (int d = 0; d < n_theta_d; ++d)
        for (int p = 0; p < n_phi_d; ++p)
          if (cell_directions(h, d, p, wi, wo)) f(h, d, p, index(h, d, p), wi, wo);
  }

  // Throws Error when the shape of values / sigma does not match the dimensions.
  void check_shape() const;
};

struct AnisotropicTable {
  int n_theta_i = 0, n_phi_i = 0, n_theta_o = 0, n_phi_o = 0;  // theta in [0, pi/2], phi [0, 2pi)
  std::vector<Channel> channels;
  std::vector<std::vector<double>> values;
  std::vector<std::vector<double>> sigma;

  static AnisotropicTable make(std::vector<Channel> channels, int n_theta_i, int n_phi_i,
                               int n_theta_o, int n_phi_o);
  std::size_t cells() const {
    return static_cast<std::size_t>(n_theta_i) * n_phi_i * n_theta_o * n_phi_o;
  }
  std::size_t index(int ti, int pi, int to, int po) const {
    return static_cast<std::size_t>(po) +
           static_cast<std::size_t>(n_phi_o) *
               (to + static_cast<std::size_t>(n_theta_o) *
                         (pi + static_cast<std::size_t>(n_phi_i) * ti));
  }
  bool has_sigma() const { return !sigma.empty(); }
  double theta_centre(int i, int n) const { return (i + 0.5) * (kPi / 2.0) / n; }
  double phi_centre(int i, int n) const { return (i + 0.5) * (2.0 * kPi) / n; }
  void check_shape() const;
};

// Samples at the centres of the valid cells whose directions are above the horizon.
SampleSet table_samples(const IsotropicTable& table);
SampleSet table_samples(const AnisotropicTable& table);

// Bins scattered samples into a MERL-layout table: each cell holds the mean of the samples that
// fall into it (reciprocity folds phi_d), cells without samples are invalid.
IsotropicTable bin_to_merl(const SampleSet& samples);

}  // namespace gonio::store
