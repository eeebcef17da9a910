// Private to the export writers (src/output/export/*.cpp): the writer of every format, as named
// in the format table of src/output/export.cpp, and the pieces they share: number formatting,
// the dielectric relations between f0 and the index of refraction, and the target: the
// renderer's own model fitted (by the fit layer) to the data or to a source material.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/ggx.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/models.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/output/conversion.hpp"
#include "gonio/output/export.hpp"

namespace gonio::output::exporters {

// --- the writers (one file each) -------------------------------------------------------------
// Each writes the source to `out` and records in `rep` the files written, the conversion and its
// notes.

void write_mtl(const ExportSource& src, const std::filesystem::path& out, const ExportOptions& opts,
               ExportReport& rep);
void write_mitsuba(const ExportSource& src, const std::filesystem::path& out,
                   const ExportOptions& opts, ExportReport& rep);
void write_mitsuba3(const ExportSource& src, const std::filesystem::path& out,
                    const ExportOptions& opts, ExportReport& rep);
void write_pbrt(const ExportSource& src, const std::filesystem::path& out,
                const ExportOptions& opts, ExportReport& rep);
void write_gltf(const ExportSource& src, const std::filesystem::path& out,
                const ExportOptions& opts, ExportReport& rep);
void write_brdf_explorer(const ExportSource& src, const std::filesystem::path& out,
                         const ExportOptions& opts, ExportReport& rep);
void write_merl(const ExportSource& src, const std::filesystem::path& out,
                const ExportOptions& opts, ExportReport& rep);

// --- shared pieces (common.cpp) ---------------------------------------------------------------

// `v` with `digits` significant digits, as the exports print numbers.
std::string num(double v, int digits = 6);
// "r g b" with `sep` between the components.
std::string rgb_text(const std::array<double, 3>& c, const char* sep = " ");
double mean3(const std::array<double, 3>& c);

// Relative index of a dielectric with normal-incidence reflectance f0 (clamped to a usable
// range), and back.
double eta_from_f0(double f0);
double f0_from_eta(double eta);

// Where the source is a Phong model, its parameters; otherwise nullptr.
const PhongBrdf* as_phong(const BrdfPtr& b);
// "model variant" of the document, as the conversion reports name their source.
std::string describe_source(const MaterialDoc& doc);

// The renderer's own model fitted to what is exported: the measured data itself, or (from a
// FIT.json) the source material sampled uniformly in solid angle, which is a conversion.
struct Target {
  ModelValues values;
  std::vector<Channel> channels;
  ConversionReport conversion;  // what was fitted to what, and its fidelity E
  std::array<double, 3> rgb(std::string_view param) const;
  double value(std::string_view param) const { return values.value(param); }
};
// Fits `model` (a name of reflectance_models()) to the source. From a material document that
// already is that model (a phong document for phong / phong-normalized) the values are copied.
Target fit_target(const ExportSource& src, std::string_view model, const ExportOptions& opts,
                  std::vector<std::string>& notes);

}  // namespace gonio::output::exporters
