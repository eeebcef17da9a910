// Private to the store codec: a planar table payload's sigma mode, steps and grids, after the
// table header that encode_table writes (codec.cpp). `g` is the table as a grid of n0 slices of
// n1 x n2 cells (n2 periodic).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "format.hpp"
#include "gonio/store/codec.hpp"

namespace gonio::store::codec {

// Writes the sigma mode, value and sigma grids of `values` (and `sigma`, when not empty).
void encode_planar(ByteWriter& w, const GridDims& g, const std::vector<std::vector<double>>& values,
                   const std::vector<std::vector<double>>& sigma, const EncodeOptions& opts,
                   PrecisionInfo* info);

// Reads them back for `nc` channels of table codec `codec` (table_codec_known) and sigma mode
// `sigma_mode`; malformed data throws CorruptData.
void decode_planar(ByteReader& r, const GridDims& g, std::size_t nc, uint8_t codec,
                   uint8_t sigma_mode, std::vector<std::vector<double>>& values,
                   std::vector<std::vector<double>>& sigma);

}  // namespace gonio::store::codec
