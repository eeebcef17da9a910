// Format detection and dispatch for sample files.
#include "gonio/store/io.hpp"

#include <fstream>

#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"

namespace gonio {

std::string to_string(SampleFormat f) {
  switch (f) {
    case SampleFormat::Csv: return "csv";
    case SampleFormat::Merl: return "merl";
    case SampleFormat::Alta: return "alta";
    case SampleFormat::Store: return "store";
  }
  return "unknown";
}

SampleFormat detect_format(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  return SampleFormat::Csv;
}

SampleSet read_samples(const std::filesystem::path& path) {
  switch (detect_format(path)) {
    case SampleFormat::Csv: return read_csv(path);
    default: break;
  }
  throw Error(path.string() + ": format not supported yet");
}

void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions&) {
  if (path.extension() == ".csv") return write_csv(path, samples);
  throw Error(path.string() + ": cannot write '" + path.extension().string() +
              "' files (use .csv)");
}

}  // namespace gonio
