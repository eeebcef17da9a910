// Private to the export writers (src/output/export/*.cpp): the writer of every format, as named
// in the format table of src/output/export.cpp, and the pieces they share: number formatting,
// the Phong and GGX targets that the model conversions (conversion.hpp) fit, and the dielectric
// relations between f0 and the index of refraction.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/ggx.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/output/conversion.hpp"
#include "gonio/output/export.hpp"

namespace gonio::output::exporters {

// --- the writers (one file each) -------------------------------------------------------------
// Each writes `doc` to `out` and records in `rep` the files written, the conversion and its notes.

void write_mtl(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
               ExportReport& rep);
void write_mitsuba(const MaterialDoc& doc, const std::filesystem::path& out,
                   const ExportOptions& opts, ExportReport& rep);
void write_mitsuba3(const MaterialDoc& doc, const std::filesystem::path& out,
                    const ExportOptions& opts, ExportReport& rep);
void write_pbrt(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
                ExportReport& rep);
void write_gltf(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
                ExportReport& rep);
void write_brdf_explorer(const MaterialDoc& doc, const std::filesystem::path& out,
                         const ExportOptions& opts, ExportReport& rep);
void write_merl(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
                ExportReport& rep);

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

// The source as a Phong model of one variant with one shared exponent.
struct PhongTarget {
  PhongModel model;
  ConversionReport conversion;
};
// Exact when the source already is such a model, fitted otherwise; what was approximated is
// appended to `notes`.
PhongTarget phong_target(const MaterialDoc& doc, PhongVariant variant, const ExportOptions& opts,
                         std::vector<std::string>& notes);

// The source as Lambert + GGX with a Schlick f0 and one roughness, in R, G, B.
struct GgxTarget {
  std::array<double, 3> kd, f0;
  double alpha = 0.1;
  ConversionReport conversion;
};
GgxTarget ggx_target(const MaterialDoc& doc, const ExportOptions& opts);

// Below this diffuse albedo a GGX target is written as a conductor.
inline constexpr double kMetalKd = 0.01;
bool metal_like(const GgxTarget& t);

}  // namespace gonio::output::exporters
