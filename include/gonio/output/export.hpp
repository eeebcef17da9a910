// Exporting a fitted (or any analytic) material to renderers: Wavefront MTL (+ sphere OBJ),
// Mitsuba 0.6 phong, Mitsuba 3 roughplastic / roughconductor, pbrt-v4 coateddiffuse / conductor,
// glTF 2.0 (metallic-roughness + KHR_materials_specular / KHR_materials_ior), Disney BRDF
// Explorer .brdf, and a tabulated MERL .binary. Conversions between models are fitted over the
// hemisphere (conversion.hpp) and their error is recorded in the output.
#pragma once

#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/material.hpp"
#include "gonio/output/conversion.hpp"

namespace gonio::output {

enum class ExportFormat { Mtl, Mitsuba, Mitsuba3, Pbrt, Gltf, BrdfExplorer, Merl };

inline constexpr ExportFormat kAllExportFormats[] = {
    ExportFormat::Mtl,  ExportFormat::Mitsuba,      ExportFormat::Mitsuba3, ExportFormat::Pbrt,
    ExportFormat::Gltf, ExportFormat::BrdfExplorer, ExportFormat::Merl};

// "mtl", "mitsuba", "mitsuba3", "pbrt", "gltf", "brdf-explorer", "merl"; UsageError otherwise.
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

struct ExportOptions {
  // mtl only: also write a UV-sphere OBJ here that uses the material (mtllib + usemtl).
  std::optional<std::filesystem::path> obj;
  std::string material_name = "gonio_material";
  ConversionOptions conversion;
};

struct ExportReport {
  ExportFormat format = ExportFormat::Mtl;
  std::vector<std::filesystem::path> files;  // every file written
  std::optional<ConversionReport> conversion;
  std::vector<std::string> notes;  // what was approximated or dropped
  nlohmann::json to_json() const;
};

// Writes `doc` in `format` to `out` (for gltf, a ".glb" extension selects the binary container).
// Throws Error naming the file for I/O failures and for materials the target cannot hold.
ExportReport export_material(const MaterialDoc& doc, ExportFormat format,
                             const std::filesystem::path& out, const ExportOptions& opts = {});

// The three colour components of a per-channel quantity: channels named R, G, B are taken by
// name, one channel is repeated, three unnamed channels are taken in order. Throws Error
// otherwise.
std::array<double, 3> to_rgb(const std::vector<double>& values, const std::vector<Channel>& ch);

}  // namespace gonio::output
