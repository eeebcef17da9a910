// Material and fit JSON (docs/conventions.md): one envelope for simulated ground truths, fit
// output and export input. Phong has typed accessors; other models keep their params as JSON.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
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
  nlohmann::json extra = nlohmann::json::object();  // other top-level keys, kept on round trips
};

// Parses and validates; `source` names the file in error messages. Errors: unknown model, wrong
// channel count, negative coefficient, ns <= 0, missing or mistyped fields.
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

// A Brdf for any analytic model the document can describe (phong, ggx).
BrdfPtr make_brdf(const MaterialDoc& doc);

}  // namespace gonio
