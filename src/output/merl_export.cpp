// The MERL export: the material evaluated at every MERL cell centre, written as a .binary.
#include "gonio/output/merl_export.hpp"

#include "gonio/core/error.hpp"
#include "gonio/output/export.hpp"
#include "gonio/store/merl.hpp"

namespace gonio::output {

store::IsotropicTable tabulate_merl(const Brdf& brdf) {
  store::IsotropicTable t = store::IsotropicTable::make(brdf.channels());
  const std::size_t nc = brdf.channels().size();
  std::vector<double> fr(nc);
  // Cells below the horizon stay invalid.
  t.for_each_cell_above_horizon(
      [&](int, int, int, std::size_t idx, const Vec3& wi, const Vec3& wo) {
        brdf.eval(wi, wo, fr);
        for (std::size_t c = 0; c < nc; ++c) t.values[c][idx] = fr[c];
      });
  return t;
}

void write_merl_table(const std::filesystem::path& path, const Brdf& brdf) {
  store::IsotropicTable table = tabulate_merl(brdf);
  // MERL files hold R, G, B planes in that order.
  std::vector<double> idx(brdf.channels().size());
  for (std::size_t c = 0; c < idx.size(); ++c) idx[c] = static_cast<double>(c);
  const auto rgb = to_rgb(idx, brdf.channels());
  store::IsotropicTable out = table;
  out.channels = rgb_channels();
  out.values.clear();
  for (double c : rgb) out.values.push_back(table.values[static_cast<std::size_t>(c)]);
  out.sigma.clear();
  write_merl(path, out);
}

}  // namespace gonio::output
