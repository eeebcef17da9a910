// The Wavefront MTL export: the MTL model as its consumers render it (fit model "mtl": three.js's
// Lambert + Blinn-Phong; Kd, Ks in [0, 1], Ns in [1, 1000], Ka 0, illum 2) fitted to the source,
// and on request a UV-sphere OBJ that uses it.
#include <filesystem>
#include <sstream>

#include "common.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"

namespace gonio::output::exporters {

void write_mtl(const ExportSource& src, const std::filesystem::path& out, const ExportOptions& opts,
               ExportReport& rep) {
  const Target t = fit_target(src, "mtl", opts, rep.notes);
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": " << t.values.model->formula << "\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  if (t.conversion.fidelity >= 0) os << "# " << t.conversion.fidelity_text() << "\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << "newmtl " << opts.material_name << "\n";
  os << "Ka 0 0 0\n";
  os << "Kd " << rgb_text(t.rgb("kd")) << "\n";
  os << "Ks " << rgb_text(t.rgb("ks")) << "\n";
  os << "Ns " << num(t.value("ns")) << "\n";
  os << "d 1\n";
  os << "illum 2\n";
  // Both files or neither: the sphere's path is checked before the material is written.
  if (opts.obj) check_output_path(*opts.obj);
  write_file(out, os.str());
  rep.files.push_back(out);
  if (opts.obj) {
    ObjWriteOptions o;
    std::error_code ec;
    const auto rel = std::filesystem::relative(
        std::filesystem::absolute(out), std::filesystem::absolute(*opts.obj).parent_path(), ec);
    o.mtllib = ec || rel.empty() ? out.filename().string() : rel.generic_string();
    o.material = opts.material_name;
    o.comment = "gonio preview sphere using material " + opts.material_name;
    write_obj(*opts.obj, make_uv_sphere(32, 64), o);
    rep.files.push_back(*opts.obj);
  }
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
