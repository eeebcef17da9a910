// The model family the fitter fits besides its dedicated Phong fitter: each renderer's own
// reflectance model (glTF 2.0 metallic-roughness, Mitsuba 3, pbrt-v4, what MTL consumers render)
// and the textbook ones (Phong classic and normalized, Blinn-Phong, Lambert + GGX), each with
// named, bounded parameters, its value and exact derivatives. docs/models.md gives every formula
// and its source. The models are one table (fit_models(), src/fit/models/models.cpp); each model
// is one file beside its siblings in src/fit/models/.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"

namespace gonio::fit {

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

// One row of the model table. A model's "local" parameter vector (one channel) holds its
// parameters in table order, per-channel ones at that channel's value. Its value is the
// cosine-weighted reflectance y = pi f_r cos_i of docs/conventions.md.
struct FitModel {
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
};

// Every model, in the order the command line lists them. How to add one: a file in
// src/fit/models/ defining its parameters, its formula as a template on the number type and its
// starting points (see any sibling), and a line in kFitModels (src/fit/models/models.cpp);
// `gonio fit --model`, `--fix` and the exports that name it follow from the table.
std::span<const FitModel* const> fit_models();
// The model named `name`, or nullptr.
const FitModel* find_fit_model(std::string_view name);
// "phong, phong-normalized, ...".
std::string fit_model_names();

// A model with its parameter values for C channels: the small value type that the fitter
// returns, the exporters write and the renderer evaluates.
struct ModelValues {
  const FitModel* model = nullptr;
  std::size_t channels = 0;
  // Global layout: each parameter in table order, C values when per channel, else one.
  std::vector<double> values;

  ModelValues() = default;
  // Every parameter at its start value (shared ones at the midpoint of the first start).
  ModelValues(const FitModel& m, std::size_t channel_count);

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

}  // namespace gonio::fit
