// Reading and writing sample files of every supported format behind one call: the input format
// is detected from content (OpenEXR store, MERL binary, ALTA text, CSV), the output format from
// the extension (.exr store, .binary MERL, .csv).
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "gonio/core/samples.hpp"

namespace gonio {

enum class SampleFormat { Csv, Merl, Alta, Store };
std::string to_string(SampleFormat f);

// Detects the format of an existing file from its first bytes; throws Error naming the file
// when it is none of the supported formats.
SampleFormat detect_format(const std::filesystem::path& path);

struct WriteOptions {
  // Declared maximum relative error for values without sigma (store encoding).
  std::optional<double> precision;
};

SampleSet read_samples(const std::filesystem::path& path);
void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions& opts = {});

}  // namespace gonio
