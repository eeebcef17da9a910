// Interpolated lookups in tabulated BRDFs.
#include "gonio/store/tabulated.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>

#include "gonio/core/error.hpp"

namespace gonio::store {

namespace {

using LookupCells = HugePageVector<float>;

constexpr double kHalfPi = kPi / 2.0;

// acos on [0, 1] (Abramowitz & Stegun 4.4.46, |error| <= 2e-8).
inline double acos_unit(double a) {
  const double p =
      1.5707963050 +
      a * (-0.2145988016 +
           a * (0.0889789874 +
                a * (-0.0501743046 +
                     a * (0.0308918810 +
                          a * (-0.0170881256 + a * (0.0066700901 + a * -0.0012624911))))));
  return std::sqrt(1.0 - a) * p;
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

// Clamps to [lo, hi]; NaN gives lo (so a NaN input can never become an out-of-range index).
inline double clamp_nan_low(double x, double lo, double hi) {
  return std::max(lo, std::min(x, hi));
}

inline double acos_impl(double x) {
  x = clamp_nan_low(x, -1.0, 1.0);
  const double r = acos_unit(std::abs(x));
  return x >= 0 ? r : kPi - r;
}

// The angle of (|x|, |y|) in [0, pi/2].
inline double atan_first_quadrant(double ax, double ay) {
  const double mx = std::max(ax, ay), mn = std::min(ax, ay);
  const double a = atan_unit(mn / (mx > 0.0 ? mx : 1.0));
  return ay > ax ? kHalfPi - a : a;
}

inline double atan2_impl(double y, double x) {
  double a = atan_first_quadrant(std::abs(x), std::abs(y));
  a = x < 0 ? kPi - a : a;
  return y < 0 ? -a : a;
}

// theta_h, theta_d and phi_d folded into [0, pi] of unit wi, wo, without trigonometric calls:
// h = (wi + wo) / |wi + wo|, cos theta_d = wi . h, and (phi_d) = atan2(Y, X) with X, Y the
// coordinates of wi in the halfway frame scaled by sin theta_h (the rotation by -phi_h and -theta_h
// written with h's components instead of sines and cosines). Folding by reciprocity turns atan2
// into an angle in [0, pi] chosen by the signs of X and Y.
inline void folded_angles(double ix, double iy, double iz, double ox, double oy, double oz,
                          double& theta_h, double& theta_d, double& phi_d) {
  const double sx = ix + ox, sy = iy + oy, sz = iz + oz;
  const double inv = 1.0 / std::sqrt(sx * sx + sy * sy + sz * sz);
  const double hx = sx * inv, hy = sy * inv, hz = sz * inv;
  const double st2 = hx * hx + hy * hy;
  theta_h = acos_unit(clamp_nan_low(hz, 0.0, 1.0));
  theta_d = acos_unit(clamp_nan_low(ix * hx + iy * hy + iz * hz, 0.0, 1.0));
  // At theta_h = 0 the halfway frame's azimuth is undefined: use phi_h = 0 there.
  const bool tilted = st2 > 1e-24;
  const double px = tilted ? hx : 1.0, py = tilted ? hy : 0.0, q = tilted ? st2 : 0.0;
  const double y = px * iy - py * ix;
  const double x = hz * (px * ix + py * iy) - q * iz;
  const double a = atan_first_quadrant(std::abs(x), std::abs(y));
  phi_d = (x < 0) != (y < 0) ? kPi - a : a;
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
                 std::size_t stride, LookupCells& out) {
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

// Continuous cell coordinates (cell i spans [i, i + 1)) of one isotropic lookup.
struct Coord {
  double h = 0, d = 0, p = 0;
};

// Table geometry for the index computation.
struct IsoGeometry {
  double nh, nd, np;       // cells per axis
  double h_hi, d_hi;       // n - 1 (the clamp of the centre coordinate)
  int h_lo_max, d_lo_max;  // max(n - 2, 0): the largest lower corner
  int nh_i, nd_i, np_i;
  std::size_t row, slab;  // floats per phi_d row and per theta_h slab
  std::size_t stride;     // floats per cell
  bool merl;

  IsoGeometry(const int n[3], std::size_t cell_stride, ThetaHMapping m)
      : nh(n[0]),
        nd(n[1]),
        np(n[2]),
        h_hi(n[0] - 1),
        d_hi(n[1] - 1),
        h_lo_max(std::max(n[0] - 2, 0)),
        d_lo_max(std::max(n[1] - 2, 0)),
        nh_i(n[0]),
        nd_i(n[1]),
        np_i(n[2]),
        row(static_cast<std::size_t>(n[2]) * cell_stride),
        slab(static_cast<std::size_t>(n[1]) * n[2] * cell_stride),
        stride(cell_stride),
        merl(m == ThetaHMapping::Merl) {}

  // Cell coordinates from theta_h, theta_d (radians, >= 0) and phi_d in [0, pi].
  Coord coord(double theta_h, double theta_d, double phi_d) const {
    const double u = theta_h * (2.0 / kPi);
    return {(merl ? std::sqrt(u) : u) * nh, theta_d * (2.0 / kPi) * nd, phi_d * (1.0 / kPi) * np};
  }
};

// The eight cells around a lookup and the weights: for each theta_h corner the float offset of the
// lower theta_d, lower phi_d cell, the offsets to the upper theta_d and upper phi_d corners, and
// the fractions.
struct Corners {
  std::size_t r0, r1;  // theta_h corners
  std::ptrdiff_t dd, dp;
  float th, td, tp;
};

// Clamped axis: centre coordinate x = u - 0.5 limited to [0, n - 1]; lower corner i0 <= n - 2.
inline void clamped_axis(double u, double hi, int lo_max, int n, int& i0, int& i1, float& t) {
  const double x = clamp_nan_low(u - 0.5, 0.0, hi);
  i0 = std::min(static_cast<int>(x), lo_max);
  i1 = std::min(i0 + 1, n - 1);
  t = static_cast<float>(x - i0);
}

// Periodic axis for u in [0, n]: the lower corner wraps from n - 1 to 0.
inline void periodic_axis(double u, double n, int ni, int& i0, int& i1, float& t) {
  const double x = clamp_nan_low(u - 0.5 + n, 0.0, 2.0 * n - 0.5);
  const int i = static_cast<int>(x);
  t = static_cast<float>(x - i);
  i0 = i >= ni ? i - ni : i;
  i1 = i0 + 1 == ni ? 0 : i0 + 1;
}

inline Corners corners(const IsoGeometry& g, const Coord& c) {
  int h0, h1, d0, d1, p0, p1;
  Corners k;
  clamped_axis(c.h, g.h_hi, g.h_lo_max, g.nh_i, h0, h1, k.th);
  clamped_axis(c.d, g.d_hi, g.d_lo_max, g.nd_i, d0, d1, k.td);
  periodic_axis(c.p, g.np, g.np_i, p0, p1, k.tp);
  const std::size_t p = static_cast<std::size_t>(p0) * g.stride + d0 * g.row;
  k.r0 = h0 * g.slab + p;
  k.r1 = h1 * g.slab + p;
  k.dd = static_cast<std::ptrdiff_t>(d1 - d0) * static_cast<std::ptrdiff_t>(g.row);
  k.dp = static_cast<std::ptrdiff_t>(p1 - p0) * static_cast<std::ptrdiff_t>(g.stride);
  return k;
}

// Four floats as one vector (GCC / Clang vector extension; SSE on x86-64).
typedef float V4 __attribute__((vector_size(16)));

inline V4 load4(const float* p) {
  V4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline V4 lerp4(V4 a, V4 b, float t) {
  return a + (b - a) * t;
}

// Trilinear blend of the eight cells into `nc` doubles.
inline void blend(const float* cells, std::size_t stride, const Corners& k, std::size_t nc,
                  double* out) {
  for (std::size_t j = 0; j < stride; j += 4) {
    const float* a = cells + k.r0 + j;
    const float* c = cells + k.r1 + j;
    const V4 v00 = lerp4(load4(a), load4(a + k.dp), k.tp);
    const V4 v01 = lerp4(load4(a + k.dd), load4(a + k.dd + k.dp), k.tp);
    const V4 v10 = lerp4(load4(c), load4(c + k.dp), k.tp);
    const V4 v11 = lerp4(load4(c + k.dd), load4(c + k.dd + k.dp), k.tp);
    const V4 v = lerp4(lerp4(v00, v01, k.td), lerp4(v10, v11, k.td), k.th);
    const std::size_t m = std::min<std::size_t>(4, nc - std::min(nc, j));
    for (std::size_t c2 = 0; c2 < m; ++c2) out[j + c2] = v[c2];
  }
}

inline void prefetch(const float* cells, const Corners& k) {
  __builtin_prefetch(cells + k.r0);
  __builtin_prefetch(cells + k.r0 + k.dp);
  __builtin_prefetch(cells + k.r1);
  __builtin_prefetch(cells + k.r1 + k.dp);
  __builtin_prefetch(cells + k.r0 + k.dd);
  __builtin_prefetch(cells + k.r0 + k.dd + k.dp);
  __builtin_prefetch(cells + k.r1 + k.dd);
  __builtin_prefetch(cells + k.r1 + k.dd + k.dp);
}

// phi_d (any real) folded into [0, pi).
inline double fold_phi_d(double phi_d) {
  if (phi_d >= -kPi && phi_d < 2 * kPi) {  // the usual range: no division
    phi_d = phi_d < 0 ? phi_d + kPi : phi_d;
    return phi_d >= kPi ? phi_d - kPi : phi_d;
  }
  double p = std::fmod(phi_d, kPi);
  if (p < 0) p += kPi;
  return p >= kPi || !(p >= 0) ? 0.0 : p;
}

// Cell coordinates of m direction pairs (the batch form of folded_angles + IsoGeometry::coord).
inline void coords_scalar(const IsoGeometry& g, const Vec3* a, const Vec3* b, std::size_t m,
                          Coord* out, bool* valid) {
  for (std::size_t j = 0; j < m; ++j) {
    double th, td, pd;
    folded_angles(a[j].x(), a[j].y(), a[j].z(), b[j].x(), b[j].y(), b[j].z(), th, td, pd);
    out[j] = g.coord(th, td, pd);
    valid[j] = a[j].z() > 0.0 && b[j].z() > 0.0;
  }
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GONIO_TABULATED_AVX2 1
// The same arithmetic as coords_scalar, four pairs at a time in 256-bit vectors (the operations
// are the IEEE ones of the scalar code and no contraction happens, so the coordinates match).
typedef double D4 __attribute__((vector_size(32)));

__attribute__((target("avx2"))) void coords_avx2(const IsoGeometry& g, const Vec3* a, const Vec3* b,
                                                 std::size_t m, Coord* out, bool* valid) {
  std::size_t j = 0;
  const D4 zero = {0, 0, 0, 0}, one = {1, 1, 1, 1};
#define GONIO_MIN(x, y) ((y) < (x) ? (y) : (x))
#define GONIO_MAX(x, y) ((x) < (y) ? (y) : (x))
#define GONIO_SQRT(x) __builtin_ia32_sqrtpd256(x)
#define GONIO_ACOS_UNIT(x, r)                                                               \
  do {                                                                                      \
    const D4 p_ =                                                                           \
        1.5707963050 +                                                                      \
        (x) * (-0.2145988016 +                                                              \
               (x) * (0.0889789874 +                                                        \
                      (x) * (-0.0501743046 +                                                \
                             (x) * (0.0308918810 +                                          \
                                    (x) * (-0.0170881256 +                                  \
                                           (x) * (0.0066700901 + (x) * -0.0012624911)))))); \
    r = GONIO_SQRT(1.0 - (x)) * p_;                                                         \
  } while (0)
  for (; j + 4 <= m; j += 4) {
    const D4 ix = {a[j].x(), a[j + 1].x(), a[j + 2].x(), a[j + 3].x()};
    const D4 iy = {a[j].y(), a[j + 1].y(), a[j + 2].y(), a[j + 3].y()};
    const D4 iz = {a[j].z(), a[j + 1].z(), a[j + 2].z(), a[j + 3].z()};
    const D4 ox = {b[j].x(), b[j + 1].x(), b[j + 2].x(), b[j + 3].x()};
    const D4 oy = {b[j].y(), b[j + 1].y(), b[j + 2].y(), b[j + 3].y()};
    const D4 oz = {b[j].z(), b[j + 1].z(), b[j + 2].z(), b[j + 3].z()};
    const D4 sx = ix + ox, sy = iy + oy, sz = iz + oz;
    const D4 inv = 1.0 / GONIO_SQRT(sx * sx + sy * sy + sz * sz);
    const D4 hx = sx * inv, hy = sy * inv, hz = sz * inv;
    const D4 st2 = hx * hx + hy * hy;
    const D4 ch = GONIO_MAX(zero, GONIO_MIN(hz, one));
    const D4 cdr = ix * hx + iy * hy + iz * hz;
    const D4 cd = GONIO_MAX(zero, GONIO_MIN(cdr, one));
    D4 theta_h, theta_d;
    GONIO_ACOS_UNIT(ch, theta_h);
    GONIO_ACOS_UNIT(cd, theta_d);
    const auto tilted = st2 > 1e-24;
    const D4 px = tilted ? hx : one, py = tilted ? hy : zero, q = tilted ? st2 : zero;
    const D4 y = px * iy - py * ix;
    const D4 x = hz * (px * ix + py * iy) - q * iz;
    const D4 ax = x < 0 ? -x : x, ay = y < 0 ? -y : y;
    const D4 mx = GONIO_MAX(ax, ay), mn = GONIO_MIN(ax, ay);
    const D4 t = mn / (mx > 0 ? mx : one);
    const D4 t2 = t * t;
    const D4 at =
        t *
        (1.0 + t2 * (-0.3333314528 +
                     t2 * (0.1999355085 +
                           t2 * (-0.1420889944 +
                                 t2 * (0.1065626393 +
                                       t2 * (-0.0752896400 +
                                             t2 * (0.0429096138 +
                                                   t2 * (-0.0161657367 + t2 * 0.0028662257))))))));
    const D4 a1 = ay > ax ? kHalfPi - at : at;
    const D4 phi = ((x < 0) ^ (y < 0)) ? kPi - a1 : a1;
    const D4 u = theta_h * (2.0 / kPi);
    const D4 uh = (g.merl ? GONIO_SQRT(u) : u) * g.nh;
    const D4 ud = theta_d * (2.0 / kPi) * g.nd;
    const D4 up = phi * (1.0 / kPi) * g.np;
    for (int l = 0; l < 4; ++l) {
      out[j + l] = {uh[l], ud[l], up[l]};
      valid[j + l] = iz[l] > 0.0 && oz[l] > 0.0;
    }
  }
#undef GONIO_ACOS_UNIT
#undef GONIO_SQRT
#undef GONIO_MAX
#undef GONIO_MIN
  coords_scalar(g, a + j, b + j, m - j, out + j, valid + j);
}

bool have_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
}
#endif

inline double theta_clamp(double theta) {
  return clamp_nan_low(theta, 0.0, kHalfPi);
}

// The nearest-cell reference keeps its original index arithmetic.
double theta_h_coordinate(double theta_h, ThetaHMapping m, int n) {
  if (!(theta_h > 0.0)) return 0.0;
  const double u = theta_h / (kPi / 2.0);
  return (m == ThetaHMapping::Merl ? std::sqrt(u) : u) * n;
}
double fold_phi_d_old(double phi_d) {
  if (phi_d < 0) phi_d += kPi;
  if (phi_d >= kPi) phi_d -= kPi;
  return phi_d;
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

double fast_acos(double x) {
  return acos_impl(x);
}

double fast_atan2(double y, double x) {
  return atan2_impl(y, x);
}

FoldedAngles fast_folded_angles(const Vec3& wi, const Vec3& wo) {
  FoldedAngles a;
  folded_angles(wi.x(), wi.y(), wi.z(), wo.x(), wo.y(), wo.z(), a.theta_h, a.theta_d, a.phi_d);
  return a;
}

HalfDiff fast_half_diff(const Vec3& wi, const Vec3& wo) {
  const Vec3 h = (wi + wo).normalized();
  HalfDiff hd;
  const double st = std::sqrt(h.x() * h.x() + h.y() * h.y());
  hd.theta_h = acos_impl(h.z());
  double cp = 1.0, sp = 0.0;
  if (st > 1e-12) {
    cp = h.x() / st;
    sp = h.y() / st;
  }
  hd.phi_h = atan2_impl(sp, cp);
  const double x1 = cp * wi.x() + sp * wi.y();
  const double y1 = -sp * wi.x() + cp * wi.y();
  const double dx = h.z() * x1 - st * wi.z();
  const double dz = st * x1 + h.z() * wi.z();
  hd.theta_d = acos_impl(dz);
  hd.phi_d = atan2_impl(y1, dx);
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

void TabulatedBrdf::lookup(double theta_h, double theta_d, double phi_d,
                           std::span<double> fr) const {
  if (!iso_) throw Error("lookup by Rusinkiewicz angles needs an isotropic table");
  const IsoGeometry g(n_, stride_, mapping_);
  blend(cells_.data(), stride_,
        corners(g, g.coord(theta_clamp(theta_h), theta_clamp(theta_d), fold_phi_d(phi_d))),
        std::min(fr.size(), channels_.size()), fr.data());
}

void TabulatedBrdf::nearest(double theta_h, double theta_d, double phi_d,
                            std::span<double> fr) const {
  if (!iso_) throw Error("lookup by Rusinkiewicz angles needs an isotropic table");
  const int h =
      std::clamp(static_cast<int>(theta_h_coordinate(theta_h, mapping_, n_[0])), 0, n_[0] - 1);
  const int d = std::clamp(static_cast<int>(theta_d / (kPi / 2.0) * n_[1]), 0, n_[1] - 1);
  const int p = std::clamp(
      static_cast<int>(fold_phi_d_old(std::fmod(phi_d, 2 * kPi)) / kPi * n_[2]), 0, n_[2] - 1);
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
    const IsoGeometry g(n_, stride_, mapping_);
    double th, td, pd;
    folded_angles(wi.x(), wi.y(), wi.z(), wo.x(), wo.y(), wo.z(), th, td, pd);
    blend(cells_.data(), stride_, corners(g, g.coord(th, td, pd)), nc, fr.data());
    return;
  }
  // Anisotropic: quadrilinear in (theta_i, phi_i, theta_o, phi_o).
  const double ti = acos_impl(wi.z()), to = acos_impl(wo.z());
  const double pi = atan2_impl(wi.y(), wi.x()), po = atan2_impl(wo.y(), wo.x());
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

namespace {
// Batch lookups run over chunks of kChunk: the coordinates and corners of a whole chunk first (a
// loop the compiler or the AVX2 kernel vectorises), then the blends, each one issuing the
// prefetches for the lookup kAhead places further on so that many cache misses are in flight.
constexpr std::size_t kChunk = 128;
#ifndef GONIO_LOOKUP_AHEAD
#define GONIO_LOOKUP_AHEAD 10
#endif
constexpr std::size_t kAhead = GONIO_LOOKUP_AHEAD;
}  // namespace

// `coords(first, count, Coord* out, bool* valid)` writes the cell coordinates of lookups
// [first, first + count) and whether each is above the horizon.
template <class Coords>
void TabulatedBrdf::lookup_batch(std::size_t n, const Coords& coords, std::span<double> fr) const {
  const std::size_t nc = channels_.size();
  if (fr.size() / nc < n)
    throw Error("tabulated batch lookup: " + std::to_string(n) + " lookups need " +
                std::to_string(n * nc) + " output values, got " + std::to_string(fr.size()));
  const IsoGeometry g(n_, stride_, mapping_);
  const float* cells = cells_.data();
  Coord c[kChunk];
  bool valid[kChunk];
  Corners k[kChunk];
  for (std::size_t first = 0; first < n; first += kChunk) {
    const std::size_t m = std::min(kChunk, n - first);
    coords(first, m, c, valid);
    for (std::size_t j = 0; j < m; ++j) k[j] = corners(g, c[j]);
    for (std::size_t j = 0; j < std::min(kAhead, m); ++j) prefetch(cells, k[j]);
    double* out = fr.data() + first * nc;
    for (std::size_t j = 0; j < m; ++j, out += nc) {
      if (j + kAhead < m) prefetch(cells, k[j + kAhead]);
      if (!valid[j]) {
        std::fill(out, out + nc, 0.0);
        continue;
      }
      blend(cells, stride_, k[j], nc, out);
    }
  }
}

void TabulatedBrdf::eval_many(std::span<const Vec3> wi, std::span<const Vec3> wo,
                              std::span<double> fr) const {
  const std::size_t n = wi.size(), nc = channels_.size();
  if (wo.size() != n)
    throw Error("tabulated eval_many: " + std::to_string(n) + " incoming but " +
                std::to_string(wo.size()) + " outgoing directions");
  if (!iso_) {
    if (fr.size() / nc < n)
      throw Error("tabulated eval_many: " + std::to_string(n) + " pairs need " +
                  std::to_string(n * nc) + " output values, got " + std::to_string(fr.size()));
    for (std::size_t j = 0; j < n; ++j) eval(wi[j], wo[j], fr.subspan(j * nc, nc));
    return;
  }
  const IsoGeometry g(n_, stride_, mapping_);
  lookup_batch(
      n,
      [&](std::size_t first, std::size_t m, Coord* out, bool* valid) {
        const Vec3* a = wi.data() + first;
        const Vec3* b = wo.data() + first;
#ifdef GONIO_TABULATED_AVX2
        if (have_avx2()) return coords_avx2(g, a, b, m, out, valid);
#endif
        coords_scalar(g, a, b, m, out, valid);
      },
      fr);
}

void TabulatedBrdf::lookup_many(std::span<const double> theta_h, std::span<const double> theta_d,
                                std::span<const double> phi_d, std::span<double> fr) const {
  if (!iso_) throw Error("lookup by Rusinkiewicz angles needs an isotropic table");
  const std::size_t n = theta_h.size();
  if (theta_d.size() != n || phi_d.size() != n)
    throw Error("tabulated lookup_many: angle spans of different lengths (" + std::to_string(n) +
                ", " + std::to_string(theta_d.size()) + ", " + std::to_string(phi_d.size()) + ")");
  const IsoGeometry g(n_, stride_, mapping_);
  lookup_batch(
      n,
      [&](std::size_t first, std::size_t m, Coord* out, bool* valid) {
        for (std::size_t j = 0; j < m; ++j) {
          out[j] = g.coord(theta_clamp(theta_h[first + j]), theta_clamp(theta_d[first + j]),
                           fold_phi_d(phi_d[first + j]));
          valid[j] = true;
        }
      },
      fr);
}

}  // namespace gonio::store
