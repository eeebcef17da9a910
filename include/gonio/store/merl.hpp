// The MERL BRDF database binary (.binary): three int32 dimensions {90, 90, 180}, then planar
// float64 channels R, G, B; physical f_r = stored * channel scale; negative marks invalid.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "gonio/store/table.hpp"

namespace gonio::store {

inline constexpr std::array<double, 3> kMerlScale = {1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0};
inline constexpr std::size_t kMerlFileSize = 12 + 3 * std::size_t{merl::kCells} * 8;

// Parses a whole file's bytes; `source` names it in errors (dimensions, size, non-finite values).
IsotropicTable parse_merl(std::span<const uint8_t> bytes, const std::string& source);
// Checks the header and the file size before reading the body.
IsotropicTable read_merl(const std::filesystem::path& path);

// MERL bytes of a MERL-layout table with 3 channels (or 1, written to all three). Invalid cells
// are written as -1.
std::vector<uint8_t> format_merl(const IsotropicTable& table);
void write_merl(const std::filesystem::path& path, const IsotropicTable& table);

}  // namespace gonio::store
