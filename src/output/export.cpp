// Renderer exports of a material document: the format table, from which names, extensions and
// messages are derived, and the entry point that validates the options and calls the format's
// writer (one file each in src/output/export/).
#include "gonio/output/export.hpp"

#include "export/common.hpp"
#include "gonio/core/error.hpp"

namespace gonio::output {

namespace {

// The export formats, in the order of ExportFormat.
//
// How to add an export format:
//   1. add its enumerator to ExportFormat (export.hpp) after the last one and make
//      kExportFormatCount count it;
//   2. write its writer in src/output/export/NAME.cpp, declared in src/output/export/common.hpp
//      (the pieces other writers share are there too);
//   3. add its row here.
// Its name, extension, default file name, the `gonio export --to` choices and help, and the
// "known: ..." messages follow from the row.
constexpr ExportFormatInfo kExportFormats[] = {
    {ExportFormat::Mtl, "mtl", ".mtl", "",
     "Wavefront MTL (with obj: also a UV-sphere OBJ using it)",
     "Lambert + Blinn-Phong as three.js renders MTL", "mtl", exporters::write_mtl},
    {ExportFormat::Mitsuba, "mitsuba", ".xml", "", "Mitsuba 0.6 scene XML with a phong BSDF",
     "normalized Phong", "phong-normalized", exporters::write_mitsuba},
    {ExportFormat::Mitsuba3, "mitsuba3", ".xml", "",
     "Mitsuba 3 scene XML with a blendbsdf of diffuse and roughconductor",
     "Lambert + GGX conductor (Mitsuba 3's own formulas)", "mitsuba3", exporters::write_mitsuba3},
    {ExportFormat::Pbrt, "pbrt", ".pbrt", "",
     "pbrt-v4 named materials: a mix of diffuse and conductor",
     "Lambert + Trowbridge-Reitz conductor (pbrt-v4's own formulas)", "pbrt",
     exporters::write_pbrt},
    {ExportFormat::Gltf, "gltf", ".gltf", ".glb",
     "glTF 2.0 sphere with a metallic-roughness material (.glb: the binary container)",
     "metallic-roughness (Appendix B) with KHR_materials_specular, KHR_materials_ior", "gltf",
     exporters::write_gltf},
    {ExportFormat::BrdfExplorer, "brdf-explorer", ".brdf", "",
     "Disney BRDF Explorer analytic shader",
     "the source's own Phong or GGX model (from data: Lambert + GGX)", "",
     exporters::write_brdf_explorer},
    {ExportFormat::Merl, "merl", ".binary", "", "MERL table of 90 x 90 x 180 cells",
     "the source tabulated", "", exporters::write_merl},
};

constexpr bool table_follows_enumeration() {
  if (std::size(kExportFormats) != kExportFormatCount) return false;
  for (std::size_t i = 0; i < kExportFormatCount; ++i)
    if (kExportFormats[i].format != static_cast<ExportFormat>(i)) return false;
  return true;
}
static_assert(table_follows_enumeration(), "one row per ExportFormat, in enumeration order");

}  // namespace

std::span<const ExportFormatInfo> export_formats() {
  return kExportFormats;
}

const ExportFormatInfo& export_format_info(ExportFormat f) {
  return kExportFormats[static_cast<std::size_t>(f)];
}

std::string export_format_names(std::string_view separator) {
  std::string names;
  for (const ExportFormatInfo& info : kExportFormats) {
    if (!names.empty()) names += separator;
    names += info.name;
  }
  return names;
}

ExportFormat parse_export_format(std::string_view name) {
  for (const ExportFormatInfo& info : kExportFormats)
    if (info.name == name) return info.format;
  throw InvalidOption("format", "names an unknown export format '" + std::string(name) +
                                    "' (known: " + export_format_names() + ")");
}

std::string to_string(ExportFormat f) {
  return std::string(export_format_info(f).name);
}

std::string default_extension(ExportFormat f) {
  return std::string(export_format_info(f).extension);
}

std::string default_file_name(ExportFormat f, std::string_view stem) {
  const std::string_view ext = export_format_info(f).extension;
  bool shared = false;
  for (const ExportFormatInfo& other : kExportFormats)
    if (other.format != f && other.extension == ext) shared = true;
  std::string name(stem);
  if (shared) {
    name += '-';
    name += export_format_info(f).name;
  }
  name += ext;
  return name;
}

void ExportOptions::validate(ExportFormat format) const {
  if (material_name.empty() || material_name.find_first_of(" \t\r\n\"<>&") != std::string::npos)
    throw InvalidOption("material_name", "'" + material_name +
                                             "' must be non-empty without spaces, quotes or "
                                             "markup characters");
  if (obj && format != ExportFormat::Mtl)
    throw InvalidOption("obj", "is only meaningful for the mtl format, not " + to_string(format));
}

nlohmann::json ExportReport::to_json() const {
  nlohmann::json j = {{"format", to_string(format)}, {"notes", notes}};
  j["files"] = nlohmann::json::array();
  for (const auto& f : files) j["files"].push_back(f.string());
  if (conversion) {
    j["conversion"] = conversion->to_json();
    if (conversion->fidelity >= 0) j["fidelity"] = conversion->fidelity_json();
  }
  return j;
}

std::array<double, 3> to_rgb(const std::vector<double>& v, const std::vector<Channel>& ch) {
  if (v.size() == 1) return {v[0], v[0], v[0]};
  std::array<int, 3> idx = {-1, -1, -1};
  const char* names[3] = {"R", "G", "B"};
  for (std::size_t c = 0; c < ch.size() && c < v.size(); ++c)
    for (int k = 0; k < 3; ++k)
      if (ch[c].name == names[k]) idx[static_cast<std::size_t>(k)] = static_cast<int>(c);
  if (idx[0] >= 0 && idx[1] >= 0 && idx[2] >= 0)
    return {v[static_cast<std::size_t>(idx[0])], v[static_cast<std::size_t>(idx[1])],
            v[static_cast<std::size_t>(idx[2])]};
  if (v.size() == 3) return {v[0], v[1], v[2]};
  throw Error("material has " + std::to_string(v.size()) +
              " channels; renderer colours need channels R, G, B, three channels or one");
}

const std::vector<Channel>& ExportSource::channels() const {
  if (data) return data->channels();
  if (material) return material->channels;
  throw Error("export: nothing to export");
}

ExportReport export_material(const MaterialDoc& doc, ExportFormat format,
                             const std::filesystem::path& out, const ExportOptions& opts) {
  opts.validate(format);
  ExportReport rep;
  rep.format = format;
  ExportSource src;
  src.material = &doc;
  export_format_info(format).write(src, out, opts, rep);
  return rep;
}

ExportReport export_data(const SampleSet& data, std::string_view name, ExportFormat format,
                         const std::filesystem::path& out, const ExportOptions& opts) {
  opts.validate(format);
  if (format == ExportFormat::Merl)
    throw Error(
        "the merl format tabulates a material; measured data is converted to a MERL "
        "table as a sample file, not exported");
  if (data.empty()) throw Error(std::string(name) + ": no samples to export");
  ExportReport rep;
  rep.format = format;
  ExportSource src;
  src.data = &data;
  src.name = std::string(name);
  export_format_info(format).write(src, out, opts, rep);
  return rep;
}

}  // namespace gonio::output
