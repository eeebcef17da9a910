// gonio.export and gonio.render: a material written for a renderer as `gonio export` writes it
// (same report), and the preview renderer's linear image as a NumPy array, with the options of
// `gonio render`. Both release the GIL while they work.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <filesystem>

#include "common.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/render.hpp"
#include "gonio/store/material_file.hpp"

namespace gonio::python {

namespace {

namespace fs = std::filesystem;

// The material document an export writes: a Material's or FitResult's own, a path read as
// `gonio export` reads it, Samples fitted with the default options first.
MaterialDoc export_document(const py::object& source) {
  if (py::isinstance<FitOutcome>(source)) return source.cast<FitOutcome&>().doc;
  if (py::isinstance<Samples>(source)) {
    const auto set = source.cast<Samples&>().set;
    FitOptions opts;
    opts.print_warnings = false;
    py::gil_scoped_release unlocked;
    return to_material(fit_phong(*set, opts));
  }
  const auto material = material_argument(source, "source");
  if (!material->doc)
    throw BadArgument(material->source + ": a tabulated material cannot be exported; fit it first");
  return *material->doc;
}

py::object export_to(const py::object& source, const std::string& to, const fs::path& path,
                     const std::string& name, const std::optional<fs::path>& obj) {
  const output::ExportFormat format = output::parse_export_format(to);
  output::ExportOptions opts;
  opts.material_name = name;
  if (obj) opts.obj = *obj;
  opts.validate(format);
  const MaterialDoc doc = export_document(source);
  nlohmann::json report;
  {
    py::gil_scoped_release unlocked;
    fs::path out = path;
    if (fs::is_directory(out)) out /= output::default_file_name(format);
    const fs::path folder = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    if (!fs::is_directory(folder)) throw MissingFile(folder);
    report = output::export_material(doc, format, out, opts).to_json();
  }
  return json_to_python(report);
}

py::array_t<float> render_to_array(const py::object& source, const std::string& shading,
                                   const std::string& mesh_name, int width, int height,
                                   const std::optional<std::vector<std::string>>& lights,
                                   double ambient, bool shadows, bool floor,
                                   std::optional<double> yaw, std::optional<double> pitch,
                                   int threads) {
  output::RenderOptions o;
  o.width = width;
  o.height = height;
  o.shading = output::parse_shading(shading);
  if (lights) {
    o.lights.clear();
    for (const auto& l : *lights) o.lights.push_back(output::parse_light(l));
  }
  o.ambient = ambient;
  o.shadows = shadows;
  o.floor = floor;
  o.threads = threads;
  // A built-in mesh's own view unless the caller turns the object (as gonio render does).
  const output::BuiltinMesh* builtin = output::find_builtin_mesh(mesh_name);
  o.yaw_deg = yaw.value_or(builtin && !pitch ? builtin->view_yaw_deg : 0.0);
  o.pitch_deg = pitch.value_or(builtin && !yaw ? builtin->view_pitch_deg : 0.0);
  o.validate();
  const auto material = material_argument(source, "source");
  py::array_t<float> out({static_cast<py::ssize_t>(height), static_cast<py::ssize_t>(width),
                          static_cast<py::ssize_t>(3)});
  auto pixels = out.mutable_unchecked<3>();
  {
    py::gil_scoped_release unlocked;
    const output::Mesh mesh = output::make_mesh(mesh_name);
    const output::Image img = output::render_image(mesh, *material->brdf, o);
    for (int y = 0; y < img.height(); ++y)
      for (int x = 0; x < img.width(); ++x) {
        const output::Rgb& p = img.at(x, y);
        pixels(y, x, 0) = p.r;
        pixels(y, x, 1) = p.g;
        pixels(y, x, 2) = p.b;
      }
  }
  return out;
}

}  // namespace

void bind_output(py::module_& m) {
  m.def("export", &export_to, py::arg("source"), py::arg("to"), py::arg("path"),
        py::arg("name") = "gonio_material", py::arg("obj") = py::none(),
        "Writes a material for a renderer as gonio export does and returns its report (the dict "
        "gonio export --json prints). source: a Material, a FitResult, Samples (fitted with the "
        "default options first) or a material/fit JSON path; to: the format (mtl, mitsuba, "
        "mitsuba3, pbrt, gltf, ...); path: the file, or a folder for the format's default file "
        "name; name: the material's name; obj: mtl only, also write a sphere OBJ there.");
  m.def("render", &render_to_array, py::arg("source"), py::arg("shading") = "phong",
        py::arg("mesh") = "sphere", py::arg("width") = 512, py::arg("height") = 512,
        py::arg("lights") = py::none(), py::arg("ambient") = 0.05, py::arg("shadows") = true,
        py::arg("floor") = false, py::arg("yaw") = py::none(), py::arg("pitch") = py::none(),
        py::arg("threads") = 0,
        "Renders a preview of a material (Material, FitResult or a material, MERL or store "
        "file) on a mesh ('sphere', 'box' or an OBJ path) and returns the linear radiance as "
        "float32 (height, width, 3). lights: specs as gonio render --light takes them; yaw and "
        "pitch turn the object (degrees). Releases the GIL while it renders.");
}

}  // namespace gonio::python
