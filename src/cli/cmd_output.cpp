// Sub-commands of the output group: `export` (a material for renderers), `render` (a preview
// image), `plot` (slices of data against a fit) and `report` (one self-contained HTML page).
#include <algorithm>
#include <filesystem>
#include <initializer_list>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/render.hpp"
#include "gonio/output/report.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/material_file.hpp"

namespace gonio::cli {

namespace {

namespace fs = std::filesystem;
using namespace gonio::output;

// Checks the output file's type before any work is done: UsageError naming the file otherwise.
void require_extension(const std::string& path, std::initializer_list<const char*> exts,
                       const char* what) {
  const std::string ext = lower_extension(path);
  std::string known;
  for (const char* e : exts) {
    if (ext == e) return;
    known += known.empty() ? e : std::string(" or ") + e;
  }
  throw UsageError(path + ": unknown " + what + " type '" + ext + "' (use " + known + ")");
}

void register_export(CLI::App& app) {
  auto* cmd = app.add_subcommand("export", "write a fitted material for a renderer");
  struct Args {
    std::string input, format, out, obj, name = "gonio_material";
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("FIT", a->input, "material or fit JSON")->required();
  cmd->add_option("--to", a->format,
                  "mtl | mitsuba | mitsuba3 | pbrt | gltf | brdf-explorer | merl")
      ->required();
  cmd->add_option("-o,--output", a->out,
                  "output file (gltf: .gltf or .glb), or a folder to write the format's default "
                  "file name in")
      ->required();
  cmd->add_option("--obj", a->obj, "mtl: also write a sphere OBJ using the material");
  cmd->add_option("--name", a->name, "material name in the output");
  cmd->add_flag("--json", a->json, "print the export report as JSON");
  cmd->callback([a] {
    const ExportFormat f = parse_export_format(a->format);
    const MaterialDoc doc = read_material(a->input);
    ExportOptions opts;
    opts.material_name = a->name;
    if (!a->obj.empty()) opts.obj = fs::path(a->obj);
    fs::path out = a->out;
    if (fs::is_directory(out)) out /= default_file_name(f);
    const ExportReport rep = export_material(doc, f, out, opts);
    if (a->json) {
      std::cout << rep.to_json().dump(2) << "\n";
      return;
    }
    for (const auto& file : rep.files) std::cout << file.string() << "\n";
    if (rep.conversion) std::cerr << "export: " << rep.conversion->summary() << "\n";
    for (const auto& n : rep.notes) std::cerr << "export: note: " << n << "\n";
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
  cmd->add_option("--shading", a->shading, "flat | gouraud | phong");
  cmd->add_option("--mesh", a->mesh, "sphere | box | FILE.obj");
  cmd->add_option("-o,--output", a->out, "IMG.png (tonemapped sRGB) or IMG.exr (linear)")
      ->required();
  cmd->add_option("--size", a->size, "image width and height in pixels");
  cmd->add_option("--light", a->lights,
                  "point:X,Y,Z[,I] | dir:X,Y,Z[,I] | area:X,Y,Z,SIZE[,N[,I]] (repeatable)");
  cmd->add_option("--ambient", a->ambient, "ambient light intensity")
      ->check(finite_in(0, 1e30, "a finite number >= 0"));
  cmd->add_option("--exposure", a->exposure, "PNG exposure multiplier")
      ->check(finite_in(1e-30, 1e30, "a finite number > 0"));
  cmd->add_option("--yaw", a->yaw, "object rotation about the vertical axis, degrees")
      ->check(finite_in(-1e6, 1e6, "a finite number of degrees"));
  cmd->add_option("--pitch", a->pitch, "object rotation about the horizontal axis, degrees")
      ->check(finite_in(-1e6, 1e6, "a finite number of degrees"));
  cmd->add_option("--beside", a->beside, "a second material rendered to the right");
  cmd->add_flag("--no-shadows", a->no_shadows, "do not cast shadow rays");
  cmd->add_flag("--floor", a->floor, "put a grey floor under the object");
  cmd->callback([a] {
    if (a->size < 8 || a->size > 8192) throw UsageError("--size must be between 8 and 8192");
    require_extension(a->out, {".png", ".exr"}, "image");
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
    if (a->mesh == "box" && a->yaw == 0 && a->pitch == 0) {
      o.yaw_deg = 35;
      o.pitch_deg = 25;
    }
    const Mesh mesh = make_mesh(a->mesh);
    std::vector<BrdfPtr> brdfs = {open_material(a->input)};
    if (!a->beside.empty()) brdfs.push_back(open_material(a->beside));
    RenderStats st;
    const Image img = brdfs.size() == 1 ? render_image(mesh, *brdfs[0], o, &st)
                                        : render_side_by_side(mesh, brdfs, o);
    PngOptions png;
    png.exposure = static_cast<float>(a->exposure);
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
  cmd->add_option("-o,--output", a->out, "PLOT.svg or PLOT.png")->required();
  cmd->callback([a] {
    require_extension(a->out, {".svg", ".png"}, "plot");
    if (a->angles.size() > kMaxPlotSlices)
      throw UsageError("--theta-i: at most " + std::to_string(kMaxPlotSlices) + " slices");
    for (double t : a->angles)
      if (!(t >= 0 && t < 90)) throw UsageError("--theta-i: angles must lie in [0, 90) degrees");
    const SampleSet data = read_samples(a->data);
    if (data.size() == 0) throw Error(a->data + ": no samples to plot");
    BrdfPtr fit;
    if (!a->fit.empty()) fit = make_brdf(read_material(a->fit));
    PlotOptions po;
    po.incidence_deg = a->angles;
    po.title = fs::path(a->data).filename().string();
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
  cmd->add_option("-o,--output", a->out, "REPORT.html")->required();
  cmd->callback([a] {
    require_extension(a->out, {".html", ".htm"}, "report");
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
      in.data = read_samples(data_path);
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
