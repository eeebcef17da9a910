// Sub-commands of the output group: `export` (a material for renderers), `render` (a preview
// image), `plot` (slices of data against a fit) and `report` (one self-contained HTML page). The
// formats, file types, shading modes, lights and meshes they offer, and their help, come from the
// output layer's tables; its InvalidOption errors are reported under the flags (option_flags.cpp).
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/render.hpp"
#include "gonio/output/report.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/material_file.hpp"
#include "gonio/store/rgl.hpp"

using namespace gonio::store;

namespace gonio::cli {

namespace {

namespace fs = std::filesystem;
using namespace gonio::output;

// "a | b | c" of the names of a table's rows, for help text.
template <class Rows, class Name>
std::string choices(const Rows& rows, Name name, const char* separator = " | ") {
  std::string text;
  for (const auto& row : rows) {
    if (!text.empty()) text += separator;
    text += name(row);
  }
  return text;
}

// The export formats, one per line, for the help of `gonio export`.
std::string export_formats_help() {
  std::string text = "Formats (--to):\n";
  for (const ExportFormatInfo& f : export_formats()) {
    std::string exts(f.extension);
    if (!f.other_extensions.empty()) exts += " " + std::string(f.other_extensions);
    std::string line = "  " + std::string(f.name);
    line.resize(std::max<std::size_t>(line.size() + 1, 17), ' ');
    line += exts;
    line.resize(std::max<std::size_t>(line.size() + 1, 31), ' ');
    text += line + std::string(f.description) + "; " + std::string(f.model) + "\n";
  }
  return text;
}

// Rows "  NAME  DESCRIPTION" under a heading, names padded to one column, for help footers.
template <class Rows, class Name, class Description>
std::string help_rows(const std::string& heading, const Rows& rows, Name name,
                      Description description) {
  std::size_t width = 0;
  for (const auto& row : rows) width = std::max(width, std::string(name(row)).size());
  std::string text = heading + ":\n";
  for (const auto& row : rows) {
    std::string line = "  " + std::string(name(row));
    line.resize(2 + width + 2, ' ');
    text += line + std::string(description(row)) + "\n";
  }
  return text;
}

// The shading modes, lights and meshes, for the help of `gonio render`.
std::string render_choices_help() {
  return help_rows(
             "Shading (--shading)", shadings(), [](const ShadingInfo& s) { return s.name; },
             [](const ShadingInfo& s) { return s.description; }) +
         help_rows(
             "Lights (--light)", light_kinds(), [](const LightKindInfo& k) { return k.syntax; },
             [](const LightKindInfo& k) { return k.description; }) +
         help_rows(
             "Meshes (--mesh; or an OBJ file)", builtin_meshes(),
             [](const BuiltinMesh& m) { return m.name; },
             [](const BuiltinMesh& m) { return m.description; });
}

// `export DATA --to rgl | rgl-spectral`: the measured data itself as an RGL .bsdf tensor file
// (store::export_rgl). These take data, not a fitted material, so they are a table of their own
// beside the fitted-material formats of kExportFormats.
struct DataExportFormat {
  std::string_view name;
  std::string_view default_file_name;
  std::string_view description;
  bool spectral;
};
constexpr DataExportFormat kDataExportFormats[] = {
    {"rgl", "material_rgb.bsdf",
     "RGL tensor file of the measured data, RGB (Mitsuba 3 measured, powitacq_rgb)", false},
    {"rgl-spectral", "material_spec.bsdf",
     "RGL tensor file of the measured data, spectral (pbrt-v4 measured, Mitsuba 3 spectral)", true},
};

const DataExportFormat* data_export_format(const std::string& name) {
  for (const DataExportFormat& f : kDataExportFormats)
    if (f.name == name) return &f;
  return nullptr;
}

std::string data_export_formats_help() {
  std::string text;
  for (const DataExportFormat& f : kDataExportFormats) {
    std::string line = "  " + std::string(f.name);
    line.resize(std::max<std::size_t>(line.size() + 1, 17), ' ');
    line += ".bsdf";
    line.resize(std::max<std::size_t>(line.size() + 1, 31), ' ');
    text += line + std::string(f.description) + "\n";
  }
  return text +
         "  (rgl, rgl-spectral: DATA is a data file; --resolution, --incident-elevations, "
         "--target-error)\n";
}

struct RglExportArgs {
  int resolution = 0, incident_elevations = 0;  // 0: the exporter chooses
  double target_error = 0.02;
};

void add_rgl_export_options(CLI::App* cmd, RglExportArgs& a) {
  cmd->add_option("--resolution", a.resolution,
                  "rgl: N of the N x N warped grid (default: chosen for --target-error)");
  cmd->add_option("--incident-elevations", a.incident_elevations,
                  "rgl: number of incident elevations (default: chosen with the resolution)");
  cmd->add_option("--target-error", a.target_error,
                  "rgl: fidelity E the exporter aims for (default 0.02)");
}

void run_data_export(const DataExportFormat& f, const fs::path& input, fs::path out,
                     const RglExportArgs& a, const std::string& name, bool json) {
  store::RglExportOptions opts;
  if (a.resolution != 0) opts.resolution = a.resolution;
  if (a.incident_elevations != 0) opts.incident_elevations = a.incident_elevations;
  opts.target_error = a.target_error;
  opts.spectral = f.spectral;
  if (name != "gonio_material") opts.description = name;
  opts.validate();
  const Dataset data = read_dataset(input);
  if (fs::is_directory(out)) out /= f.default_file_name;
  const store::RglExportReport rep = store::export_rgl(data, out, opts);
  if (json) {
    nlohmann::json fidelity = fit::fidelity_json(rep.error, 80.0, rep.error_pairs);
    fidelity["against"] = "the data, through the written file's own lookup";
    nlohmann::json j = {{"format", f.name},
                        {"files", {rep.file.string()}},
                        {"resolution", rep.resolution},
                        {"incident_elevations_deg", rep.theta_i_deg},
                        {"ndf_lobe_theta_d_deg", rep.ndf_lobe_theta_d_deg},
                        {"warp", rep.data_warp     ? "data"
                                 : rep.shared_warp ? "shared-vndf"
                                                   : "vndf-per-elevation"},
                        {"fitted_values", rep.fitted},
                        {"bytes", rep.bytes},
                        {"fidelity", fidelity},
                        {"seconds", rep.seconds},
                        {"notes", rep.notes}};
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << rep.file.string() << "\n";
  std::cerr << "export: " << f.name << ": N " << rep.resolution << ", " << rep.theta_i_deg.size()
            << " incident elevations, " << rep.bytes << " bytes, fidelity E " << rep.error
            << " (estimated), " << rep.seconds << " s\n";
  for (const auto& n : rep.notes) std::cerr << "export: note: " << n << "\n";
}

// The sample file of a session directory: the first readable .exr, .csv or .binary at its top.
std::optional<fs::path> session_data(const fs::path& dir);

// What `gonio export` exports from one INPUT: a material/fit JSON (a conversion when the format's
// model is not the document's), or measured data (store, MERL, ALTA, CSV, a session folder) to
// which the format's own model is fitted.
ExportReport export_one(const std::string& input, ExportFormat f, fs::path out,
                        const ExportOptions& opts, const std::string& stem) {
  if (fs::is_directory(out)) out /= default_file_name(f, stem);
  fs::path in = input;
  if (in.extension() == ".json") return export_material(read_material(in), f, out, opts);
  if (fs::is_directory(in)) {
    if (!fs::is_regular_file(in / "session.json"))
      throw Error(in.string() + ": not a gonio session folder (no session.json)");
    const auto found = session_data(in);
    if (!found)
      throw Error(in.string() + ": the session holds no packed samples (run gonio pack on it)");
    in = *found;
  }
  const SampleSet data = read_samples_noting(in);
  if (data.empty()) throw Error(in.string() + ": no samples to export");
  return export_data(data, in.filename().string(), f, out, opts);
}

void register_export(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export", "write a material for a renderer, fitted to measured data or from a fit");
  struct Args {
    std::vector<std::string> inputs;
    std::string format, out, obj, name = "gonio_material";
    bool json = false;
    int threads = 0;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("INPUT", a->inputs,
                  "measured data (store, MERL, ALTA, CSV, RGL .bsdf, ASTM, session folder) to "
                  "fit the format's model to, or a material/fit JSON (rgl, rgl-spectral: data "
                  "only)")
      ->required();
  cmd->add_option(
         "--to", a->format,
         choices(export_formats(), [](const ExportFormatInfo& f) { return std::string(f.name); }) +
             " | " +
             choices(kDataExportFormats,
                     [](const DataExportFormat& f) { return std::string(f.name); }))
      ->required();
  cmd->add_option("-o,--output", a->out,
                  "output file (extensions below), or a folder to write the format's default "
                  "file name in (several INPUTs: a folder)")
      ->required();
  cmd->add_option("--obj", a->obj, "mtl: also write a sphere OBJ using the material");
  cmd->add_option("--name", a->name, "material name in the output");
  cmd->add_option("--threads", a->threads, "threads of the fit (0: all cores)")
      ->check(CLI::Range(0, 1024));
  cmd->add_flag("--json", a->json, "print the export report as JSON");
  auto rgl = std::make_shared<RglExportArgs>();
  add_rgl_export_options(cmd, *rgl);
  cmd->footer(export_formats_help() + data_export_formats_help());
  cmd->callback([a, rgl] {
    if (const DataExportFormat* data_format = data_export_format(a->format)) {
      if (a->inputs.size() != 1) throw UsageError(a->format + " takes one INPUT");
      run_data_export(*data_format, a->inputs[0], a->out, *rgl, a->name, a->json);
      return;
    }
    const ExportFormat f = parse_export_format(a->format);
    ExportOptions opts;
    opts.material_name = a->name;
    opts.threads = a->threads;
    if (!a->obj.empty()) opts.obj = fs::path(a->obj);
    opts.validate(f);
    if (a->inputs.size() > 1) {
      if (!a->obj.empty()) throw UsageError("--obj takes one INPUT");
      std::error_code ec;
      fs::create_directories(a->out, ec);
      if (ec || !fs::is_directory(a->out))
        throw Error(a->out + ": several INPUTs need -o to be a folder");
    }
    nlohmann::json reports = nlohmann::json::array();
    for (const auto& input : a->inputs) {
      const std::string stem =
          a->inputs.size() == 1 ? std::string("material") : fs::path(input).stem().string();
      const ExportReport rep = export_one(input, f, a->out, opts, stem);
      if (a->json) {
        nlohmann::json j = rep.to_json();
        if (a->inputs.size() > 1) j["input"] = input;  // one input: the library's report as is
        reports.push_back(j);
        continue;
      }
      for (const auto& file : rep.files) std::cout << file.string() << "\n";
      if (rep.conversion) std::cerr << "export: " << rep.conversion->summary() << "\n";
      for (const auto& n : rep.notes) std::cerr << "export: note: " << n << "\n";
    }
    if (a->json) std::cout << (reports.size() == 1 ? reports[0] : reports).dump(2) << "\n";
  });
}

void register_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "render a preview image of a material or data file");
  struct Args {
    std::string input, shading = "phong", mesh = "sphere", out, beside;
    int size = 512;
    std::vector<std::string> lights;
    double ambient = 0.05, exposure = 1.0, yaw = 0, pitch = 0;
    bool no_shadows = false, floor = false;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("INPUT", a->input, "material/fit JSON, MERL .binary or store file")->required();
  cmd->add_option("--shading", a->shading,
                  choices(shadings(), [](const ShadingInfo& s) { return std::string(s.name); }));
  cmd->add_option("--mesh", a->mesh, choices(builtin_meshes(), [](const BuiltinMesh& m) {
                                       return std::string(m.name);
                                     }) + " | FILE.obj");
  cmd->add_option("-o,--output", a->out,
                  choices(
                      image_file_types(),
                      [](const ImageFileTypeInfo& t) {
                        return "IMG" + std::string(t.extension) + " (" +
                               std::string(t.description) + ")";
                      },
                      " or "))
      ->required();
  cmd->add_option("--size", a->size, "image width and height in pixels");
  cmd->add_option("--light", a->lights, choices(light_kinds(), [](const LightKindInfo& k) {
                                          return std::string(k.syntax);
                                        }) + " (repeatable)");
  cmd->add_option("--ambient", a->ambient, "ambient light intensity");
  cmd->add_option("--exposure", a->exposure, "PNG exposure multiplier");
  cmd->add_option("--yaw", a->yaw, "object rotation about the vertical axis, degrees");
  cmd->add_option("--pitch", a->pitch, "object rotation about the horizontal axis, degrees");
  cmd->add_option("--beside", a->beside, "a second material rendered to the right");
  cmd->add_flag("--no-shadows", a->no_shadows, "do not cast shadow rays");
  cmd->add_flag("--floor", a->floor, "put a grey floor under the object");
  cmd->footer(render_choices_help());
  cmd->callback([a] {
    if (a->size < 8 || a->size > kMaxRenderSize)
      throw UsageError("--size must be between 8 and " + std::to_string(kMaxRenderSize));
    image_file_type(a->out);  // the file type is checked before any work
    RenderOptions o;
    o.width = o.height = a->size;
    o.shading = parse_shading(a->shading);
    if (!a->lights.empty()) {
      o.lights.clear();
      for (const auto& l : a->lights) o.lights.push_back(parse_light(l));
    }
    o.ambient = a->ambient;
    o.shadows = !a->no_shadows;
    o.floor = a->floor;
    o.yaw_deg = a->yaw;
    o.pitch_deg = a->pitch;
    const BuiltinMesh* builtin = find_builtin_mesh(a->mesh);
    if (builtin && a->yaw == 0 && a->pitch == 0) {
      o.yaw_deg = builtin->view_yaw_deg;
      o.pitch_deg = builtin->view_pitch_deg;
    }
    PngOptions png;
    png.exposure = static_cast<float>(a->exposure);
    o.validate();
    png.validate();
    const Mesh mesh = make_mesh(a->mesh);
    std::vector<BrdfPtr> brdfs = {open_material(a->input)};
    if (!a->beside.empty()) brdfs.push_back(open_material(a->beside));
    RenderStats st;
    const Image img = brdfs.size() == 1 ? render_image(mesh, *brdfs[0], o, &st)
                                        : render_side_by_side(mesh, brdfs, o);
    write_image(a->out, img, png);
    std::cout << a->out << "\n";
    if (brdfs.size() == 1)
      std::cerr << "render: " << img.width() << " x " << img.height() << ", " << a->shading
                << " shading, " << st.triangles_drawn << " triangles, " << st.shadow_rays
                << " shadow rays, " << st.seconds * 1e3 << " ms\n";
  });
}

void register_plot(CLI::App& app) {
  auto* cmd = app.add_subcommand("plot", "polar plots of slices, measured against fitted");
  struct Args {
    std::string data, fit, out;
    std::vector<double> angles;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("DATA", a->data, "sample file (store, CSV, MERL, ALTA)")->required();
  cmd->add_option("--fit", a->fit, "fit JSON drawn as curves");
  cmd->add_option("--theta-i", a->angles, "incidence angles of the slices, degrees")
      ->delimiter(',');
  cmd->add_option("-o,--output", a->out,
                  choices(
                      plot_file_types(),
                      [](const PlotFileTypeInfo& t) {
                        return "PLOT" + std::string(t.extension) + " (" +
                               std::string(t.description) + ")";
                      },
                      " or "))
      ->required();
  cmd->callback([a] {
    plot_file_type(a->out);  // the file type is checked before any work
    PlotOptions po;
    po.incidence_deg = a->angles;
    po.title = fs::path(a->data).filename().string();
    po.validate();
    const SampleSet data = read_samples_noting(a->data);
    if (data.size() == 0) throw Error(a->data + ": no samples to plot");
    BrdfPtr fit;
    if (!a->fit.empty()) fit = make_brdf(read_material(a->fit));
    const PlotSummary s = write_plot(a->out, data, fit.get(), po);
    std::cout << a->out << "\n";
    std::cerr << "plot: " << s.incidence_deg.size() << " slices,";
    for (std::size_t k = 0; k < s.incidence_deg.size(); ++k)
      std::cerr << " " << s.incidence_deg[k] << " deg (" << s.points_per_slice[k] << " points)";
    std::cerr << "\n";
  });
}

// The sample file of a session directory: the first readable .exr, .csv or .binary at its top.
std::optional<fs::path> session_data(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const char* ext : {".exr", ".csv", ".binary"})
    for (const auto& f : files)
      if (f.extension() == ext) return f;
  return std::nullopt;
}

void register_report(CLI::App& app) {
  auto* cmd = app.add_subcommand("report", "one self-contained HTML page");
  struct Args {
    std::string input, fit, out, measured;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("INPUT", a->input, "sample file or session directory")->required();
  cmd->add_option("--fit", a->fit, "fit JSON");
  cmd->add_option("--measured", a->measured,
                  "a measured material (MERL .binary or store) rendered beside the fit");
  cmd->add_option("-o,--output", a->out,
                  choices(
                      kReportExtensions,
                      [](std::string_view e) { return "REPORT" + std::string(e); }, " or "))
      ->required();
  cmd->callback([a] {
    check_report_path(a->out);
    ReportInputs in;
    fs::path data_path = a->input;
    if (fs::is_directory(data_path)) {
      if (!fs::is_regular_file(data_path / "session.json"))
        throw Error(data_path.string() +
                    ": not a gonio session folder (no session.json); give a sample file instead");
      in.session = session_facts(data_path);
      in.title = "gonio report: session " + data_path.filename().string();
      const auto found = session_data(data_path);
      if (found) {
        data_path = *found;
      } else {
        std::cerr << "report: note: " << a->input
                  << " holds no packed samples (run gonio pack on it): the page shows no "
                     "measurements\n";
        data_path.clear();
      }
    } else {
      in.title = "gonio report: " + data_path.filename().string();
    }
    if (!data_path.empty()) {
      in.data = read_samples_noting(data_path);
      in.data_name = data_path.filename().string();
    }
    if (!a->fit.empty()) in.fit = read_material(a->fit);
    if (!a->measured.empty()) in.measured = open_material(a->measured);
    write_report(a->out, in);
    std::cout << a->out << "\n";
  });
}

}  // namespace

void register_output_commands(CLI::App& app) {
  register_export(app);
  register_render(app);
  register_plot(app);
  register_report(app);
}

}  // namespace gonio::cli
