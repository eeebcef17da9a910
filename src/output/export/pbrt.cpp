// The pbrt-v4 export: a MakeNamedMaterial of type coateddiffuse (GGX coat over a diffuse base),
// or conductor for materials without a diffuse part.
#include <algorithm>
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"

namespace gonio::output::exporters {

void write_pbrt(const MaterialDoc& doc, const std::filesystem::path& out, const ExportOptions& opts,
                ExportReport& rep) {
  GgxTarget t = ggx_target(doc, opts);
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": pbrt-v4 material fitted to the source\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  std::ostringstream body;
  body << "MakeNamedMaterial \"" << opts.material_name << "\"\n";
  if (metal_like(t)) {
    body << "    \"string type\" [ \"conductor\" ]\n";
    body << "    \"rgb reflectance\" [ " << rgb_text(t.f0) << " ]\n";
    rep.notes.push_back("diffuse albedo below " + num(kMetalKd) +
                        ": written as a conductor with reflectance f0");
  } else {
    const double eta = eta_from_f0(std::max(1e-4, mean3(t.f0)));
    body << "    \"string type\" [ \"coateddiffuse\" ]\n";
    body << "    \"rgb reflectance\" [ " << rgb_text(t.kd) << " ]\n";
    body << "    \"float eta\" [ " << num(eta) << " ]\n";
    body << "    \"float thickness\" [ 0.01 ]\n";
    rep.notes.push_back("coateddiffuse has an uncoloured dielectric coat: eta from the mean f0");
  }
  body << "    \"float roughness\" [ " << num(t.alpha) << " ]\n";
  body << "    \"bool remaproughness\" [ false ]\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << body.str();
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
