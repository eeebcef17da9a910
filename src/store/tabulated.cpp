// Interpolated lookups in tabulated BRDFs.
#include "gonio/store/tabulated.hpp"

#include <algorithm>
#include <cmath>

#include "gonio/core/error.hpp"

namespace gonio {

namespace {

// acos on [0, 1] (Abramowitz & Stegun 4.4.46, |error| <= 2e-8), extended by symmetry.
inline double fast_acos(double x) {
  x = std::clamp(x, -1.0, 1.0);
  const double a = std::abs(x);
  const double p =
      1.5707963050 +
      a * (-0.2145988016 +
           a * (0.0889789874 +
                a * (-0.0501743046 +
                     a * (0.0308918810 +
                          a * (-0.0170881256 + a * (0.0066700901 + a * -0.0012624911))))));
  const double r = std::sqrt(1.0 - a) * p;
  return x >= 0 ? r : kPi - r;
}

// atan on [0, 1] (Abramowitz & Stegun 4.4.49, |error| <= 2e-8).
inline double atan_unit(double t) {
  const double t2 = t * t;
  return t *
         (1.0 + t2 * (-0.3333314528 +
                      t2 * (0.1999355085 +
                            t2 * (-0.1420889944 +
                                  t2 * (0.1065626393 +
                                        t2 * (-0.0752896400 +
                                              t2 * (0.0429096138 +
                                                    t2 * (-0.0161657367 + t2 * 0.0028662257))))))));
}

inline double fast_atan2(double y, double x) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double mx = std::max(ax, ay);
  if (mx == 0.0) return 0.0;
  double a = atan_unit(std::min(ax, ay) / mx);
  if (ay > ax) a = kPi / 2 - a;
  if (x < 0) a = kPi - a;
  return y < 0 ? -a : a;
}

// Fills invalid entries of a circular row (stride `step` in `v`, validity in `ok`) from the
// nearest valid entry; returns false when the row has none.
bool fill_row(float* v, std::size_t step, const std::vector<char>& ok, int n) {
  int first = -1;
  for (int i = 0; i < n; ++i)
    if (ok[i]) {
      first = i;
      break;
    }
  if (first < 0) return false;
  std::vector<int> fdist(n, n), bdist(n, n);
  std::vector<float> fval(n, 0.f), bval(n, 0.f);
  int last = first;
  for (int k = 0; k < n; ++k) {
    const int i = (first + k) % n;
    if (ok[i]) last = i;
    fdist[i] = (i - last + n) % n;
    fval[i] = v[static_cast<std::size_t>(last) * step];
  }
  last = first;
  for (int k = 0; k < n; ++k) {
    const int i = ((first - k) % n + n) % n;
    if (ok[i]) last = i;
    bdist[i] = (last - i + n) % n;
    bval[i] = v[static_cast<std::size_t>(last) * step];
  }
  for (int i = 0; i < n; ++i)
    if (!ok[i]) v[static_cast<std::size_t>(i) * step] = fdist[i] <= bdist[i] ? fval[i] : bval[i];
  return true;
}

// Interleaves planar channels into `cells` with `stride` floats per cell and fills invalid cells
// row by row (rows of length n_last, the periodic axis); empty rows copy the previous row.
void build_cells(const std::vector<std::vector<double>>& values, std::size_t cells, int n_last,
                 std::size_t stride, std::vector<float>& out) {
  out.assign(cells * stride, 0.f);
  const std::size_t rows = cells / n_last;
  std::vector<char> ok(n_last);
  for (std::size_t c = 0; c < values.size(); ++c) {
    for (std::size_t r = 0; r < rows; ++r) {
      float* row = out.data() + r * n_last * stride + c;
      for (int i = 0; i < n_last; ++i) {
        const double v = values[c][r * n_last + i];
        ok[i] = cell_valid(v);
        row[static_cast<std::size_t>(i) * stride] = ok[i] ? static_cast<float>(v) : 0.f;
      }
      if (!fill_row(row, stride, ok, n_last) && r > 0)
        for (int i = 0; i < n_last; ++i)
          row[static_cast<std::size_t>(i) * stride] =
              row[static_cast<std::size_t>(i) * stride - n_last * stride];
    }
  }
}

inline void axis_clamped(double x, int n, int& i0, int& i1, double& t) {
  x -= 0.5;
  if (x <= 0) {
    i0 = i1 = 0;
    t = 0;
    return;
  }
  if (x >= n - 1) {
    i0 = i1 = n - 1;
    t = 0;
    return;
  }
  i0 = static_cast<int>(x);
  i1 = i0 + 1;
  t = x - i0;
}

inline void axis_periodic(double x, int n, int& i0, int& i1, double& t) {
  x -= 0.5;
  const double f = std::floor(x);
  t = x - f;
  int i = static_cast<int>(f) % n;
  if (i < 0) i += n;
  i0 = i;
  i1 = i + 1 == n ? 0 : i + 1;
}

}  // namespace

