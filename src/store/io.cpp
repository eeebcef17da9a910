// Format detection and dispatch for sample files.
#include "gonio/store/io.hpp"

#include <cctype>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"
#include "gonio/store/alta.hpp"
#include "gonio/store/merl.hpp"
#include "gonio/store/store.hpp"

namespace gonio {

std::string to_string(SampleFormat f) {
  switch (f) {
    case SampleFormat::Csv:
      return "csv";
    case SampleFormat::Merl:
      return "merl";
    case SampleFormat::Alta:
      return "alta";
    case SampleFormat::Store:
      return "store";
  }
  return "unknown";
}

SampleFormat detect_format(const std::filesystem::path& path) {
  // A folder, a pipe or a device is no data file (reading a pipe would wait for a writer).
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw Error(path.string() + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  // Enough for an ALTA file's comments before its #DIM line.
  std::vector<uint8_t> head(65536);
  in.read(reinterpret_cast<char*>(head.data()), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  if (looks_like_exr(head.data(), head.size())) return SampleFormat::Store;
  if (head.size() >= 12) {
    bool dims = true;
    for (int k = 0; k < 3; ++k) {
      int32_t v;
      std::memcpy(&v, head.data() + 4 * k, 4);
      dims = dims && v >= 1 && v <= 65536;
    }
    if (dims) return SampleFormat::Merl;
  }
  if (looks_like_alta(head)) return SampleFormat::Alta;
  // A JSON document (a material, fit or plan) is no sample file: say so rather than what a CSV
  // reading of it would miss.
  const auto first = std::find_if(head.begin(), head.end(), [](uint8_t c) {
    return c != ' ' && c != '\t' && c != '\r' && c != '\n';
  });
  if (first != head.end() && (*first == '{' || *first == '['))
    throw Error(path.string() + ": a JSON document (a material, fit or plan?), not a data file " +
                "(a gonio store, MERL binary, ALTA or CSV file)");
  const bool binary = std::find(head.begin(), head.end(), uint8_t{0}) != head.end();
  if (binary || head.empty())
    throw Error(path.string() + ": unrecognised file format (not a gonio store, MERL binary, " +
                "ALTA or CSV file)");
  return SampleFormat::Csv;
}

SampleSet Dataset::to_samples() const {
  if (samples) return *samples;
  if (isotropic) return table_samples(*isotropic);
  if (anisotropic) return table_samples(*anisotropic);
  return SampleSet{};
}

Dataset read_dataset(const std::filesystem::path& path) {
  Dataset d;
  d.format = detect_format(path);
  switch (d.format) {
    case SampleFormat::Csv:
      d.samples = read_csv(path);
      break;
    case SampleFormat::Alta:
      d.samples = read_alta(path);
      break;
    case SampleFormat::Merl:
      d.isotropic = read_merl(path);
      break;
    case SampleFormat::Store: {
      StoreContents sc = read_store(path);
      d.samples = std::move(sc.samples);
      d.isotropic = std::move(sc.isotropic);
      d.anisotropic = std::move(sc.anisotropic);
      d.metadata = std::move(sc.metadata);
      break;
    }
  }
  return d;
}

SampleSet read_samples(const std::filesystem::path& path) {
  return read_dataset(path).to_samples();
}

namespace {
EncodeOptions encode_options(const WriteOptions& o) {
  EncodeOptions e;
  if (o.precision) e.precision = *o.precision;
  if (o.angle_step) e.angle_step = *o.angle_step;
  return e;
}

template <class F>
void with_path(const std::filesystem::path& path, F&& f) {
  try {
    f();
  } catch (const Error& e) {
    const std::string msg = e.what();
    if (msg.rfind(path.string(), 0) == 0) throw;
    throw Error(path.string() + ": " + msg);
  }
}
}  // namespace

// The extension in lower case: OUT.EXR is a store as OUT.exr is.
std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

void write_dataset(const std::filesystem::path& path, const Dataset& d, const WriteOptions& opts) {
  const std::string ext = lower_extension(path);
  with_path(path, [&] {
    if (ext == ".exr") {
      StoreContents sc;
      sc.samples = d.samples;
      sc.isotropic = d.isotropic;
      sc.anisotropic = d.anisotropic;
      sc.metadata = d.metadata;
      write_store(path, sc, encode_options(opts));
    } else if (ext == ".binary") {
      if (d.isotropic && d.isotropic->is_merl_layout()) {
        write_merl(path, *d.isotropic);
      } else {
        const SampleSet samples = d.to_samples();
        if (samples.size() == 0)
          throw Error("no samples to tabulate: a MERL file of them would hold no valid cell");
        const IsotropicTable t = bin_to_merl(samples);
        if (opts.notes) {
          std::size_t cells = 0;
          for (double v : t.values[0]) cells += cell_valid(v);
          opts.notes->push_back(std::to_string(samples.size()) +
                                " scattered samples averaged into " + std::to_string(cells) +
                                " MERL cells (read back at the cell centres)");
          if (samples.channel_count() == 1)
            opts.notes->push_back("channel " + samples.channels()[0].name +
                                  " written as R, G and B (MERL files hold RGB)");
        }
        write_merl(path, t);
      }
    } else if (ext == ".csv") {
      write_csv(path, d.to_samples());
    } else {
      throw Error("cannot write '" + ext + "' files (use .exr, .binary or .csv)");
    }
  });
}

void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions& opts) {
  Dataset d;
  d.samples = samples;
  write_dataset(path, d, opts);
}

}  // namespace gonio
