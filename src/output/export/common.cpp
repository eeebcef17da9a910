// Pieces shared by the export writers: number formatting, the dielectric f0 / eta relations and
// the source's description.
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "common.hpp"

namespace gonio::output::exporters {

std::string num(double v, int digits) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

std::string rgb_text(const std::array<double, 3>& c, const char* sep) {
  return num(c[0]) + sep + num(c[1]) + sep + num(c[2]);
}

double mean3(const std::array<double, 3>& c) {
  return (c[0] + c[1] + c[2]) / 3.0;
}

// Relative index of a dielectric with normal-incidence reflectance f0, and back.
double eta_from_f0(double f0) {
  const double r = std::sqrt(std::clamp(f0, 1e-4, 0.81));
  return (1 + r) / (1 - r);
}
double f0_from_eta(double eta) {
  return std::pow((eta - 1) / (eta + 1), 2);
}

// Where the source is a Phong model, its parameters; otherwise nullptr.
const PhongBrdf* as_phong(const BrdfPtr& b) {
  return dynamic_cast<const PhongBrdf*>(b.get());
}

std::string describe_source(const MaterialDoc& doc) {
  std::string s = doc.model;
  if (!doc.variant.empty()) s += " " + doc.variant;
  return s;
}

}  // namespace gonio::output::exporters
