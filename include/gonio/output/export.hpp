// Exporting a fitted (or any analytic) material to renderers: Wavefront MTL (+ sphere OBJ),
// Mitsuba 0.6 phong, Mitsuba 3 roughplastic / roughconductor, pbrt-v4 coateddiffuse / conductor,
// glTF 2.0 (metallic-roughness + KHR_materials_specular / KHR_materials_ior), Disney BRDF
// Explorer .brdf, and a tabulated MERL .binary. Each renderer format fits the renderer's own
// model (fit/models.hpp) to what is exported: measured data directly (export_data), or a
// material document sampled over the hemisphere (a conversion, export_material); the fidelity E
// of the result (fit/model_fit.hpp) is recorded in the file and in the report.
//
// The formats are one table (export_formats(), defined in src/output/export.cpp): their names,
// extensions, descriptions and writers, from which every name, list and message is derived.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/material.hpp"
#include "gonio/output/conversion.hpp"

namespace gonio::output {

enum class ExportFormat { Mtl, Mitsuba, Mitsuba3, Pbrt, Gltf, BrdfExplorer, Merl };

// How many formats there are: Merl is the last enumerator.
inline constexpr std::size_t kExportFormatCount = static_cast<std::size_t>(ExportFormat::Merl) + 1;

// Every format, in the order of the enumeration (and of the format table).
inline constexpr std::array<ExportFormat, kExportFormatCount> kAllExportFormats = [] {
  std::array<ExportFormat, kExportFormatCount> all{};
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<ExportFormat>(i);
  return all;
}();

// What is exported: a material document (a FIT.json or a simulated truth) or measured data.
struct ExportSource {
  const MaterialDoc* material = nullptr;
  const SampleSet* data = nullptr;
  std::string name;  // the data's file name (for comments), or empty
  const std::vector<Channel>& channels() const;
};

struct ExportOptions {
  // mtl only: also write a UV-sphere OBJ here that uses the material (mtllib + usemtl).
  std::optional<std::filesystem::path> obj;
  // The material's name in the output: non-empty, without white space, quotes or <, >, &.
  std::string material_name = "gonio_material";
  ConversionOptions conversion;
  int threads = 0;  // for the fit; 0: all cores

  // Throws InvalidOption naming the field out of its domain when writing `format`:
  // material_name (every format), obj (mtl only).
  void validate(ExportFormat format) const;
};

struct ExportReport {
  ExportFormat format = ExportFormat::Mtl;
  std::vector<std::filesystem::path> files;  // every file written
  std::optional<ConversionReport> conversion;
  std::vector<std::string> notes;  // what was approximated or dropped
  nlohmann::json to_json() const;
};

// A format's writer: writes `doc` to `out` (options already validated) and records the files
// written, the conversion and its notes in the report.
using ExportWriter = void (*)(const ExportSource& source, const std::filesystem::path& out,
                              const ExportOptions& opts, ExportReport& report);

// One row of the format table.
struct ExportFormatInfo {
  ExportFormat format;
  std::string_view name;              // as parse_export_format takes it and to_string gives it
  std::string_view extension;         // the usual file extension, with the dot
  std::string_view other_extensions;  // further extensions it writes (space-separated), or ""
  std::string_view description;       // one line: the target and what it holds
  std::string_view model;             // the reflectance model written
  std::string_view fit_model;         // the fit model (fit/models.hpp) it fits, or "" for none
  ExportWriter write;
};

// The format table, in the order of the enumeration.
std::span<const ExportFormatInfo> export_formats();
const ExportFormatInfo& export_format_info(ExportFormat f);
// The format names joined by `separator`: "mtl, mitsuba, mitsuba3, ...".
std::string export_format_names(std::string_view separator = ", ");

// A format by its name; InvalidOption on field "format" for any other name, listing the names.
ExportFormat parse_export_format(std::string_view name);
std::string to_string(ExportFormat f);
// The usual file extension, with the dot: ".mtl", ".xml", ".xml", ".pbrt", ".gltf", ".brdf",
// ".binary".
std::string default_extension(ExportFormat f);
// A default file name for the format, distinct for every format so that all of them can be
// written into one folder: stem + extension where the extension is the format's own
// ("material.mtl", "material.gltf"), stem-format + extension where formats share one
// ("material-mitsuba.xml", "material-mitsuba3.xml").
std::string default_file_name(ExportFormat f, std::string_view stem = "material");

// Writes `doc` in `format` to `out` (for gltf, a ".glb" extension selects the binary container).
// Throws InvalidOption for options the format cannot take (ExportOptions::validate), Error
// naming the file for I/O failures and for materials the target cannot hold.
ExportReport export_material(const MaterialDoc& doc, ExportFormat format,
                             const std::filesystem::path& out, const ExportOptions& opts = {});
// Fits the format's model to measured data and writes it; `name` (the data's file name) goes
// into the file's comments. Throws Error for data without usable samples (nothing is written),
// and for the merl format (a sample file format: the data itself is what a MERL table holds).
ExportReport export_data(const SampleSet& data, std::string_view name, ExportFormat format,
                         const std::filesystem::path& out, const ExportOptions& opts = {});

// The three colour components of a per-channel quantity: channels named R, G, B are taken by
// name, one channel is repeated, three unnamed channels are taken in order. Throws Error
// otherwise.
std::array<double, 3> to_rgb(const std::vector<double>& values, const std::vector<Channel>& ch);

}  // namespace gonio::output
