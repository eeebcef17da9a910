// A test-only reader of RGL .bsdf files, written from the paper (Dupuy & Jakob 2018) and the
// format description independently of gonio's own reader (src/store/rgl.cpp), in double
// precision: its own container parsing, its own inversion of the VNDF warp and its own
// interpolation. It reads isotropic files with one phi_i entry (what gonio writes) and holds them
// to what the renderers compute: for a pair (wi, wo) with half vector m,
//   u_m = (sqrt(2 theta_m / pi), (phi_m - phi_i + pi) / (2 pi) wrapped to [0, 1)),
//   s = the VNDF's marginal/conditional inversion of u_m (the piecewise-bilinear density of each
//       theta_i slice normalised, then interpolated linearly between the two slices around
//       theta_i),
//   f = values(s, theta_i) * ndf(u_m) / (4 sigma(u_wi)), bilinear in s and linear in theta_i.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio::test {

class ReferenceRglReader final : public Brdf {
 public:
  explicit ReferenceRglReader(std::span<const uint8_t> file) {
    if (file.size() < 18 || std::memcmp(file.data(), "tensor_file", 12) != 0)
      throw std::runtime_error("not a tensor file");
    const auto u = [&](std::size_t at, int n) {
      if (at + n > file.size()) throw std::runtime_error("truncated");
      uint64_t v = 0;
      for (int i = n - 1; i >= 0; --i) v = v << 8 | file[at + i];
      return v;
    };
    std::size_t at = 14;
    const uint64_t fields = u(at, 4);
    at += 4;
    for (uint64_t f = 0; f < fields; ++f) {
      const std::size_t len = u(at, 2);
      std::string name(reinterpret_cast<const char*>(file.data() + at + 2), len);
      at += 2 + len;
      const std::size_t ndim = u(at, 2);
      const int dtype = static_cast<int>(u(at + 2, 1));
      const uint64_t offset = u(at + 3, 8);
      at += 11;
      Field field;
      std::size_t count = 1;
      for (std::size_t d = 0; d < ndim; ++d) {
        field.shape.push_back(u(at, 8));
        count *= field.shape.back();
        at += 8;
      }
      if (dtype == 10) {
        for (std::size_t i = 0; i < count; ++i) {
          uint32_t bits = static_cast<uint32_t>(u(offset + 4 * i, 4));
          float v;
          std::memcpy(&v, &bits, 4);
          field.values.push_back(v);
        }
      }
      fields_[name] = std::move(field);
    }
    theta_i_ = fields_.at("theta_i").values;
    const Field& vndf = fields_.at("vndf");
    if (fields_.at("phi_i").values.size() != 1)
      throw std::runtime_error("the reference reader takes one phi_i entry");
    vndf_h_ = vndf.shape[2];
    vndf_w_ = vndf.shape[3];
    // Each slice of the VNDF normalised to unit integral over [0, 1]^2 (bilinear patches).
    for (std::size_t k = 0; k < theta_i_.size(); ++k) {
      std::vector<double> slice(vndf.values.begin() + k * vndf_h_ * vndf_w_,
                                vndf.values.begin() + (k + 1) * vndf_h_ * vndf_w_);
      double integral = 0;
      for (std::size_t y = 0; y + 1 < vndf_h_; ++y)
        for (std::size_t x = 0; x + 1 < vndf_w_; ++x)
          integral += 0.25 *
                      (slice[y * vndf_w_ + x] + slice[y * vndf_w_ + x + 1] +
                       slice[(y + 1) * vndf_w_ + x] + slice[(y + 1) * vndf_w_ + x + 1]) /
                      static_cast<double>((vndf_w_ - 1) * (vndf_h_ - 1));
      for (double& v : slice) v /= integral;
      vndf_slices_.push_back(std::move(slice));
    }
    const Field& rgb = fields_.count("rgb") ? fields_.at("rgb") : fields_.at("spectra");
    channels_count_ = rgb.shape[2];
    n_ = rgb.shape[3];
    for (std::size_t c = 0; c < channels_count_; ++c) {
      Channel channel;
      channel.name = std::to_string(c);
      channel.name.insert(channel.name.begin(), 'C');
      channels_.push_back(std::move(channel));
    }
  }

