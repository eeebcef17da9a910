// ALTA data files (text, and the binary variant): a '#'-prefixed header (#DIM, #PARAM_IN,
// #PARAM_OUT, #VS, ...) then rows of inputs and outputs. Supported input parametrizations:
// RUSIN_TH_TD_PD, RUSIN_TH_PH_TD_PD, ISOTROPIC_TL_TV_PROJ_DPHI, CARTESIAN,
// SPHERICAL_TL_PL_TV_PV; outputs INV_STERADIAN, INV_STERADIAN_COSINE_FACTOR (f_r cos theta_l),
// RGB_COLOR, XYZ_COLOR (channels X, Y, Z). Vertical segments: VS 1 (a radius, kept as sigma), VS 2
// (min and max; sigma is half the range).
// Angles may lie up to kAltaAngleTolerance outside their ranges (rounding, as theta_v computed
// from its projections at the horizon): such rows are brought onto the range's end and kept.
// Rows further out are refused with an error naming the line. Rows whose directions lie below
// the horizon are skipped; the AltaReadReport counts them and names the first.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/samples.hpp"

namespace gonio::store {

// How far (radians) an angle may lie outside its range and still be taken as on its end; a
// direction may lie this far below the horizon and still be taken as on it.
inline constexpr double kAltaAngleTolerance = 1e-6;

// What the reader did with a file's rows, for the caller to show.
struct AltaReadReport {
  std::string source;
  std::size_t rows = 0;             // data rows in the file
  std::size_t clamped = 0;          // rows brought onto the horizon or into their ranges (kept)
  std::size_t below_horizon = 0;    // rows skipped, their directions below the horizon
  std::string first_below_horizon;  // where the first skipped row is ("FILE:LINE")
  // One sentence per kind of change ("FILE: 2 rows of 7 skipped: ..."); empty when every row
  // was kept as it is.
  std::vector<std::string> notes() const;
};

// `report`, when given, receives what the reader did with the rows.
SampleSet parse_alta(std::span<const uint8_t> bytes, const std::string& source,
                     AltaReadReport* report = nullptr);
SampleSet read_alta(const std::filesystem::path& path, AltaReadReport* report = nullptr);

// Whether the start of a file looks like an ALTA header.
bool looks_like_alta(std::span<const uint8_t> head);

}  // namespace gonio::store