namespace {
// theta_h, theta_d and phi_d of unit wi, wo (the isotropic lookup needs no phi_h).
inline void fast_rusinkiewicz(const Vec3& wi, const Vec3& wo, double& theta_h, double& theta_d,
                              double& phi_d) {
  const Vec3 h = (wi + wo).normalized();
  const double st = std::sqrt(h.x() * h.x() + h.y() * h.y());
  theta_h = fast_acos(h.z());
  double x1 = wi.x(), y1 = wi.y();
  if (st > 1e-12) {
    const double inv = 1.0 / st, cp = h.x() * inv, sp = h.y() * inv;
    x1 = cp * wi.x() + sp * wi.y();
    y1 = -sp * wi.x() + cp * wi.y();
  }
  const double dx = h.z() * x1 - st * wi.z();
  const double dz = st * x1 + h.z() * wi.z();
  theta_d = fast_acos(dz);
  phi_d = fast_atan2(y1, dx);
}
}  // namespace

HalfDiff fast_half_diff(const Vec3& wi, const Vec3& wo) {
  const Vec3 h = (wi + wo).normalized();
  HalfDiff hd;
  const double st = std::sqrt(h.x() * h.x() + h.y() * h.y());
  hd.theta_h = fast_acos(h.z());
  double cp = 1.0, sp = 0.0;
  if (st > 1e-12) {
    cp = h.x() / st;
    sp = h.y() / st;
  }
  hd.phi_h = fast_atan2(sp, cp);
  const double x1 = cp * wi.x() + sp * wi.y();
  const double y1 = -sp * wi.x() + cp * wi.y();
  const double dx = h.z() * x1 - st * wi.z();
  const double dz = st * x1 + h.z() * wi.z();
  hd.theta_d = fast_acos(dz);
  hd.phi_d = fast_atan2(y1, dx);
  return hd;
}

TabulatedBrdf::TabulatedBrdf(const IsotropicTable& t) {
  t.check_shape();
  if (t.channels.empty()) throw Error("a tabulated material needs at least one channel");
  channels_ = t.channels;
  iso_ = true;
  mapping_ = t.theta_h_mapping;
  n_[0] = t.n_theta_h;
  n_[1] = t.n_theta_d;
  n_[2] = t.n_phi_d;
  stride_ = (channels_.size() + 3) / 4 * 4;
  build_cells(t.values, t.cells(), t.n_phi_d, stride_, cells_);
}

TabulatedBrdf::TabulatedBrdf(const AnisotropicTable& t) {
  t.check_shape();
  if (t.channels.empty()) throw Error("a tabulated material needs at least one channel");
  channels_ = t.channels;
  iso_ = false;
  n_[0] = t.n_theta_i;
  n_[1] = t.n_phi_i;
  n_[2] = t.n_theta_o;
  n_[3] = t.n_phi_o;
  stride_ = (channels_.size() + 3) / 4 * 4;
  build_cells(t.values, t.cells(), t.n_phi_o, stride_, cells_);
}

void TabulatedBrdf::lookup_coords(double uh, double ud, double up, std::span<double> fr) const {
  int h0, h1, d0, d1, p0, p1;
  double th, td, tp;
  axis_clamped(uh, n_[0], h0, h1, th);
  axis_clamped(ud, n_[1], d0, d1, td);
  axis_periodic(up, n_[2], p0, p1, tp);
  const std::size_t nd = n_[1], np = n_[2];
  const float* c00 = cells_.data() + ((h0 * nd + d0) * np) * stride_;
  const float* c01 = cells_.data() + ((h0 * nd + d1) * np) * stride_;
  const float* c10 = cells_.data() + ((h1 * nd + d0) * np) * stride_;
  const float* c11 = cells_.data() + ((h1 * nd + d1) * np) * stride_;
  const std::size_t o0 = p0 * stride_, o1 = p1 * stride_;
  const double w000 = (1 - th) * (1 - td) * (1 - tp), w001 = (1 - th) * (1 - td) * tp;
  const double w010 = (1 - th) * td * (1 - tp), w011 = (1 - th) * td * tp;
  const double w100 = th * (1 - td) * (1 - tp), w101 = th * (1 - td) * tp;
  const double w110 = th * td * (1 - tp), w111 = th * td * tp;
  const std::size_t nc = std::min(fr.size(), channels_.size());
  for (std::size_t c = 0; c < nc; ++c)
    fr[c] = w000 * c00[o0 + c] + w001 * c00[o1 + c] + w010 * c01[o0 + c] + w011 * c01[o1 + c] +
            w100 * c10[o0 + c] + w101 * c10[o1 + c] + w110 * c11[o0 + c] + w111 * c11[o1 + c];
}

