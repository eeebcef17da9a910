// The Phong model: parameter bookkeeping, validation and the Brdf adaptor.
#include "gonio/core/phong.hpp"

#include <cmath>

#include "gonio/core/error.hpp"

namespace gonio {

std::string to_string(PhongVariant v) {
  return v == PhongVariant::Classic ? "classic" : "normalized";
}

PhongVariant parse_phong_variant(std::string_view s) {
  if (s == "classic") return PhongVariant::Classic;
  if (s == "normalized") return PhongVariant::Normalized;
  throw Error("unknown Phong variant '" + std::string(s) + "' (expected classic or normalized)");
}

PhongModel::PhongModel(PhongVariant v, std::size_t channels, bool shared_ns)
    : variant(v),
      ka(channels, 0.0),
      kd(channels, 0.0),
      ks(channels, 0.0),
      ns(shared_ns ? 1 : channels, 1.0) {}

double PhongModel::eval_fr(std::size_t c, const PhongGeometry& g) const {
  if (!(g.cos_i > 0)) return 0.0;
  return eval_y(c, g) / (kPi * g.cos_i);
}

std::vector<double> PhongModel::to_vector() const {
  std::vector<double> p;
  p.reserve(parameter_count());
  p.insert(p.end(), ka.begin(), ka.end());
  p.insert(p.end(), kd.begin(), kd.end());
  p.insert(p.end(), ks.begin(), ks.end());
  p.insert(p.end(), ns.begin(), ns.end());
  return p;
}

void PhongModel::from_vector(std::span<const double> p) {
  if (p.size() != parameter_count())
    throw Error("Phong parameter vector has " + std::to_string(p.size()) + " entries, expected " +
                std::to_string(parameter_count()));
  const std::size_t n = channels();
  for (std::size_t c = 0; c < n; ++c) {
    ka[c] = p[c];
    kd[c] = p[n + c];
    ks[c] = p[2 * n + c];
  }
  for (std::size_t k = 0; k < ns.size(); ++k) ns[k] = p[3 * n + k];
}

std::vector<ParameterInfo> PhongModel::parameters(const std::vector<Channel>& chans,
                                                  double ns_min, double ns_max) const {
  const std::size_t n = channels();
  auto label = [&](std::size_t c) {
    return c < chans.size() && !chans[c].name.empty() ? chans[c].name : std::to_string(c);
  };
  constexpr double inf = HUGE_VAL;
  std::vector<ParameterInfo> out;
  for (const char* name : {"ka", "kd", "ks"})
    for (std::size_t c = 0; c < n; ++c)
      out.push_back({std::string(name) + "[" + label(c) + "]", 0.0, inf});
  if (shared_ns()) {
    out.push_back({"ns", ns_min, ns_max});
  } else {
    for (std::size_t c = 0; c < n; ++c) out.push_back({"ns[" + label(c) + "]", ns_min, ns_max});
  }
  return out;
}

void PhongModel::validate() const {
  const std::size_t n = kd.size();
  if (n == 0) throw Error("Phong model has no channels");
  if (ka.size() != n || ks.size() != n)
    throw Error("Phong model: ka, kd and ks must have one value per channel (" +
                std::to_string(n) + ")");
  if (ns.size() != 1 && ns.size() != n)
    throw Error("Phong model: ns must be one number or one per channel (" + std::to_string(n) +
                ")");
  auto check = [](const std::vector<double>& v, const char* name) {
    for (double x : v)
      if (!std::isfinite(x) || x < 0)
        throw Error(std::string("Phong model: ") + name + " must be finite and non-negative, got " +
                    std::to_string(x));
  };
  check(ka, "ka");
  check(kd, "kd");
  check(ks, "ks");
  for (double x : ns)
    if (!std::isfinite(x) || x <= 0)
      throw Error("Phong model: ns must be finite and positive, got " + std::to_string(x));
}

PhongBrdf::PhongBrdf(PhongModel model, std::vector<Channel> channels)
    : model_(std::move(model)), channels_(std::move(channels)) {
  model_.validate();
  if (channels_.size() != model_.channels())
    throw Error("Phong material has " + std::to_string(model_.channels()) +
                " coefficient(s) per term but " + std::to_string(channels_.size()) + " channel(s)");
}

void PhongBrdf::eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const {
  if (!(wi.z() > 0) || !(wo.z() > 0)) {
    for (double& v : fr) v = 0;
    return;
  }
  const PhongGeometry g = PhongGeometry::from(wi, wo);
  for (std::size_t c = 0; c < channels_.size(); ++c) fr[c] = model_.eval_fr(c, g);
}

}  // namespace gonio
