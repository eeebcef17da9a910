// Material and fit JSON (docs/conventions.md): one envelope for simulated ground truths, fit
// output and export input, for every model of the reflectance model table (gonio/core/models.hpp):
// each model's document form says how a document holds it. Phong and GGX have typed accessors.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/models.hpp"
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

// The models a material document can name ("model"), one per document form of the reflectance
// model table (reflectance_models()), in its order: "phong, blinn-phong, ggx, gltf, ...". How to
// add one: a row in that table (gonio/core/models.hpp); parse_material (which refuses other
// keys), make_brdf, and the command line's lists and help follow from it.
std::string material_model_names();
// The variants a document of `model` may name, the default first ("classic, normalized" for
// phong); empty for a model without variants or not in the table.
std::vector<std::string_view> material_variants(std::string_view model);
// The row of the model table that a document's "model" and "variant" name (an empty variant: the
// default), or nullptr.
const ReflectanceModel* find_document_model(std::string_view model, std::string_view variant = "");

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

// The model's values a document holds (for phong and ggx documents only where the family's model
// expresses them exactly: one ns, ks 1 and Schlick f0 for ggx), or nullopt. Throws Error for a
// document that does not validate.
std::optional<ModelValues> model_values(const MaterialDoc& doc);
// The document of a model's values (in the model's document form), with their standard deviations
// (global layout of `values`; infinite ones written as null) when `stddev` is not empty.
MaterialDoc material_from_values(const ModelValues& values, const std::vector<Channel>& channels,
                                 std::span<const double> stddev = {});

// The Brdf of a document of any model of the table: the one function every reader of material
// files (render, plot, report, export, the simulator, the Python module) evaluates them through.
BrdfPtr make_brdf(const MaterialDoc& doc);

}  // namespace gonio
