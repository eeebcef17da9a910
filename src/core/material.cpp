// Material and fit JSON: parsing with validation (unknown keys refused) for every model of the
// reflectance model table through its document form, writing, and the typed Phong and GGX views.
#include "gonio/core/material.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw Error(source + ": " + what);
}

std::string num(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

const json* find(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

double number_at(const json& v, const std::string& source, const std::string& what) {
  if (!v.is_number()) fail(source, what + " must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(source, what + " must be finite");
  return x;
}

// Refuses a key of `obj` that `known` does not list, naming it and where it is.
void refuse_unknown_keys(const json& obj, std::span<const std::string_view> known,
                         const std::string& source, const std::string& where) {
  for (const auto& [key, v] : obj.items()) {
    if (std::find(known.begin(), known.end(), key) != known.end()) continue;
    std::string list;
    for (std::string_view k : known) list += (list.empty() ? "" : ", ") + std::string(k);
    fail(source, "unknown key '" + key + "' in " + where + " (known: " + list + ")");
  }
}

constexpr std::string_view kTopLevelKeys[] = {"model",  "variant", "channels",
                                              "params", "stddev",  "fit"};
constexpr std::string_view kChannelKeys[] = {"name", "wavelength_nm"};
constexpr std::string_view kFitTypedKeys[] = {"loss",       "cost",      "rmse_y",  "samples",
                                              "iterations", "converged", "seconds", "warnings"};
// How to add one: see fit_extra_keys() in gonio/core/material.hpp.
constexpr std::string_view kFitExtraKeys[] = {
    "parameters",     "correlation", "goodness",        "reduced_chi_square", "fidelity",
    "variant",        "ns_mode",     "ns_range",        "max_theta_deg",      "robust",
    "sigma_weighted", "stddev_from", "excluded_samples"};

// A per-channel array of non-negative numbers.
std::vector<double> channel_array(const json& params, const char* key, std::size_t n,
                                  const std::string& source, bool required = true,
                                  double fallback = 0.0) {
  const json* v = find(params, key);
  const std::string what = std::string("params.") + key;
  if (!v) {
    if (required) fail(source, what + " is missing");
    return std::vector<double>(n, fallback);
  }
  if (!v->is_array()) fail(source, what + " must be an array with one number per channel");
  if (v->size() != n)
    fail(source, what + " has " + std::to_string(v->size()) + " value(s) for " + std::to_string(n) +
                     " channel(s)");
  std::vector<double> out;
  out.reserve(n);
  for (std::size_t c = 0; c < n; ++c) {
    const double x = number_at((*v)[c], source, what + "[" + std::to_string(c) + "]");
    if (x < 0) fail(source, what + "[" + std::to_string(c) + "] is negative (" + num(x) + ")");
    out.push_back(x);
  }
  return out;
}

// A number shared by all channels, or an array with one per channel; every value must be > 0.
std::vector<double> shared_or_channel(const json& params, const char* key, std::size_t n,
                                      const std::string& source) {
  const json* v = find(params, key);
  const std::string what = std::string("params.") + key;
  if (!v) fail(source, what + " is missing");
  std::vector<double> out;
  if (v->is_array()) {
    if (v->size() != n)
      fail(source, what + " has " + std::to_string(v->size()) + " value(s) for " +
                       std::to_string(n) + " channel(s)");
    for (std::size_t c = 0; c < n; ++c)
      out.push_back(number_at((*v)[c], source, what + "[" + std::to_string(c) + "]"));
  } else {
    out.push_back(number_at(*v, source, what));
  }
  for (double x : out)
    if (!(x > 0)) fail(source, what + " must be > 0 (got " + num(x) + ")");
  return out;
}

json shared_or_channel_json(const std::vector<double>& v) {
  return v.size() == 1 ? json(v[0]) : json(v);
}

std::vector<Channel> parse_channels(const json& j, const std::string& source) {
  const json* v = find(j, "channels");
  if (!v) fail(source, "'channels' is missing");
  if (!v->is_array() || v->empty()) fail(source, "'channels' must be a non-empty array");
  std::vector<Channel> out;
  std::set<std::string> seen;
  for (std::size_t k = 0; k < v->size(); ++k) {
    const json& c = (*v)[k];
    const std::string where = "channels[" + std::to_string(k) + "]";
    Channel ch;
    if (c.is_string()) {
      ch.name = c.get<std::string>();
    } else if (c.is_object()) {
      refuse_unknown_keys(c, kChannelKeys, source, where);
      const json* name = find(c, "name");
      if (!name || !name->is_string()) fail(source, where + ".name must be a string");
      ch.name = name->get<std::string>();
      if (const json* w = find(c, "wavelength_nm"); w && !w->is_null()) {
        const double nm = number_at(*w, source, where + ".wavelength_nm");
        if (!(nm > 0)) fail(source, where + ".wavelength_nm must be > 0");
        ch.wavelength_nm = nm;
      }
    } else {
      fail(source, where + " must be an object {\"name\": ..., \"wavelength_nm\": ...}");
    }
    if (ch.name.empty()) fail(source, where + " has an empty name");
    if (!seen.insert(ch.name).second) fail(source, "channel '" + ch.name + "' appears twice");
    out.push_back(std::move(ch));
  }
  return out;
}

FitInfo parse_fit(const json& f, const std::string& source) {
  if (!f.is_object()) fail(source, "'fit' must be an object");
  FitInfo info;
  for (const auto& [key, v] : f.items()) {
    const std::string what = "fit." + key;
    if (key == "loss") {
      if (!v.is_string()) fail(source, what + " must be a string");
      info.loss = v.get<std::string>();
    } else if (key == "cost" || key == "rmse_y" || key == "seconds") {
      const double x = number_at(v, source, what);
      (key == "cost" ? info.cost : key == "rmse_y" ? info.rmse_y : info.seconds) = x;
    } else if (key == "samples") {
      if (!v.is_number_unsigned()) fail(source, what + " must be a non-negative integer");
      info.samples = v.get<std::size_t>();
    } else if (key == "iterations") {
      if (!v.is_number_integer()) fail(source, what + " must be an integer");
      info.iterations = v.get<int>();
    } else if (key == "converged") {
      if (!v.is_boolean()) fail(source, what + " must be true or false");
      info.converged = v.get<bool>();
    } else if (key == "warnings") {
      if (!v.is_array()) fail(source, what + " must be an array of strings");
      for (const json& w : v) {
        if (!w.is_string()) fail(source, what + " must be an array of strings");
        info.warnings.push_back(w.get<std::string>());
      }
    } else if (std::find(std::begin(kFitExtraKeys), std::end(kFitExtraKeys), key) !=
               std::end(kFitExtraKeys)) {
      info.extra[key] = v;
    } else {
      std::string list;
      for (auto keys : {std::span<const std::string_view>(kFitTypedKeys),
                        std::span<const std::string_view>(kFitExtraKeys)})
        for (std::string_view k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      fail(source, "unknown key '" + key + "' in 'fit' (known: " + list + ")");
    }
  }
  return info;
}

// The keys a document of the model's form may hold in params and stddev.
std::vector<std::string_view> document_keys(const ReflectanceModel& m) {
  if (!m.document.keys.empty()) return {m.document.keys.begin(), m.document.keys.end()};
  std::vector<std::string_view> out;
  for (const ModelParam& p : m.params) out.push_back(p.name);
  return out;
}

// The default document form: every parameter under its name, a per-channel one as an array of
// one number per channel, a shared one as a number, each within its bounds.
ModelValues default_form_values(const MaterialDoc& doc, const ReflectanceModel& m) {
  const std::string source = "material";
  if (!doc.params.is_object()) fail(source, "'params' must be an object");
  const std::size_t n = doc.channels.size();
  if (n == 0) fail(source, "no channels");
  ModelValues v(m, n);
  std::size_t at = 0;
  for (const ModelParam& p : m.params) {
    const std::string what = "params." + std::string(p.name);
    const json* value = find(doc.params, std::string(p.name).c_str());
    if (!value) fail(source, what + " is missing");
    const std::size_t count = p.per_channel ? n : 1;
    if (p.per_channel && (!value->is_array() || value->size() != n))
      fail(source,
           what + " must be an array with one number per channel (" + std::to_string(n) + ")");
    for (std::size_t k = 0; k < count; ++k) {
      const std::string where = p.per_channel ? what + "[" + std::to_string(k) + "]" : what;
      const double x = number_at(p.per_channel ? (*value)[k] : *value, source, where);
      if (!(x >= p.lower && x <= p.upper))
        fail(source, where + " must be in [" + num(p.lower) + ", " + num(p.upper) + "] (got " +
                         num(x) + ")");
      v.values[at + k] = x;
    }
    at += count;
  }
  return v;
}

void default_form_write(const ModelValues& v, std::span<const double> sd, MaterialDoc& doc) {
  auto sd_json = [&](std::size_t i) { return std::isfinite(sd[i]) ? json(sd[i]) : json(); };
  for (const ModelParam& p : v.model->params) {
    const std::string key(p.name);
    if (!p.per_channel) {
      doc.params[key] = v.value(p.name);
      if (!sd.empty()) doc.stddev[key] = sd_json(v.index(p.name));
      continue;
    }
    doc.params[key] = v.per_channel(p.name);
    if (sd.empty()) continue;
    json a = json::array();
    for (std::size_t c = 0; c < v.channels; ++c) a.push_back(sd_json(v.index(p.name, c)));
    doc.stddev[key] = a;
  }
}

}  // namespace

std::string material_model_names() {
  std::vector<std::string_view> names;
  for (const ReflectanceModel* m : reflectance_models())
    if (std::find(names.begin(), names.end(), m->document_model()) == names.end())
      names.push_back(m->document_model());
  std::string out;
  for (std::string_view n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

std::vector<std::string_view> material_variants(std::string_view model) {
  std::vector<std::string_view> out;
  for (const ReflectanceModel* m : reflectance_models())
    if (m->document_model() == model && !m->document.variant.empty())
      out.push_back(m->document.variant);
  return out;
}

const ReflectanceModel* find_document_model(std::string_view model, std::string_view variant) {
  for (const ReflectanceModel* m : reflectance_models())
    if (m->document_model() == model && (variant.empty() || m->document.variant == variant))
      return m;
  return nullptr;
}

std::span<const std::string_view> fit_extra_keys() {
  return kFitExtraKeys;
}

MaterialDoc parse_material(const json& j, const std::string& source) {
  if (!j.is_object()) fail(source, "a material must be a JSON object");
  refuse_unknown_keys(j, kTopLevelKeys, source, "the material");
  MaterialDoc doc;
  const json* model = find(j, "model");
  if (!model) fail(source, "'model' is missing");
  if (!model->is_string()) fail(source, "'model' must be a string");
  doc.model = model->get<std::string>();
  const ReflectanceModel* entry = find_document_model(doc.model);
  if (!entry)
    fail(source, "unknown model '" + doc.model + "' (known: " + material_model_names() + ")");
  if (const json* v = find(j, "variant"); v && !v->is_null()) {
    if (!v->is_string()) fail(source, "'variant' must be a string");
    doc.variant = v->get<std::string>();
  }
  const std::vector<std::string_view> variants = material_variants(doc.model);
  if (!variants.empty()) {
    if (doc.variant.empty()) doc.variant = std::string(variants.front());
    entry = find_document_model(doc.model, doc.variant);
    if (!entry) {
      std::string list;
      for (std::string_view v : variants) list += (list.empty() ? "" : ", ") + std::string(v);
      fail(source, "unknown variant '" + doc.variant + "' of model '" + doc.model +
                       "' (known: " + list + ")");
    }
  } else if (!doc.variant.empty()) {
    fail(source, "model '" + doc.model + "' has no variant (got '" + doc.variant + "')");
  }
  doc.channels = parse_channels(j, source);
  const json* params = find(j, "params");
  if (!params) fail(source, "'params' is missing");
  if (!params->is_object()) fail(source, "'params' must be an object");
  const std::vector<std::string_view> keys = document_keys(*entry);
  refuse_unknown_keys(*params, keys, source, "'params' of model '" + doc.model + "'");
  doc.params = *params;
  if (const json* s = find(j, "stddev"); s && !s->is_null()) {
    if (!s->is_object()) fail(source, "'stddev' must be an object");
    refuse_unknown_keys(*s, keys, source, "'stddev' of model '" + doc.model + "'");
    doc.stddev = *s;
  }
  if (const json* f = find(j, "fit"); f && !f->is_null()) doc.fit = parse_fit(*f, source);
  // Typed validation with the file named in the message.
  try {
    (void)make_brdf(doc);
  } catch (const Error& e) {
    const std::string msg = e.what();
    // Messages from the typed views start with "material: "; name the file instead.
    const std::string prefix = "material: ";
    fail(source, msg.rfind(prefix, 0) == 0 ? msg.substr(prefix.size()) : msg);
  }
  return doc;
}

MaterialDoc read_material(const std::filesystem::path& path) {
  const json j = read_json_file(path, "material file");
  return parse_material(j, path.string());
}

json to_json(const MaterialDoc& doc) {
  json j = json::object();
  j["model"] = doc.model;
  if (!doc.variant.empty()) j["variant"] = doc.variant;
  json chans = json::array();
  for (const Channel& c : doc.channels) {
    json cj = {{"name", c.name}};
    if (c.wavelength_nm) cj["wavelength_nm"] = *c.wavelength_nm;
    chans.push_back(cj);
  }
  j["channels"] = chans;
  j["params"] = doc.params;
  if (!doc.stddev.is_null()) j["stddev"] = doc.stddev;
  if (doc.fit) {
    const FitInfo& f = *doc.fit;
    json fj = f.extra.is_object() ? f.extra : json::object();
    fj["loss"] = f.loss;
    fj["cost"] = f.cost;
    fj["rmse_y"] = f.rmse_y;
    fj["samples"] = f.samples;
    fj["iterations"] = f.iterations;
    fj["converged"] = f.converged;
    fj["seconds"] = f.seconds;
    fj["warnings"] = f.warnings;
    j["fit"] = fj;
  }
  return j;
}

void write_material(const std::filesystem::path& path, const MaterialDoc& doc) {
  write_output_file(path, to_json(doc).dump(2) + "\n");
}

PhongModel phong_from_material(const MaterialDoc& doc) {
  const std::string source = "material";
  if (doc.model != "phong") fail(source, "model is '" + doc.model + "', not phong");
  if (!doc.params.is_object()) fail(source, "'params' must be an object");
  const std::size_t n = doc.channels.size();
  if (n == 0) fail(source, "no channels");
  PhongModel m;
  try {
    m.variant = parse_phong_variant(doc.variant.empty() ? "classic" : doc.variant);
  } catch (const Error& e) {
    fail(source, e.what());
  }
  m.ka = channel_array(doc.params, "ka", n, source);
  m.kd = channel_array(doc.params, "kd", n, source);
  m.ks = channel_array(doc.params, "ks", n, source);
  m.ns = shared_or_channel(doc.params, "ns", n, source);
  m.validate();
  return m;
}

MaterialDoc material_from_phong(const PhongModel& model, const std::vector<Channel>& channels) {
  model.validate();
  if (channels.size() != model.channels())
    throw Error("Phong model has " + std::to_string(model.channels()) + " channel(s) but " +
                std::to_string(channels.size()) + " channel description(s)");
  MaterialDoc doc;
  doc.model = "phong";
  doc.variant = to_string(model.variant);
  doc.channels = channels;
  doc.params = {{"ka", model.ka},
                {"kd", model.kd},
                {"ks", model.ks},
                {"ns", shared_or_channel_json(model.ns)}};
  return doc;
}

GgxModel ggx_from_material(const MaterialDoc& doc) {
  const std::string source = "material";
  if (doc.model != "ggx") fail(source, "model is '" + doc.model + "', not ggx");
  if (!doc.params.is_object()) fail(source, "'params' must be an object");
  const std::size_t n = doc.channels.size();
  if (n == 0) fail(source, "no channels");
  GgxModel m;
  m.kd = channel_array(doc.params, "kd", n, source);
  m.ks = channel_array(doc.params, "ks", n, source, false, 1.0);
  m.alpha = shared_or_channel(doc.params, "alpha", n, source);
  const json* f0 = find(doc.params, "f0");
  const json* eta = find(doc.params, "eta");
  if (f0 && eta) fail(source, "params.f0 and params.eta are exclusive (Schlick or dielectric)");
  if (eta) {
    m.fresnel = FresnelKind::Dielectric;
    m.eta = number_at(*eta, source, "params.eta");
    if (!(m.eta > 0)) fail(source, "params.eta must be > 0");
  } else {
    m.fresnel = FresnelKind::Schlick;
    m.f0 = channel_array(doc.params, "f0", n, source, false, 1.0);
    for (std::size_t c = 0; c < n; ++c)
      if (m.f0[c] > 1) fail(source, "params.f0[" + std::to_string(c) + "] is above 1");
  }
  m.validate();
  return m;
}

MaterialDoc material_from_ggx(const GgxModel& model, const std::vector<Channel>& channels) {
  model.validate();
  if (channels.size() != model.channels())
    throw Error("GGX model has " + std::to_string(model.channels()) + " channel(s) but " +
                std::to_string(channels.size()) + " channel description(s)");
  MaterialDoc doc;
  doc.model = "ggx";
  doc.channels = channels;
  doc.params = {{"kd", model.kd}, {"ks", model.ks}, {"alpha", shared_or_channel_json(model.alpha)}};
  if (model.fresnel == FresnelKind::Dielectric)
    doc.params["eta"] = model.eta;
  else
    doc.params["f0"] = model.f0;
  return doc;
}

std::optional<ModelValues> model_values(const MaterialDoc& doc) {
  const ReflectanceModel* m = find_document_model(doc.model, doc.variant);
  if (!m)
    throw Error("material: unknown model '" + doc.model + "' (known: " + material_model_names() +
                ")");
  if (!m->document.values) return default_form_values(doc, *m);
  ModelValues v;
  if (!m->document.values(doc, v)) return std::nullopt;
  return v;
}

MaterialDoc material_from_values(const ModelValues& values, const std::vector<Channel>& channels,
                                 std::span<const double> stddev) {
  values.validate();
  if (channels.size() != values.channels)
    throw Error("model " + std::string(values.model->name) + " has " +
                std::to_string(values.channels) + " channel(s) but " +
                std::to_string(channels.size()) + " channel description(s)");
  if (!stddev.empty() && stddev.size() != values.size())
    throw Error("model " + std::string(values.model->name) + ": " + std::to_string(stddev.size()) +
                " standard deviation(s) for " + std::to_string(values.size()) + " values");
  MaterialDoc doc;
  doc.model = std::string(values.model->document_model());
  doc.variant = std::string(values.model->document.variant);
  doc.channels = channels;
  doc.params = json::object();
  if (!stddev.empty()) doc.stddev = json::object();
  (values.model->document.write ? values.model->document.write : default_form_write)(values, stddev,
                                                                                     doc);
  return doc;
}

BrdfPtr make_brdf(const MaterialDoc& doc) {
  const ReflectanceModel* m = find_document_model(doc.model, doc.variant);
  if (!m)
    throw Error("no analytic BRDF for model '" + doc.model + "' (known: " + material_model_names() +
                ")");
  if (m->document.brdf) return m->document.brdf(doc);
  return std::make_shared<ModelBrdf>(default_form_values(doc, *m), doc.channels);
}

}  // namespace gonio
