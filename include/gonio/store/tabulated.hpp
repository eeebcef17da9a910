// A measured (tabulated) material as a Brdf: trilinear interpolation in the table's own
// (theta_h, theta_d, phi_d) cell coordinates for isotropic tables (phi_d folded by reciprocity,
// periodic in phi_d), quadrilinear in (theta_i, phi_i, theta_o, phi_o) for anisotropic ones.
// Invalid cells are filled from their nearest valid neighbours along phi so lookups near the
// horizon stay continuous.
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/store/table.hpp"

namespace gonio {

class TabulatedBrdf final : public Brdf {
 public:
  explicit TabulatedBrdf(const IsotropicTable& table);
  explicit TabulatedBrdf(const AnisotropicTable& table);

  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override;
  std::string name() const override { return "tabulated"; }

  bool isotropic() const { return iso_; }
  // Isotropic tables: interpolated f_r at Rusinkiewicz angles (radians).
  void lookup(double theta_h, double theta_d, double phi_d, std::span<double> fr) const;
  // Isotropic tables: the value of the cell holding the angles (no interpolation).
  void nearest(double theta_h, double theta_d, double phi_d, std::span<double> fr) const;

 private:
  void lookup_coords(double uh, double ud, double up, std::span<double> fr) const;
  std::vector<Channel> channels_;
  bool iso_ = true;
  ThetaHMapping mapping_ = ThetaHMapping::Merl;
  int n_[4] = {0, 0, 0, 0};
  std::size_t stride_ = 4;    // floats per cell
  std::vector<float> cells_;  // interleaved channels, invalid cells filled
};

// Fast Rusinkiewicz angles for unit wi, wo in the upper hemisphere (phi_d in (-pi, pi]);
// accurate to about 1e-7 rad.
HalfDiff fast_half_diff(const Vec3& wi, const Vec3& wo);

}  // namespace gonio
