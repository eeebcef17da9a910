// Opens any material file as a Brdf: a material JSON (an analytic model) through core's
// read_material / make_brdf, a MERL binary or a store file as a tabulated material (a store with
// only scattered samples is binned into a MERL-layout table first).
#pragma once

#include <filesystem>

#include "gonio/core/brdf.hpp"

namespace gonio::store {

BrdfPtr open_material(const std::filesystem::path& path);

}  // namespace gonio::store
