// A measured (tabulated) material as a Brdf: trilinear interpolation in the table's own
// (theta_h, theta_d, phi_d) cell coordinates for isotropic tables (phi_d folded by reciprocity,
// periodic in phi_d), quadrilinear in (theta_i, phi_i, theta_o, phi_o) for anisotropic ones.
// Invalid cells are filled from their nearest valid neighbours along phi so lookups near the
// horizon stay continuous.
//
// Lookup table kept in memory (differs from the stored table): single-precision floats, the
// channels of one cell interleaved and padded to a multiple of 4 floats (one aligned 16-byte
// vector per cell for up to 4 channels, so an RGB cell never straddles a cache line and the eight
// cells of a trilinear lookup lie in 4 to 8 cache lines, 5 on average), cells in the stored order
// (phi_d fastest, then theta_d, then theta_h; for anisotropic tables phi_o fastest). The block is
// 64-byte aligned and, when large, 2 MB aligned and advised for transparent huge pages (random
// lookups over a MERL table otherwise miss the TLB on nearly every cell). A MERL-resolution RGB
// table takes 23.3 MB (the double-precision IsotropicTable it is built from takes 140 MB). Storing
// each cell together with its theta_d neighbour would cut the cache lines per lookup from 5 to 3 on
// average but double the table; measured on random directions it made the batch lookups about 20%
// faster and the per-pair ones (eval, lookup, nearest) about 40% slower, the 23 MB table staying
// largely cache-resident and the 47 MB one not, so the plain layout is kept.
//
// Accuracy of the lookups from directions (eval, eval_many): the Rusinkiewicz angles come from
// polynomial acos / atan (fast_acos, fast_atan2 below, within 3e-8 rad of std::acos /
// std::atan2) applied to dot products, without trigonometric calls; in cell units that is below
// 2e-6 of a cell on the theta_d and phi_d axes of a MERL table and below 1e-6 on the square-root
// theta_h axis (outside the first half cell, where the lookup is clamped to that cell anyway).
// The interpolation weights and the blend are single precision (relative error of the result
// below 1e-6); eval and eval_many give the same values.
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/memory.hpp"
#include "gonio/store/table.hpp"

namespace gonio::store {

class TabulatedBrdf final : public Brdf {
 public:
  explicit TabulatedBrdf(const IsotropicTable& table);
  explicit TabulatedBrdf(const AnisotropicTable& table);

  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override;
  std::string name() const override { return "tabulated"; }

  // Batch evaluation: fr[k * channels + c] = f_r of channel c for the pair (wi[k], wo[k]), the same
  // values eval gives (to float rounding). wi and wo have the same length and fr at least
  // wi.size() * channels().size() entries, otherwise Error. For isotropic tables the index and
  // weight computation runs over blocks of pairs and the cells of the next block are prefetched
  // while the current one is blended, so this is several times faster than eval per pair on
  // random directions.
  void eval_many(std::span<const Vec3> wi, std::span<const Vec3> wo, std::span<double> fr) const;

  bool isotropic() const { return iso_; }
  // Isotropic tables: interpolated f_r at Rusinkiewicz angles (radians, phi_d any real; it is
  // folded into [0, pi) by reciprocity).
  void lookup(double theta_h, double theta_d, double phi_d, std::span<double> fr) const;
  // Batch form of lookup: fr[k * channels + c]; the angle spans have the same length and fr at
  // least that times channels().size() entries, otherwise Error.
  void lookup_many(std::span<const double> theta_h, std::span<const double> theta_d,
                   std::span<const double> phi_d, std::span<double> fr) const;
  // Isotropic tables: the value of the cell holding the angles (no interpolation).
  void nearest(double theta_h, double theta_d, double phi_d, std::span<double> fr) const;

  // Size of the lookup table kept in memory, bytes.
  std::size_t lookup_table_bytes() const { return cells_.size() * sizeof(float); }

 private:
  template <class Coords>
  void lookup_batch(std::size_t n, const Coords& coords, std::span<double> fr) const;
  std::vector<Channel> channels_;
  bool iso_ = true;
  ThetaHMapping mapping_ = ThetaHMapping::Merl;
  int n_[4] = {0, 0, 0, 0};
  std::size_t stride_ = 4;       // floats per cell (channels rounded up to a multiple of 4)
  HugePageVector<float> cells_;  // interleaved, invalid cells filled
};

// Fast Rusinkiewicz angles for unit wi, wo in the upper hemisphere (phi_d in (-pi, pi]);
// accurate to about 1e-7 rad.
HalfDiff fast_half_diff(const Vec3& wi, const Vec3& wo);

// The polynomial angle functions behind the lookups (Abramowitz & Stegun 4.4.46 and 4.4.49,
// branch-free): |fast_acos(x) - std::acos(x)| <= 3e-8 rad for x in [-1, 1] (inputs outside are
// clamped), |fast_atan2(y, x) - std::atan2(y, x)| <= 3e-8 rad (0 for x = y = 0).
double fast_acos(double x);
double fast_atan2(double y, double x);

// The cell coordinates an isotropic lookup from directions uses, for unit wi, wo above the
// horizon: theta_h, theta_d and phi_d folded into [0, pi] (phi_d and phi_d + pi are the same by
// reciprocity; pi itself is the same cell coordinate as 0), in radians.
struct FoldedAngles {
  double theta_h = 0, theta_d = 0, phi_d = 0;
};
FoldedAngles fast_folded_angles(const Vec3& wi, const Vec3& wo);

}  // namespace gonio::store
