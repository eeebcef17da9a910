// The Mitsuba 0.6 export: a scene XML holding one phong BSDF (normalized Phong, fitted to the
// source with ka = 0, or copied from a normalized Phong source).
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"

namespace gonio::output::exporters {

void write_mitsuba(const ExportSource& src, const std::filesystem::path& out,
                   const ExportOptions& opts, ExportReport& rep) {
  const Target t = fit_target(src, "phong-normalized", opts, rep.notes);
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION
     << ": normalized Phong, f_r = kd / pi + ks (n + 2) / (2 pi) cos_r^n -->\n";
  os << "<!-- conversion: " << markup_comment_text(t.conversion.summary()) << " -->\n";
  if (t.conversion.fidelity >= 0)
    os << "<!-- " << markup_comment_text(t.conversion.fidelity_text()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << markup_comment_text(n) << " -->\n";
  os << "<scene version=\"0.6.0\">\n";
  os << "  <bsdf type=\"phong\" id=\"" << markup_escape(opts.material_name) << "\">\n";
  os << "    <rgb name=\"diffuseReflectance\" value=\"" << rgb_text(t.rgb("kd"), ", ") << "\"/>\n";
  os << "    <rgb name=\"specularReflectance\" value=\"" << rgb_text(t.rgb("ks"), ", ") << "\"/>\n";
  os << "    <float name=\"exponent\" value=\"" << num(t.value("ns")) << "\"/>\n";
  os << "  </bsdf>\n";
  os << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