  const std::vector<Channel>& channels() const override { return channels_; }
  std::string name() const override { return "reference rgl reader"; }

  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    std::fill(fr.begin(), fr.end(), 0.0);
    if (!(wi.z() > 0) || !(wo.z() > 0)) return;
    const Vec3 m = (wi + wo).normalized();
    const double theta_i = std::acos(std::clamp(wi.z(), -1.0, 1.0));
    const double phi_i = std::atan2(wi.y(), wi.x());
    const double theta_m = std::acos(std::clamp(m.z(), -1.0, 1.0));
    const double phi_m = std::atan2(m.y(), m.x());
    const double ux = std::sqrt(2 * theta_m / kPi);
    double uy = (phi_m - phi_i + kPi) / (2 * kPi);
    uy -= std::floor(uy);
    // The two theta_i slices around theta_i and the weight of the upper one.
    std::size_t k = 0;
    double w = 0;
    if (theta_i_.size() > 1) {
      while (k + 2 < theta_i_.size() && theta_i_[k + 1] <= theta_i) ++k;
      w = std::clamp((theta_i - theta_i_[k]) / (theta_i_[k + 1] - theta_i_[k]), 0.0, 1.0);
    }
    const std::size_t k1 = std::min(k + 1, theta_i_.size() - 1);
    std::vector<double> density(vndf_slices_[k].size());
    for (std::size_t i = 0; i < density.size(); ++i)
      density[i] = (1 - w) * vndf_slices_[k][i] + w * vndf_slices_[k1][i];
    const auto [sx, sy] = invert(density, vndf_w_, vndf_h_, ux, uy);
    const Field& ndf = fields_.at("ndf");
    const Field& sigma = fields_.at("sigma");
    const double u_theta_i = std::sqrt(2 * theta_i / kPi);
    const double u_phi_i = (phi_i + kPi) / (2 * kPi);
    const double scale =
        bilinear(ndf.values.data(), ndf.shape[1], ndf.shape[0], ux, uy) /
        (4 * bilinear(sigma.values.data(), sigma.shape[1], sigma.shape[0], u_theta_i, u_phi_i));
    const Field& values = fields_.count("rgb") ? fields_.at("rgb") : fields_.at("spectra");
    for (std::size_t c = 0; c < channels_count_ && c < fr.size(); ++c) {
      const double v0 =
          bilinear(values.values.data() + (k * channels_count_ + c) * n_ * n_, n_, n_, sx, sy);
      const double v1 =
          bilinear(values.values.data() + (k1 * channels_count_ + c) * n_ * n_, n_, n_, sx, sy);
      fr[c] = ((1 - w) * v0 + w * v1) * scale;
    }
  }

 private:
  struct Field {
    std::vector<uint64_t> shape;
    std::vector<double> values;
  };

  // Bilinear interpolation of a w x h node grid over [0, 1]^2 (rows y, columns x), clamped.
  static double bilinear(const double* g, std::size_t w, std::size_t h, double x, double y) {
    const double px = std::clamp(x, 0.0, 1.0) * (w - 1), py = std::clamp(y, 0.0, 1.0) * (h - 1);
    const std::size_t ix = std::min<std::size_t>(static_cast<std::size_t>(px), w - 2);
    const std::size_t iy = std::min<std::size_t>(static_cast<std::size_t>(py), h - 2);
    const double fx = px - ix, fy = py - iy;
    return (1 - fy) * ((1 - fx) * g[iy * w + ix] + fx * g[iy * w + ix + 1]) +
           fy * ((1 - fx) * g[(iy + 1) * w + ix] + fx * g[(iy + 1) * w + ix + 1]);
  }

  // The point of the unit square whose marginal (over rows, y) and conditional (over columns at
  // that y, x) cumulative distributions of the piecewise-bilinear density are (x, y): the
  // inverse of the sampling warp.
  static std::pair<double, double> invert(const std::vector<double>& g, std::size_t w,
                                          std::size_t h, double x, double y) {
    const double dx = 1.0 / (w - 1), dy = 1.0 / (h - 1);
    const double px = std::clamp(x, 0.0, 1.0) * (w - 1), py = std::clamp(y, 0.0, 1.0) * (h - 1);
    const std::size_t ix = std::min<std::size_t>(static_cast<std::size_t>(px), w - 2);
    const std::size_t iy = std::min<std::size_t>(static_cast<std::size_t>(py), h - 2);
    const double fx = px - ix, fy = py - iy;
    // Row integrals R(j) = integral over x of g(x, row j), and the partial ones up to x.
    const auto row_integral = [&](std::size_t j, std::size_t upto, double frac) {
      double s = 0;
      for (std::size_t i = 0; i < upto; ++i) s += 0.5 * (g[j * w + i] + g[j * w + i + 1]) * dx;
      if (upto + 1 < w) {
        const double a = g[j * w + upto], b = g[j * w + upto + 1];
        s += (a * frac + 0.5 * frac * frac * (b - a)) * dx;
      }
      return s;
    };
    const double r0 = row_integral(iy, w - 1, 0), r1 = row_integral(iy + 1, w - 1, 0);
    const double c0 = row_integral(iy, ix, fx), c1 = row_integral(iy + 1, ix, fx);
    const double row_total = (1 - fy) * r0 + fy * r1;
    const double sx = row_total > 0 ? ((1 - fy) * c0 + fy * c1) / row_total : x;
    double marginal = 0;
    for (std::size_t j = 0; j < iy; ++j)
      marginal += 0.5 * (row_integral(j, w - 1, 0) + row_integral(j + 1, w - 1, 0)) * dy;
    marginal += (r0 * fy + 0.5 * fy * fy * (r1 - r0)) * dy;
    return {sx, marginal};
  }

  std::map<std::string, Field> fields_;
  std::vector<double> theta_i_;
  std::vector<std::vector<double>> vndf_slices_;
  std::size_t vndf_w_ = 0, vndf_h_ = 0, n_ = 0, channels_count_ = 0;
  std::vector<Channel> channels_;
};

}  // namespace gonio::test
