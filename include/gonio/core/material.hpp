// Material and fit JSON (docs/conventions.md): one envelope for simulated ground truths, fit
// output and export input. Phong has typed accessors; other models keep their params as JSON.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/core/samples.hpp"

namespace gonio {

// The "fit" block of a fit result.
struct FitInfo {
  std::string loss = "linear";
  double cost = 0;
  double rmse_y = 0;
  std::size_t samples = 0;
  int iterations = 0;
  bool converged = false;
  double seconds = 0;
  std::vector<std::string> warnings;
  nlohmann::json extra = nlohmann::json::object();  // further keys, written into the block as-is
};

struct MaterialDoc {
  std::string model;    // "phong", "ggx", ...
  std::string variant;  // "classic" / "normalized" for phong; empty otherwise
  std::vector<Channel> channels;
  nlohmann::json params = nlohmann::json::object();
  nlohmann::json stddev;  // null unless a fit wrote it
  std::optional<FitInfo> fit;
};

// One analytic model a material JSON can name ("model"). How to add one: its typed view
// (X_from_material / material_from_X) and its Brdf, then a line in kMaterialModels
// (src/core/material.cpp) with its variants and the keys of its params; parse_material (which
// refuses other keys), make_brdf, and the command line's lists and help follow from the table.
struct MaterialModel {
  std::string_view name;
  std::span<const std::string_view> variants;  // the "variant"s, the default first; empty: none
  std::span<const std::string_view> params;    // the keys "params" (and "stddev") may hold
  std::string_view description;
  BrdfPtr (*make_brdf)(const MaterialDoc& doc);  // validates doc; throws Error
  bool fittable;                                 // fit_phong fits it (`gonio fit --model`)
};
std::span<const MaterialModel> material_models();
// The model named `name`, or nullptr.
const MaterialModel* find_material_model(std::string_view name);
// "phong, ggx"; with fittable_only only the models the fitter fits.
std::string material_model_names(bool fittable_only = false);

// The keys a fit block ("fit") may hold besides the typed ones of FitInfo: those the fitter
// writes into FitInfo::extra. How to add one: a line in kFitExtraKeys (src/core/material.cpp)
// when the fitter writes a new key, or its FIT.json no longer reads back.
std::span<const std::string_view> fit_extra_keys();

// Parses and validates; `source` names the file in error messages. Errors: unknown model, wrong
// channel count, negative coefficient, ns <= 0, missing or mistyped fields, and keys the format
// does not know (at the top, in params, stddev, channels and the fit block), named with the file.
MaterialDoc parse_material(const nlohmann::json& j, const std::string& source);
MaterialDoc read_material(const std::filesystem::path& path);
nlohmann::json to_json(const MaterialDoc& doc);
// Writes pretty-printed JSON; throws Error naming the path on failure.
void write_material(const std::filesystem::path& path, const MaterialDoc& doc);

// Phong <-> document.
PhongModel phong_from_material(const MaterialDoc& doc);
MaterialDoc material_from_phong(const PhongModel& model, const std::vector<Channel>& channels);

// GGX <-> document (params kd[], ks[], alpha (number or array), and f0[] or eta).
GgxModel ggx_from_material(const MaterialDoc& doc);
MaterialDoc material_from_ggx(const GgxModel& model, const std::vector<Channel>& channels);

// A Brdf for any analytic model of the table (material_models()).
BrdfPtr make_brdf(const MaterialDoc& doc);

}  // namespace gonio
