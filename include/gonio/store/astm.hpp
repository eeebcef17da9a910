// ASTM E1392-style goniometric text files (the "ASTM" layout of the Cornell measurements, ALTA's
// data_io/astm and libbsdf's AstmReader): `KEY value` header lines (SAMPLE_NAME, NUM_POINTS, ...)
// ending in a `VARS` line naming the comma-separated columns, then one comma-separated row per
// sample. Angle columns come first, in radians: theta_i,phi_i,theta_s,phi_s (or three:
// theta_i,theta_s,phi_s, the incident azimuth 0); the others are values (f_r in 1/sr), one channel
// each, named by their column ("R", "G", "B", "550nm" with its wavelength, ...). Negative azimuths
// wrap by 2 pi. Malformed input (rows of the wrong width, text where a number belongs, non-finite
// values, polar angles outside [0, pi/2], a NUM_POINTS the rows do not match) is refused with an
// error naming the file and line.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "gonio/core/samples.hpp"

namespace gonio::store {

struct AstmContents {
  SampleSet samples;
  // The header's KEY value lines other than NUM_POINTS and VARS, as strings.
  nlohmann::json header = nlohmann::json::object();
};

// `source` names the file in errors ("file.astm:12: ...").
AstmContents parse_astm(std::span<const uint8_t> bytes, const std::string& source);
AstmContents read_astm(const std::filesystem::path& path);

// Whether the start of a file looks like an ASTM header: a first line `KEY value` with an upper
// case key and a VARS line in the head.
bool looks_like_astm(std::span<const uint8_t> head);

// The file's text: SOURCE gonio, the header's string entries (KEY value; keys upper case, no
// white space), NUM_POINTS, VARS theta_i,phi_i,theta_s,phi_s,<channels>, then the rows with
// enough digits to read back exactly. Channel names keep letters, digits, '_', '-' and '.' (others
// become '_'); R, G and B read back with gonio's RGB wavelengths, `<N>nm` columns with N nm.
std::string format_astm(const SampleSet& samples, const nlohmann::json& header = {});
void write_astm(const std::filesystem::path& path, const SampleSet& samples,
                const nlohmann::json& header = {});

}  // namespace gonio::store
