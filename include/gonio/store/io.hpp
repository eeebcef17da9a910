// Reading and writing sample files of every supported format behind one call, from one table of
// formats (sample_formats()): the input format is detected from content (OpenEXR store, MERL
// binary, ALTA text or binary, CSV), the output format from the extension (.exr store, .binary
// MERL, .csv).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/samples.hpp"
#include "gonio/store/table.hpp"

namespace gonio::store {

enum class SampleFormat { Csv, Merl, Alta, Store };
std::string to_string(SampleFormat f);

struct Dataset;
struct WriteOptions;

// One sample file format. How to add one: a SampleFormat, its reader (and writer) in its own
// file, then a line in kSampleFormats (src/store/io.cpp) at the place its content detection
// must be tried; detect_format, read_dataset, write_dataset and the command line's lists of
// formats and extensions follow from the table.
struct SampleFormatInfo {
  SampleFormat format;
  std::string_view name;                         // to_string: "store", "merl", "alta", "csv"
  std::string_view description;                  // "gonio store", "MERL binary", ...
  std::span<const std::string_view> extensions;  // written for these (lower case); empty: none
  // True when the first bytes of a file are of this format (tried in table order).
  bool (*detect)(std::span<const uint8_t> head);
  void (*read)(const std::filesystem::path& path, Dataset& into);
  // nullptr: the format is read only.
  void (*write)(const std::filesystem::path& path, const Dataset& data, const WriteOptions& opts);
};
std::span<const SampleFormatInfo> sample_formats();
// The format written for a lower-case extension (".exr"), or nullptr.
const SampleFormatInfo* format_for_extension(std::string_view extension);
// ".exr, .binary or .csv": the extensions write_dataset takes.
std::string writable_extensions();
// "gonio store, MERL binary, ALTA or CSV": the formats read_dataset reads.
std::string readable_formats();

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

// `notes`, when given, receives the Dataset's notes.
SampleSet read_samples(const std::filesystem::path& path,
                       std::vector<std::string>* notes = nullptr);
void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions& opts = {});

// Everything a data file can hold: scattered samples and/or tables, plus metadata.
struct Dataset {
  SampleFormat format = SampleFormat::Csv;
  std::optional<SampleSet> samples;
  std::optional<IsotropicTable> isotropic;
  std::optional<AnisotropicTable> anisotropic;
  nlohmann::json metadata = nlohmann::json::object();
  // What the reader changed or left out, one sentence each (ALTA rows brought onto the horizon or
  // skipped below it); empty when the file was taken as it is. Callers show these to the user.
  std::vector<std::string> notes;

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

}  // namespace gonio::store
