// open_material: analytic JSON materials and tabulated (MERL / store) materials behind one call.
#include "gonio/store/material_file.hpp"

#include <fstream>

#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/tabulated.hpp"

namespace gonio::store {

namespace {
bool looks_like_json(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  char c = 0;
  while (in.get(c))
    if (c != ' ' && c != '\n' && c != '\r' && c != '\t') break;
  return in && c == '{';
}
}  // namespace

BrdfPtr open_material(const std::filesystem::path& path) {
  if (looks_like_json(path)) return make_brdf(read_material(path));
  Dataset d = read_dataset(path);
  if (d.isotropic) return std::make_shared<TabulatedBrdf>(*d.isotropic);
  if (d.anisotropic) return std::make_shared<TabulatedBrdf>(*d.anisotropic);
  if (d.samples && !d.samples->empty())
    return std::make_shared<TabulatedBrdf>(bin_to_merl(*d.samples));
  throw Error(path.string() + ": holds no data to use as a material");
}

}  // namespace gonio::store
