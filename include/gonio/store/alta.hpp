// ALTA data files (text, and the binary variant): a '#'-prefixed header (#DIM, #PARAM_IN,
// #PARAM_OUT, #VS, ...) then rows of inputs and outputs. Supported input parametrizations:
// RUSIN_TH_TD_PD, RUSIN_TH_PH_TD_PD, ISOTROPIC_TL_TV_PROJ_DPHI, CARTESIAN,
// SPHERICAL_TL_PL_TV_PV; outputs INV_STERADIAN, INV_STERADIAN_COSINE_FACTOR (f_r cos theta_l),
// RGB_COLOR, XYZ_COLOR (channels X, Y, Z). Vertical segments: VS 1 (a radius, kept as sigma), VS 2
// (min and max; sigma is half the range).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

#include "gonio/core/samples.hpp"

namespace gonio {

SampleSet parse_alta(std::span<const uint8_t> bytes, const std::string& source);
SampleSet read_alta(const std::filesystem::path& path);

// Whether the start of a file looks like an ALTA header.
bool looks_like_alta(std::span<const uint8_t> head);

}  // namespace gonio
