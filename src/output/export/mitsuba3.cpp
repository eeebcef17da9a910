// The Mitsuba 3 export: a scene XML holding a GGX roughplastic BSDF, or a roughconductor for
// materials without a diffuse part.
#include <algorithm>
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"

namespace gonio::output::exporters {

void write_mitsuba3(const MaterialDoc& doc, const std::filesystem::path& out,
                    const ExportOptions& opts, ExportReport& rep) {
  GgxTarget t = ggx_target(doc, opts);
  std::ostringstream body;
  const std::string id = markup_escape(opts.material_name);
  if (metal_like(t)) {
    body << "  <bsdf type=\"roughconductor\" id=\"" << id << "\">\n";
    body << "    <string name=\"distribution\" value=\"ggx\"/>\n";
    body << "    <float name=\"alpha\" value=\"" << num(t.alpha) << "\"/>\n";
    body << "    <string name=\"material\" value=\"none\"/>\n";
    body << "    <rgb name=\"specular_reflectance\" value=\"" << rgb_text(t.f0, ", ") << "\"/>\n";
    body << "  </bsdf>\n";
    rep.notes.push_back("diffuse albedo below " + num(kMetalKd) +
                        ": written as a perfect conductor scaled by f0 (no Fresnel rise)");
  } else {
    const double f0m = std::max(1e-4, mean3(t.f0));
    const double eta = eta_from_f0(f0m);
    const double f0e = f0_from_eta(eta);
    const std::array<double, 3> tint = {t.f0[0] / f0e, t.f0[1] / f0e, t.f0[2] / f0e};
    body << "  <bsdf type=\"roughplastic\" id=\"" << id << "\">\n";
    body << "    <string name=\"distribution\" value=\"ggx\"/>\n";
    body << "    <float name=\"alpha\" value=\"" << num(t.alpha) << "\"/>\n";
    body << "    <float name=\"int_ior\" value=\"" << num(eta) << "\"/>\n";
    body << "    <float name=\"ext_ior\" value=\"1\"/>\n";
    body << "    <rgb name=\"diffuse_reflectance\" value=\"" << rgb_text(t.kd, ", ") << "\"/>\n";
    body << "    <rgb name=\"specular_reflectance\" value=\"" << rgb_text(tint, ", ") << "\"/>\n";
    body << "    <boolean name=\"nonlinear\" value=\"false\"/>\n";
    body << "  </bsdf>\n";
    rep.notes.push_back(
        "int_ior from the mean f0; specular_reflectance carries the f0 tint; "
        "roughplastic's internal scattering differs from a plain Lambert base");
  }
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION << ": GGX microfacet material fitted to the source -->\n";
  os << "<!-- conversion: " << markup_comment_text(t.conversion.summary()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << markup_comment_text(n) << " -->\n";
  os << "<scene version=\"3.0.0\">\n" << body.str() << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
