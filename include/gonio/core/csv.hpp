// CSV sample files (docs/conventions.md): angles in degrees, f_r per channel in 1/sr, optional
// sigma_<channel> columns. Readers report file, line and reason; nothing is dropped silently.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "gonio/core/samples.hpp"

namespace gonio {

struct CsvReadOptions {
  // Accept negative f_r values (noise around zero). A file can also say so itself with a
  // comment line "# allow_negative: true".
  bool allow_negative = false;
};

// Parses CSV text; `source` names it in error messages ("file.csv:12: ...").
SampleSet parse_csv(std::string_view text, const std::string& source, CsvReadOptions opts = {});
SampleSet read_csv(const std::filesystem::path& path, CsvReadOptions opts = {});

// Writes the header, an optional comment block, and one line per sample with enough digits to
// round-trip doubles exactly.
std::string format_csv(const SampleSet& samples);
void write_csv(const std::filesystem::path& path, const SampleSet& samples);

}  // namespace gonio
