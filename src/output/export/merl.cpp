// The MERL export: the source tabulated at the cell centres of a MERL .binary (merl_export.hpp).
#include "common.hpp"
#include "gonio/core/error.hpp"
#include "gonio/output/merl_export.hpp"

namespace gonio::output::exporters {

void write_merl(const ExportSource& source, const std::filesystem::path& out,
                const ExportOptions& /*opts*/, ExportReport& rep) {
  if (!source.material) throw Error("the merl format tabulates a material, not measured data");
  const MaterialDoc& doc = *source.material;
  const BrdfPtr src = make_brdf(doc);
  write_merl_table(out, *src);
  ConversionReport conv;
  conv.source = describe_source(doc);
  conv.target = "MERL table (90 x 90 x 180 cells, tabulated at cell centres)";
  conv.exact = true;
  rep.files.push_back(out);
  rep.conversion = conv;
}

}  // namespace gonio::output::exporters
