// The document forms of phong's and ggx's material documents: a phong document (ka, kd, ks, ns,
// variant classic or normalized) holds the phong or phong-normalized model, a ggx document (kd,
// ks, alpha, f0 or eta) the ggx model where ks is 1, the Fresnel term Schlick's and alpha shared;
// both documents can hold more (an ns or alpha per channel, a dielectric eta), which their own
// Brdf (PhongBrdf, GgxBrdf) evaluates.
#include <cmath>

#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "model_kit.hpp"

namespace gonio::models {

namespace {

constexpr std::string_view kPhongKeys[] = {"ka", "kd", "ks", "ns"};
constexpr std::string_view kGgxKeys[] = {"kd", "ks", "alpha", "f0", "eta"};

bool within_bounds(const ModelValues& v) {
  try {
    v.validate();
    return true;
  } catch (const Error&) {
    return false;
  }
}

// A standard deviation as a document writes it: null when undetermined (infinite).
nlohmann::json stddev_json(double s) {
  return std::isfinite(s) ? nlohmann::json(s) : nlohmann::json();
}
nlohmann::json stddev_array(const ModelValues& v, std::span<const double> sd,
                            std::string_view name) {
  nlohmann::json a = nlohmann::json::array();
  for (std::size_t c = 0; c < v.channels; ++c) a.push_back(stddev_json(sd[v.index(name, c)]));
  return a;
}

BrdfPtr phong_brdf(const MaterialDoc& doc) {
  return std::make_shared<PhongBrdf>(phong_from_material(doc), doc.channels);
}

bool phong_values(const MaterialDoc& doc, ModelValues& out) {
  const PhongModel m = phong_from_material(doc);
  if (!m.shared_ns()) return false;
  const ReflectanceModel* row =
      find_reflectance_model(m.variant == PhongVariant::Classic ? "phong" : "phong-normalized");
  ModelValues v(*row, doc.channels.size());
  for (std::size_t c = 0; c < v.channels; ++c) {
    v.values[v.index("ka", c)] = m.ka[c];
    v.values[v.index("kd", c)] = m.kd[c];
    v.values[v.index("ks", c)] = m.ks[c];
  }
  v.values[v.index("ns")] = m.ns[0];
  if (!within_bounds(v)) return false;
  out = std::move(v);
  return true;
}

void phong_write(const ModelValues& v, std::span<const double> sd, MaterialDoc& doc) {
  for (const char* p : {"ka", "kd", "ks"}) {
    doc.params[p] = v.per_channel(p);
    if (!sd.empty()) doc.stddev[p] = stddev_array(v, sd, p);
  }
  doc.params["ns"] = v.value("ns");
  if (!sd.empty()) doc.stddev["ns"] = stddev_json(sd[v.index("ns")]);
}

BrdfPtr ggx_brdf(const MaterialDoc& doc) {
  return std::make_shared<GgxBrdf>(ggx_from_material(doc), doc.channels);
}

bool ggx_values(const MaterialDoc& doc, ModelValues& out) {
  const GgxModel m = ggx_from_material(doc);
  if (m.fresnel != FresnelKind::Schlick || m.alpha.size() != 1) return false;
  for (double ks : m.ks)
    if (ks != 1) return false;
  ModelValues v(*find_reflectance_model("ggx"), doc.channels.size());
  for (std::size_t c = 0; c < v.channels; ++c) {
    v.values[v.index("kd", c)] = m.kd[c];
    v.values[v.index("f0", c)] = m.f0[c];
  }
  v.values[v.index("alpha")] = m.alpha[0];
  if (!within_bounds(v)) return false;
  out = std::move(v);
  return true;
}

void ggx_write(const ModelValues& v, std::span<const double> sd, MaterialDoc& doc) {
  doc.params["kd"] = v.per_channel("kd");
  doc.params["ks"] = std::vector<double>(v.channels, 1.0);
  doc.params["f0"] = v.per_channel("f0");
  doc.params["alpha"] = v.value("alpha");
  if (sd.empty()) return;
  doc.stddev["kd"] = stddev_array(v, sd, "kd");
  doc.stddev["ks"] = std::vector<double>(v.channels, 0.0);
  doc.stddev["f0"] = stddev_array(v, sd, "f0");
  doc.stddev["alpha"] = stddev_json(sd[v.index("alpha")]);
}

}  // namespace

DocumentForm phong_document(std::string_view variant) {
  return {"phong", variant, kPhongKeys, phong_brdf, phong_values, phong_write};
}

DocumentForm ggx_document() {
  return {"ggx", "", kGgxKeys, ggx_brdf, ggx_values, ggx_write};
}

}  // namespace gonio::models
