// Fitting any reflectance model (gonio/core/models.hpp) to BRDF samples, and the fidelity E of a
// model against measured data: the measure every export reports (docs/models.md):
//   E = sqrt( sum (cbrt(cos_i f_model) - cbrt(cos_i f_data))^2 / sum cbrt(cos_i f_data)^2 )
// over direction pairs uniform in solid angle with both polar angles at most 80 degrees, summed
// over pairs and channels. Measured samples are weighted towards uniform solid angle by the
// measure of the cell of a half/difference grid they fall in (solid_angle_weights).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/material.hpp"
#include "gonio/core/models.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::fit {

// A parameter held at a value: every channel of a per-channel parameter.
struct FixedParam {
  std::string name;
  double value = 0;
};
// "NAME=VALUE"; throws InvalidOption (field "fixed") otherwise.
FixedParam parse_fixed(std::string_view text);

struct ModelFitOptions {
  std::string model = "ggx";  // a name of reflectance_models()
  // "cbrt": r = cbrt(y_model) - cbrt(y), the fidelity measure itself (the default);
  // "linear": r = y_model - y.
  std::string loss = "cbrt";
  double max_theta_deg = 80;  // samples with theta_i or theta_o above this are not used
  bool solid_angle = true;    // weight the samples towards uniform solid angle
  std::vector<FixedParam> fixed;
  int threads = 0;  // 0: all cores
  int max_iterations = 100;
  // The search and the refinement use a stratified subsample of at most this many samples (the
  // fidelity is computed on the fidelity pairs below); 0: all of those.
  std::size_t fit_samples = 32768;
  // E (and everything the fit uses) is computed on at most this many of the usable samples,
  // stratified, weighted towards uniform solid angle by the cells of all samples: on a MERL table
  // every fourth cell or so, so that an export costs about the same on any size of data and E is
  // within a fraction of a percent of E on every sample. 0: every usable sample.
  std::size_t fidelity_pairs = 262144;
  bool print_warnings = false;  // also write each warning to stderr

  // Throws InvalidOption naming the field out of its domain: model (unknown), loss, max_theta_deg
  // (in (0, 90]), fixed (unknown parameter or a value outside its bounds), max_iterations (> 0).
  void validate() const;
};

struct ModelFitResult {
  ModelValues model;
  std::vector<Channel> channels;
  std::vector<std::string> parameter_names;  // global layout of ModelValues
  std::vector<double> stddev;                // 0 for fixed parameters, infinity if undetermined
  std::vector<bool> fixed;
  std::vector<std::vector<double>> correlation;
  double fidelity = 0;             // E over the fidelity pairs (ModelFitOptions::fidelity_pairs)
  std::size_t fidelity_pairs = 0;  // how many pairs E was computed on
  FitInfo info;  // cost (of the subsample searched), samples, iterations, warnings, ...
};

// Fits opts.model. Throws InvalidOption for bad options, Error for data without usable samples.
ModelFitResult fit_model(const SampleSet& data, const ModelFitOptions& opts);

// E of `model` against `data` (see the top of this file). Throws Error without usable samples.
double fidelity(const SampleSet& data, const ModelValues& model, double max_theta_deg = 80,
                bool solid_angle = true, int threads = 0);

// What E is, in one line, for files and reports.
inline constexpr std::string_view kFidelityMeasure =
    "E = sqrt(sum (cbrt(cos_i f_model) - cbrt(cos_i f_data))^2 / sum cbrt(cos_i f_data)^2) over "
    "direction pairs uniform in solid angle with both polar angles at most max_theta_deg";
// The "fidelity" block a FIT.json's fit block and every export's report and extras hold:
// {"E": e, "max_theta_deg": ..., "pairs": ..., "measure": kFidelityMeasure}.
nlohmann::json fidelity_json(double e, double max_theta_deg, std::size_t pairs);

// Per sample, the solid angle (in pairs of directions) that the sample stands for: the measure of
// its cell on a MERL-like half/difference grid (coarser for sparse data) divided by the number of
// samples in the cell, scaled to mean 1. On a MERL table each cell's own measure.
std::vector<double> solid_angle_weights(const SampleSet& data);

// Whether a Phong fit's ambient term takes what is diffuse reflection: ka above half of kd in
// the channel sum (a constant ka mimics the rise towards grazing angles of real materials).
bool ambient_takes_diffuse(const std::vector<double>& ka, const std::vector<double>& kd);

// FIT.json: the fitted values in the model's document form (material_from_values; a phong or
// ggx fit as a phong or ggx document), so that every reader of material files reads it back;
// fidelity and the held parameters in the fit block.
MaterialDoc to_material(const ModelFitResult& result);

// A readable table of the parameters, uncertainties, E and warnings.
std::string format_fit_table(const ModelFitResult& result);

}  // namespace gonio::fit
