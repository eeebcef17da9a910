// The Wavefront MTL export: the source as a classic Phong material (Ka, Kd, Ks, Ns; illum 2),
// and on request a UV-sphere OBJ that uses it.
#include <filesystem>
#include <sstream>

#include "common.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"

namespace gonio::output::exporters {

void write_mtl(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
               ExportReport& rep) {
  PhongTarget t = phong_target(doc, PhongVariant::Classic, opts, rep.notes);
  const auto ka = to_rgb(t.model.ka, doc.channels), kd = to_rgb(t.model.kd, doc.channels),
             ks = to_rgb(t.model.ks, doc.channels);
  double ns = t.model.ns[0];
  if (ns > 1000) {
    rep.notes.push_back("Ns " + num(ns) + " clamped to 1000, the conventional MTL range");
    ns = 1000;
  }
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": classic Phong, y = Ka + Kd cos_i + Ks cos_r^Ns\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << "newmtl " << opts.material_name << "\n";
  os << "Ka " << rgb_text(ka) << "\n";
  os << "Kd " << rgb_text(kd) << "\n";
  os << "Ks " << rgb_text(ks) << "\n";
  os << "Ns " << num(ns) << "\n";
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