namespace {
double theta_h_coordinate(double theta_h, ThetaHMapping m, int n) {
  if (!(theta_h > 0.0)) return 0.0;
  const double u = theta_h / (kPi / 2.0);
  return (m == ThetaHMapping::Merl ? std::sqrt(u) : u) * n;
}
double fold_phi_d(double phi_d) {
  if (phi_d < 0) phi_d += kPi;
  if (phi_d >= kPi) phi_d -= kPi;
  return phi_d;
}
}  // namespace

void TabulatedBrdf::lookup(double theta_h, double theta_d, double phi_d,
                           std::span<double> fr) const {
  if (!iso_) throw Error("lookup by Rusinkiewicz angles needs an isotropic table");
  lookup_coords(theta_h_coordinate(theta_h, mapping_, n_[0]), theta_d / (kPi / 2.0) * n_[1],
                fold_phi_d(std::fmod(phi_d, 2 * kPi)) / kPi * n_[2], fr);
}

void TabulatedBrdf::nearest(double theta_h, double theta_d, double phi_d,
                            std::span<double> fr) const {
  if (!iso_) throw Error("lookup by Rusinkiewicz angles needs an isotropic table");
  const int h =
      std::clamp(static_cast<int>(theta_h_coordinate(theta_h, mapping_, n_[0])), 0, n_[0] - 1);
  const int d = std::clamp(static_cast<int>(theta_d / (kPi / 2.0) * n_[1]), 0, n_[1] - 1);
  const int p = std::clamp(static_cast<int>(fold_phi_d(std::fmod(phi_d, 2 * kPi)) / kPi * n_[2]), 0,
                           n_[2] - 1);
  const float* cell =
      cells_.data() + ((static_cast<std::size_t>(h) * n_[1] + d) * n_[2] + p) * stride_;
  for (std::size_t c = 0; c < std::min(fr.size(), channels_.size()); ++c) fr[c] = cell[c];
}

void TabulatedBrdf::eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const {
  const std::size_t nc = std::min(fr.size(), channels_.size());
  if (!(wi.z() > 0.0) || !(wo.z() > 0.0)) {
    std::fill(fr.begin(), fr.begin() + static_cast<std::ptrdiff_t>(nc), 0.0);
    return;
  }
  if (iso_) {
    double th, td, pd;
    fast_rusinkiewicz(wi, wo, th, td, pd);
    lookup_coords(theta_h_coordinate(th, mapping_, n_[0]), td * (2.0 / kPi) * n_[1],
                  fold_phi_d(pd) * (1.0 / kPi) * n_[2], fr);
    return;
  }
  // Anisotropic: quadrilinear in (theta_i, phi_i, theta_o, phi_o).
  const double ti = fast_acos(wi.z()), to = fast_acos(wo.z());
  const double pi = fast_atan2(wi.y(), wi.x()), po = fast_atan2(wo.y(), wo.x());
  int a[4][2];
  double t[4];
  axis_clamped(ti / (kPi / 2.0) * n_[0], n_[0], a[0][0], a[0][1], t[0]);
  axis_periodic(pi / (2 * kPi) * n_[1], n_[1], a[1][0], a[1][1], t[1]);
  axis_clamped(to / (kPi / 2.0) * n_[2], n_[2], a[2][0], a[2][1], t[2]);
  axis_periodic(po / (2 * kPi) * n_[3], n_[3], a[3][0], a[3][1], t[3]);
  std::fill(fr.begin(), fr.begin() + static_cast<std::ptrdiff_t>(nc), 0.0);
  for (int corner = 0; corner < 16; ++corner) {
    double w = 1;
    std::size_t idx = 0;
    for (int k = 0; k < 4; ++k) {
      const int bit = (corner >> k) & 1;
      w *= bit ? t[k] : 1 - t[k];
      idx = idx * n_[k] + a[k][bit];
    }
    if (w == 0) continue;
    const float* cell = cells_.data() + idx * stride_;
    for (std::size_t c = 0; c < nc; ++c) fr[c] += w * cell[c];
  }
}

}  // namespace gonio
