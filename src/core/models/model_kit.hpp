// Private to the model files of src/core/models/: the pieces their formulas share (GGX, Smith,
// Schlick and conductor Fresnel as templates on the number type) and the helper that turns a
// model type into its table row, with its gradient by forward-mode differentiation (Ceres's Jet)
// of the very expression that gives its value.
#pragma once

#include <ceres/jet.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "gonio/core/geometry.hpp"
#include "gonio/core/models.hpp"

namespace gonio::models {

using std::exp;
using std::log;
using std::sqrt;

// max(x, lo) that keeps the derivative of x where x > lo.
template <class T>
T at_least(const T& x, double lo) {
  return x > T(lo) ? x : T(lo);
}

// c^n for c > 0 as exp(n log c); 0 for c <= 0 (no lobe).
template <class T>
T pow_lobe(double c, const T& n) {
  if (c <= 0) return T(0.0);
  return exp(n * std::log(c));
}

// GGX (Trowbridge-Reitz) normal distribution D(h) for cos_h = N.h and roughness alpha:
// alpha^2 / (pi ((N.h)^2 (alpha^2 - 1) + 1)^2).
template <class T>
T ggx_d(double cos_h, const T& alpha) {
  if (cos_h <= 0) return T(0.0);
  const T a2 = alpha * alpha;
  const T den = cos_h * cos_h * (a2 - 1.0) + 1.0;
  return a2 / (kPi * den * den);
}

// Smith's Lambda for GGX: (sqrt(1 + alpha^2 tan^2) - 1) / 2.
template <class T>
T ggx_lambda(double cos_t, const T& alpha) {
  const double c2 = cos_t * cos_t, t2 = std::max(0.0, 1.0 - c2) / std::max(c2, 1e-300);
  return (sqrt(1.0 + alpha * alpha * t2) - 1.0) * 0.5;
}

// Height-correlated Smith G2 / (4 cos_i cos_o): the "visibility" V of glTF's Appendix B,
// 0.5 / (N.L sqrt((N.V)^2 (1 - a^2) + a^2) + N.V sqrt((N.L)^2 (1 - a^2) + a^2)).
template <class T>
T ggx_visibility(double ci, double co, const T& alpha) {
  const T a2 = alpha * alpha;
  const T gv = ci * sqrt(co * co * (1.0 - a2) + a2);
  const T gl = co * sqrt(ci * ci * (1.0 - a2) + a2);
  return 0.5 / (gv + gl);
}

// Separable Smith G1 for GGX (Mitsuba 3's microfacet.h smith_g1): 2 / (1 + sqrt(1 + a^2 tan^2)).
template <class T>
T ggx_g1(double cos_t, const T& alpha) {
  const double c2 = cos_t * cos_t, t2 = std::max(0.0, 1.0 - c2) / std::max(c2, 1e-300);
  return 2.0 / (1.0 + sqrt(1.0 + alpha * alpha * t2));
}

// Schlick: f0 + (f90 - f0) (1 - cos_d)^5.
template <class T>
T schlick(const T& f0, const T& f90, double cos_d) {
  const double x = std::clamp(1.0 - cos_d, 0.0, 1.0);
  const double x2 = x * x;
  return f0 + (f90 - f0) * (x2 * x2 * x);
}

// Unpolarised Fresnel reflectance of a conductor of complex relative index eta + i k, in the
// real-arithmetic form of Mitsuba 3's fresnel_conductor (include/mitsuba/render/fresnel.h);
// pbrt-v4's FrComplex (src/pbrt/util/scattering.h) is the same quantity.
template <class T>
T fresnel_conductor(double cos_i, const T& eta, const T& k) {
  const double c2 = cos_i * cos_i, s2 = 1.0 - c2, s4 = s2 * s2;
  const T t1 = eta * eta - k * k - s2;
  const T a2pb2 = sqrt(at_least(t1 * t1 + 4.0 * k * k * eta * eta, 1e-300));
  const T a = sqrt(at_least(0.5 * (a2pb2 + t1), 1e-300));
  const T term1 = a2pb2 + c2, term2 = 2.0 * cos_i * a;
  const T rs = (term1 - term2) / (term1 + term2);
  const T term3 = a2pb2 * c2 + s4, term4 = term2 * s2;
  const T rp = rs * (term3 - term4) / (term3 + term4);
  return 0.5 * (rs + rp);
}

// The cartesian product of value lists, as whole local vectors.
inline std::vector<std::vector<double>> product(const std::vector<std::vector<double>>& axes) {
  std::vector<std::vector<double>> out = {{}};
  for (const auto& axis : axes) {
    std::vector<std::vector<double>> next;
    for (const auto& head : out)
      for (double v : axis) {
        auto row = head;
        row.push_back(v);
        next.push_back(row);
      }
    out = next;
  }
  return out;
}

// The table row of model type M, which provides: kName, kDescription, kFormula, kParams (an
// array of ModelParam), template <class T> static T y(const T* p, const PairGeometry& g) and
// static std::vector<std::vector<double>> starts().
template <class M>
struct RowOf {
  static constexpr std::size_t N = std::size(M::kParams);
  static double value(const double* p, const PairGeometry& g) {
    return M::template y<double>(p, g);
  }
  static double gradient(const double* p, const PairGeometry& g, double* grad) {
    using J = ceres::Jet<double, static_cast<int>(N)>;
    std::array<J, N> x;
    for (std::size_t k = 0; k < N; ++k) x[k] = J(p[k], static_cast<int>(k));
    const J r = M::template y<J>(x.data(), g);
    for (std::size_t k = 0; k < N; ++k) grad[k] = r.v[static_cast<int>(k)];
    return r.a;
  }
  static DocumentForm document() {
    if constexpr (requires { M::document(); })
      return M::document();
    else
      return DocumentForm{};
  }
  static const ReflectanceModel& row() {
    static const ReflectanceModel m{M::kName,      M::kDescription,  M::kFormula, M::kParams,
                                    &RowOf::value, &RowOf::gradient, &M::starts,  document()};
    return m;
  }
};

// The document forms of phong's and ggx's material documents (documents.cpp): the phong form for
// the variant ("classic" or "normalized") and the ggx form.
DocumentForm phong_document(std::string_view variant);
DocumentForm ggx_document();

// Each model file defines its row accessor.
const ReflectanceModel& phong_model();
const ReflectanceModel& phong_normalized_model();
const ReflectanceModel& blinn_phong_model();
const ReflectanceModel& ggx_model();
const ReflectanceModel& gltf_model();
const ReflectanceModel& mitsuba3_model();
const ReflectanceModel& pbrt_model();
const ReflectanceModel& mtl_model();

}  // namespace gonio::models
