// The Mitsuba 3 export: a scene XML holding a blendbsdf of a diffuse BSDF and a GGX
// roughconductor (fit model "mitsuba3": Mitsuba 3's own formulas), fitted to the source.
#include <algorithm>
#include <sstream>

#include "common.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"

namespace gonio::output::exporters {

void write_mitsuba3(const ExportSource& src, const std::filesystem::path& out,
                    const ExportOptions& opts, ExportReport& rep) {
  const Target t = fit_target(src, "mitsuba3", opts, rep.notes);
  const auto diffuse = t.rgb("diffuse"), specular = t.rgb("specular");
  // The fit holds the products (1 - weight) reflectance and weight specular_reflectance: the
  // weight that keeps both reflectances within [0, 1] when max diffuse + max specular <= 1.
  const double dmax = std::max({diffuse[0], diffuse[1], diffuse[2]});
  const double smax = std::max({specular[0], specular[1], specular[2]});
  const double weight = dmax + smax > 0 ? smax / (dmax + smax) : 0.5;
  std::array<double, 3> reflectance{}, spec_refl{};
  for (int c = 0; c < 3; ++c) {
    reflectance[c] = weight < 1 ? diffuse[c] / (1 - weight) : 0.0;
    spec_refl[c] = weight > 0 ? specular[c] / weight : 0.0;
  }
  if (dmax + smax > 1)
    rep.notes.push_back(
        "diffuse and specular reflectance sum above 1: the reflectances exceed 1 "
        "(Mitsuba renders them as written)");
  const std::string id = markup_escape(opts.material_name);
  std::ostringstream body;
  body << "  <bsdf type=\"blendbsdf\" id=\"" << id << "\">\n";
  body << "    <float name=\"weight\" value=\"" << num(weight) << "\"/>\n";
  body << "    <bsdf type=\"diffuse\">\n";
  body << "      <rgb name=\"reflectance\" value=\"" << rgb_text(reflectance, ", ") << "\"/>\n";
  body << "    </bsdf>\n";
  body << "    <bsdf type=\"roughconductor\">\n";
  body << "      <string name=\"distribution\" value=\"ggx\"/>\n";
  body << "      <float name=\"alpha\" value=\"" << num(t.value("alpha")) << "\"/>\n";
  body << "      <float name=\"eta\" value=\"" << num(t.value("eta")) << "\"/>\n";
  body << "      <float name=\"k\" value=\"0\"/>\n";
  body << "      <rgb name=\"specular_reflectance\" value=\"" << rgb_text(spec_refl, ", ")
       << "\"/>\n";
  body << "    </bsdf>\n";
  body << "  </bsdf>\n";
  std::ostringstream os;
  os << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  os << "<!-- gonio " << GONIO_VERSION << ": "
     << markup_comment_text(std::string(t.values.model->formula)) << " -->\n";
  os << "<!-- conversion: " << markup_comment_text(t.conversion.summary()) << " -->\n";
  if (t.conversion.fidelity >= 0)
    os << "<!-- " << markup_comment_text(t.conversion.fidelity_text()) << " -->\n";
  for (const auto& n : rep.notes) os << "<!-- note: " << markup_comment_text(n) << " -->\n";
  os << "<scene version=\"3.0.0\">\n" << body.str() << "</scene>\n";
  write_file(out, os.str());
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
