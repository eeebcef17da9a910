// Tabulating any material into the MERL layout (90 theta_h x 90 theta_d x 180 phi_d cells,
// evaluated at the cell centres) and writing it as a MERL .binary file.
#pragma once

#include <filesystem>

#include "gonio/core/brdf.hpp"
#include "gonio/store/table.hpp"

namespace gonio::output {

// f_r at every cell centre; cells whose directions fall below the horizon are invalid (-1).
store::IsotropicTable tabulate_merl(const Brdf& brdf);

// Writes tabulate_merl(brdf) as a MERL .binary (three channels: R, G, B by name, one repeated,
// or three in order).
void write_merl_table(const std::filesystem::path& path, const Brdf& brdf);

}  // namespace gonio::output
