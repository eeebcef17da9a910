// Reading and writing sample files of every supported format behind one call: the input format
// is detected from content (OpenEXR store, MERL binary, ALTA text or binary, CSV), the output
// format from the extension (.exr store, .binary MERL, .csv).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "gonio/core/samples.hpp"
#include "gonio/store/table.hpp"

namespace gonio {

enum class SampleFormat { Csv, Merl, Alta, Store };
std::string to_string(SampleFormat f);

// Detects the format of an existing file from its first bytes; throws Error naming the file
// when it is none of the supported formats.
SampleFormat detect_format(const std::filesystem::path& path);

struct WriteOptions {
  // Declared maximum relative error for values without sigma (store encoding).
  std::optional<double> precision;
  // Quantisation step of sample angles in radians (store encoding).
  std::optional<double> angle_step;
  // When set, receives what the writer changed on the way (scattered samples averaged into MERL
  // cells, a channel repeated as R, G and B) for the caller to show.
  std::vector<std::string>* notes = nullptr;
};

SampleSet read_samples(const std::filesystem::path& path);
void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions& opts = {});

// Everything a data file can hold: scattered samples and/or tables, plus metadata.
struct Dataset {
  SampleFormat format = SampleFormat::Csv;
  std::optional<SampleSet> samples;
  std::optional<IsotropicTable> isotropic;
  std::optional<AnisotropicTable> anisotropic;
  nlohmann::json metadata = nlohmann::json::object();

  // The scattered samples when there are any, else the valid cells of a table.
  SampleSet to_samples() const;
};

Dataset read_dataset(const std::filesystem::path& path);

// A path's extension in lower case (the writers take OUT.EXR as OUT.exr).
std::string lower_extension(const std::filesystem::path& path);

// Writes by extension: .exr keeps every part, .binary needs (or bins into) a MERL table, .csv
// writes samples.
void write_dataset(const std::filesystem::path& path, const Dataset& data,
                   const WriteOptions& opts = {});

}  // namespace gonio
