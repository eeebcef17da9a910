// The table of fit models and the value type shared by all of them: parameter layout, names,
// evaluation, bounds checks, and the Brdf that renders a fitted model.
#include <cmath>

#include "gonio/core/error.hpp"
#include "model_kit.hpp"

namespace gonio {

namespace {
// The models, in the order the command line lists them. How to add one: see reflectance_models() in
// gonio/core/models.hpp.
const ReflectanceModel* const* table() {
  static const ReflectanceModel* const kModels[] = {
      &models::phong_model(),       &models::phong_normalized_model(),
      &models::blinn_phong_model(), &models::ggx_model(),
      &models::gltf_model(),        &models::mitsuba3_model(),
      &models::pbrt_model(),        &models::mtl_model(),
  };
  return kModels;
}
constexpr std::size_t kModelCount = 8;
}  // namespace

std::span<const ReflectanceModel* const> reflectance_models() {
  return {table(), kModelCount};
}

const ReflectanceModel* find_reflectance_model(std::string_view name) {
  for (const ReflectanceModel* m : reflectance_models())
    if (m->name == name) return m;
  return nullptr;
}

std::string reflectance_model_names() {
  std::string out;
  for (const ReflectanceModel* m : reflectance_models())
    out += (out.empty() ? "" : ", ") + std::string(m->name);
  return out;
}

PairGeometry PairGeometry::from(const Vec3& wi, const Vec3& wo) {
  PairGeometry g;
  g.cos_i = wi.z();
  g.cos_o = wo.z();
  const Vec3 s = wi + wo;
  const double len = s.norm();
  const Vec3 h = len > 0 ? Vec3(s / len) : Vec3::UnitZ();
  g.cos_h = h.z();
  g.cos_d = wi.dot(h);
  g.cos_r = 2 * g.cos_i * g.cos_o - wi.dot(wo);
  return g;
}

ModelValues::ModelValues(const ReflectanceModel& m, std::size_t channel_count)
    : model(&m), channels(channel_count) {
  const auto starts = m.starts();
  for (std::size_t j = 0; j < m.params.size(); ++j) {
    const ModelParam& p = m.params[j];
    if (p.per_channel)
      values.insert(values.end(), channels, p.start);
    else
      values.push_back(starts.empty() ? p.start : starts[starts.size() / 2][j]);
  }
}

std::size_t ModelValues::index(std::string_view name, std::size_t c) const {
  std::size_t at = 0;
  for (const ModelParam& p : model->params) {
    if (p.name == name) return p.per_channel ? at + std::min(c, channels - 1) : at;
    at += p.per_channel ? channels : 1;
  }
  std::string known;
  for (const ModelParam& p : model->params)
    known += (known.empty() ? "" : ", ") + std::string(p.name);
  throw InvalidOption("fixed", "names '" + std::string(name) + "', which model " +
                                   std::string(model->name) + " does not have (known: " + known +
                                   ")");
}

std::vector<double> ModelValues::per_channel(std::string_view name) const {
  std::vector<double> out(channels);
  for (std::size_t c = 0; c < channels; ++c) out[c] = value(name, c);
  return out;
}

std::vector<double> ModelValues::local(std::size_t c) const {
  std::vector<double> out;
  out.reserve(model->params.size());
  std::size_t at = 0;
  for (const ModelParam& p : model->params) {
    out.push_back(values[p.per_channel ? at + c : at]);
    at += p.per_channel ? channels : 1;
  }
  return out;
}

std::vector<std::string> ModelValues::names(const std::vector<Channel>& ch) const {
  std::vector<std::string> out;
  for (const ModelParam& p : model->params) {
    if (!p.per_channel) {
      out.emplace_back(p.name);
      continue;
    }
    for (std::size_t c = 0; c < channels; ++c)
      out.push_back(std::string(p.name) + "[" +
                    (c < ch.size() && !ch[c].name.empty() ? ch[c].name : std::to_string(c)) + "]");
  }
  return out;
}

double ModelValues::y(const PairGeometry& g, std::size_t c) const {
  const std::vector<double> p = local(c);
  return model->value(p.data(), g);
}

void ModelValues::eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const {
  const PairGeometry g = PairGeometry::from(wi, wo);
  for (std::size_t c = 0; c < channels && c < fr.size(); ++c) {
    fr[c] = g.cos_i > 0 && g.cos_o > 0 ? y(g, c) / (kPi * g.cos_i) : 0.0;
  }
}

void ModelValues::validate() const {
  if (!model) throw InvalidOption("values", "name no model");
  std::size_t at = 0;
  for (const ModelParam& p : model->params) {
    const std::size_t n = p.per_channel ? channels : 1;
    for (std::size_t k = 0; k < n; ++k) {
      const double v = values.at(at + k);
      if (!(std::isfinite(v) && v >= p.lower && v <= p.upper))
        throw InvalidOption("values", std::string(p.name) + " must be in [" +
                                          std::to_string(p.lower) + ", " + std::to_string(p.upper) +
                                          "], got " + std::to_string(v));
    }
    at += n;
  }
}

ModelBrdf::ModelBrdf(ModelValues values, std::vector<Channel> channels)
    : values_(std::move(values)), channels_(std::move(channels)) {
  if (!values_.model || values_.channels != channels_.size())
    throw Error("a fitted model needs one value per channel of its channels");
}

}  // namespace gonio
