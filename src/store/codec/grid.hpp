// Private to the store codec: coding a 3D integer grid (slices x rows x periodic columns) of one
// or more channels with their validity states, as the table payloads hold them (value grids and
// sigma grids). grid_encoder.cpp writes the current codec version; grid_decoder.cpp reads every
// version of kCodecFeatures.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "format.hpp"
#include "predictor.hpp"

namespace gonio::store::codec {

// Codes the grids `q` (one per channel, n0 x n1 x n2 cells) with their states.
// `exps` (optional): per channel, the filled sigma exponent grid of a sigma-units value grid,
// whose neighbours `ratio` rescales. `known` (optional): per channel, states the decoder will
// already have (the sigma grid's, for the value grid). `row_varying`: whether slices may take
// row-varying weights (their fits cost most of the encoding time, so the encoder leaves them
// out of the sigma-units trials it discards).
std::vector<uint8_t> encode_grid(const GridDims& g, std::vector<std::vector<int32_t>> q,
                                 const std::vector<std::vector<uint8_t>>& state,
                                 std::vector<std::vector<int32_t>> exps = {},
                                 const RatioTable* ratio = nullptr,
                                 const std::vector<std::vector<uint8_t>>* known = nullptr,
                                 bool row_varying = true);

// Fills the cells that are not valid so that the predictor always sees values (the decoder
// fills identically, in the same scan order), as the encoder's codec version does.
void fill_cells(int32_t* qc, const uint8_t* st, const GridDims& g);

// Receives each decoded channel: its index, its n0 x n1 x n2 integers (cells that are not valid
// hold their fills) and states. The buffers are reused for the next channel.
using GridSink = std::function<void(std::size_t c, const int32_t* q, const uint8_t* st)>;

// Decodes a grid of `nc` channels written by table codec `codec` (table_codec_known), channel
// after channel, handing each to `sink`. `exps`: the sigma exponent grids of a sigma-units value
// grid (refilled here as the encoder did). `known`: per channel, states the reader already has.
// Malformed data throws CorruptData.
void decode_grid(std::span<const uint8_t> data, const GridDims& g, std::size_t nc, uint8_t codec,
                 const GridSink& sink, std::vector<std::vector<int32_t>>* exps = nullptr,
                 const RatioTable* ratio = nullptr,
                 const std::vector<std::vector<uint8_t>>* known = nullptr);

}  // namespace gonio::store::codec
