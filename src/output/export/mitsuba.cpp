// The Mitsuba 0.6 export: a scene XML holding one phong BSDF (normalized Phong).
#include <algorithm>
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"

namespace gonio::output::exporters {

void write_mitsuba(const MaterialDoc& doc, const std::filesystem::path& out,
                   const ExportOptions& opts, ExportReport& rep) {
  PhongTarget t = phong_target(doc, PhongVariant::Normalized, opts, rep.notes);
  if (std::any_of(t.model.ka.begin(), t.model.ka.end(), [](double v) { return v > 0; }))
    rep.notes.push_back("ambient ka dropped: the phong BSDF has no ambient term");
  const auto kd = to_rgb(t.model.kd, doc.channels), ks = to_rgb(t.model.ks, doc.channels);
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION
     << ": normalized Phong, f_r = kd / pi + ks (n + 2) / (2 pi) cos_r^n -->\n";
  os << "<!-- conversion: " << markup_comment_text(t.conversion.summary()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << markup_comment_text(n) << " -->\n";
  os << "<scene version=\"0.6.0\">\n";
  os << "  <bsdf type=\"phong\" id=\"" << markup_escape(opts.material_name) << "\">\n";
  os << "    <rgb name=\"diffuseReflectance\" value=\"" << rgb_text(kd, ", ") << "\"/>\n";
  os << "    <rgb name=\"specularReflectance\" value=\"" << rgb_text(ks, ", ") << "\"/>\n";
  os << "    <float name=\"exponent\" value=\"" << num(t.model.ns[0]) << "\"/>\n";
  os << "  </bsdf>\n";
  os << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
