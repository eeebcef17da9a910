// The pbrt-v4 export: three named materials, a diffuse, a conductor given by its reflectance and
// Trowbridge-Reitz roughness, and the "mix" of the two that the shape uses (fit model "pbrt":
// pbrt-v4's own formulas; coateddiffuse is not used: pbrt evaluates it by a stochastic random
// walk, which no closed form matches).
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"

namespace gonio::output::exporters {

void write_pbrt(const ExportSource& src, const std::filesystem::path& out,
                const ExportOptions& opts, ExportReport& rep) {
  const Target t = fit_target(src, "pbrt", opts, rep.notes);
  const std::string& name = opts.material_name;
  std::ostringstream os;
  os << "# gonio " << GONIO_VERSION << ": " << t.values.model->formula << "\n";
  os << "# conversion: " << t.conversion.summary() << "\n";
  if (t.conversion.fidelity >= 0) os << "# " << t.conversion.fidelity_text() << "\n";
  for (const auto& n : rep.notes) os << "# note: " << n << "\n";
  os << "MakeNamedMaterial \"" << name << "_diffuse\"\n";
  os << "    \"string type\" [ \"diffuse\" ]\n";
  os << "    \"rgb reflectance\" [ " << rgb_text(t.rgb("diffuse")) << " ]\n";
  os << "MakeNamedMaterial \"" << name << "_conductor\"\n";
  os << "    \"string type\" [ \"conductor\" ]\n";
  os << "    \"rgb reflectance\" [ " << rgb_text(t.rgb("reflectance")) << " ]\n";
  os << "    \"float roughness\" [ " << num(t.value("roughness")) << " ]\n";
  os << "    \"bool remaproughness\" [ false ]\n";
  os << "MakeNamedMaterial \"" << name << "\"\n";
  os << "    \"string type\" [ \"mix\" ]\n";
  os << "    \"string materials\" [ \"" << name << "_diffuse\" \"" << name << "_conductor\" ]\n";
  os << "    \"float amount\" [ " << num(t.value("amount")) << " ]\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
