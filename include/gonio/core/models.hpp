// The reflectance models gonio knows: each renderer's own model (glTF 2.0 metallic-roughness,
// Mitsuba 3, pbrt-v4, what MTL consumers render) and the textbook ones (Phong classic and
// normalized, Blinn-Phong, Lambert + GGX), each with named, bounded parameters, its value, exact
// derivatives and the form a material document (gonio/core/material.hpp) holds it in. The fit
// layer fits them (gonio/fit/model_fit.hpp); every reader of a material file evaluates them
// through make_brdf. docs/models.md gives every formula and its source. The models are one table
// (reflectance_models(), src/core/models/models.cpp); each model is one file beside its siblings
// in src/core/models/.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"

namespace gonio {

struct MaterialDoc;  // gonio/core/material.hpp
struct ModelValues;

// The cosines a model of an isotropic BRDF needs for one direction pair (local frame, N = +z):
// cos_i = N.wi, cos_o = N.wo, cos_h = N.h and cos_d = wi.h with h = normalize(wi + wo), and
// cos_r = wo.R with R = 2 (N.wi) N - wi the mirror direction of wi.
struct PairGeometry {
  double cos_i = 1, cos_o = 1, cos_h = 1, cos_d = 1, cos_r = 1;
  static PairGeometry from(const Vec3& wi, const Vec3& wo);
};

// One parameter of a model: per channel (a colour) or shared by all channels (a shape).
struct ModelParam {
  std::string_view name;
  bool per_channel = false;
  double lower = 0, upper = 1;  // the fit keeps it within [lower, upper]
  double start = 0;             // where a per-channel parameter starts
  std::string_view meaning;
};

// How a material document holds a model: by default under the model's name, its parameters as
// "params" (a per-channel one as an array, a shared one as a number) and their uncertainties as
// "stddev"; phong's and ggx's documents have a form of their own, which holds more than the
// family's model (an ns per channel, a dielectric eta).
struct DocumentForm {
  std::string_view model;    // the document's "model"; empty: the model's name
  std::string_view variant;  // the document's "variant", or empty for none
  // The keys "params" (and "stddev") may hold; empty: the model's parameter names.
  std::span<const std::string_view> keys;
  // The Brdf of a document of this form; validates it (throws Error). nullptr: the ModelBrdf of
  // the document's values.
  BrdfPtr (*brdf)(const MaterialDoc& doc) = nullptr;
  // The model's values a document of this form holds; false when it holds a material the model
  // cannot express exactly (phong with an ns per channel). nullptr: the default form.
  bool (*values)(const MaterialDoc& doc, ModelValues& out) = nullptr;
  // Writes doc.params and doc.stddev for `values` (stddev in their global layout, or empty).
  // nullptr: the default form.
  void (*write)(const ModelValues& values, std::span<const double> stddev,
                MaterialDoc& doc) = nullptr;
};

// One row of the model table. A model's "local" parameter vector (one channel) holds its
// parameters in table order, per-channel ones at that channel's value. Its value is the
// cosine-weighted reflectance y = pi f_r cos_i of docs/conventions.md.
struct ReflectanceModel {
  std::string_view name;         // `gonio fit --model NAME`
  std::string_view description;  // one line
  std::string_view formula;      // f_r in one line, for files' comments and help
  std::span<const ModelParam> params;
  // y of one channel at `local`; zero below the horizon.
  double (*value)(const double* local, const PairGeometry& g);
  // y and dy/dlocal (exact, by forward-mode differentiation of the same expression).
  double (*gradient)(const double* local, const PairGeometry& g, double* grad);
  // Starting points of the initialisation: whole local vectors (the per-channel entries are
  // refined per channel, the shared ones held) whose best is refined on all parameters.
  std::vector<std::vector<double>> (*starts)();
  DocumentForm document;
  // The document's "model": document.model, or the model's name.
  std::string_view document_model() const { return document.model.empty() ? name : document.model; }
};

// Every model, in the order the command line lists them. How to add one: a file in
// src/core/models/ defining its parameters, its formula as a template on the number type and its
// starting points (see any sibling), and a line in kModels (src/core/models/models.cpp);
// `gonio fit --model`, `--fix`, material files of the model (parse_material, make_brdf) and the
// exports that name it follow from the table.
std::span<const ReflectanceModel* const> reflectance_models();
// The model named `name`, or nullptr.
const ReflectanceModel* find_reflectance_model(std::string_view name);
// "phong, phong-normalized, ...".
std::string reflectance_model_names();

// A model with its parameter values for C channels: the small value type that the fitter
// returns, the exporters write and the renderer evaluates.
struct ModelValues {
  const ReflectanceModel* model = nullptr;
  std::size_t channels = 0;
  // Global layout: each parameter in table order, C values when per channel, else one.
  std::vector<double> values;

  ModelValues() = default;
  // Every parameter at its start value (shared ones at the midpoint of the first start).
  ModelValues(const ReflectanceModel& m, std::size_t channel_count);

  std::size_t size() const { return values.size(); }
  // Index of parameter `name` (of channel c when per channel) in `values`; throws
  // InvalidOption (field "fixed") for a name the model does not have.
  std::size_t index(std::string_view name, std::size_t c = 0) const;
  double value(std::string_view name, std::size_t c = 0) const { return values[index(name, c)]; }
  std::vector<double> per_channel(std::string_view name) const;
  // The local vector of channel c.
  std::vector<double> local(std::size_t c) const;
  // "base_color[R]" style names of the global layout.
  std::vector<std::string> names(const std::vector<Channel>& ch) const;
  double y(const PairGeometry& g, std::size_t c) const;
  // f_r in 1/sr for every channel (zero below the horizon).
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const;
  // Throws InvalidOption (field "values") when a value is outside its bounds or not finite.
  void validate() const;
};

// A fitted model as a material for the renderer, the simulator and comparisons.
class ModelBrdf final : public Brdf {
 public:
  ModelBrdf(ModelValues values, std::vector<Channel> channels);
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    values_.eval(wi, wo, fr);
  }
  std::string name() const override { return std::string(values_.model->name); }
  const ModelValues& values() const { return values_; }

 private:
  ModelValues values_;
  std::vector<Channel> channels_;
};

}  // namespace gonio
