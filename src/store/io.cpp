// The table of sample file formats, and format detection and dispatch through it.
#include "gonio/store/io.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"
#include "gonio/store/alta.hpp"
#include "gonio/store/merl.hpp"
#include "gonio/store/store.hpp"

namespace gonio::store {

namespace {

EncodeOptions encode_options(const WriteOptions& o) {
  EncodeOptions e;
  if (o.precision) e.precision = *o.precision;
  if (o.angle_step) e.angle_step = *o.angle_step;
  return e;
}

bool detect_store(std::span<const uint8_t> head) {
  return looks_like_exr(head.data(), head.size());
}
void read_store_file(const std::filesystem::path& path, Dataset& d) {
  StoreContents sc = read_store(path);
  d.samples = std::move(sc.samples);
  d.isotropic = std::move(sc.isotropic);
  d.anisotropic = std::move(sc.anisotropic);
  d.metadata = std::move(sc.metadata);
}
void write_store_file(const std::filesystem::path& path, const Dataset& d,
                      const WriteOptions& opts) {
  StoreContents sc;
  sc.samples = d.samples;
  sc.isotropic = d.isotropic;
  sc.anisotropic = d.anisotropic;
  sc.metadata = d.metadata;
  write_store(path, sc, encode_options(opts));
}

// A MERL binary opens with its three table dimensions as 32-bit integers.
bool detect_merl(std::span<const uint8_t> head) {
  if (head.size() < 12) return false;
  bool dims = true;
  for (int k = 0; k < 3; ++k) {
    int32_t v;
    std::memcpy(&v, head.data() + 4 * k, 4);
    dims = dims && v >= 1 && v <= 65536;
  }
  return dims;
}
void read_merl_file(const std::filesystem::path& path, Dataset& d) {
  d.isotropic = read_merl(path);
}
void write_merl_file(const std::filesystem::path& path, const Dataset& d,
                     const WriteOptions& opts) {
  if (d.isotropic && d.isotropic->is_merl_layout()) {
    write_merl(path, *d.isotropic);
    return;
  }
  const SampleSet samples = d.to_samples();
  if (samples.size() == 0)
    throw Error("no samples to tabulate: a MERL file of them would hold no valid cell");
  const IsotropicTable t = bin_to_merl(samples);
  if (opts.notes) {
    std::size_t cells = 0;
    for (double v : t.values[0]) cells += cell_valid(v);
    opts.notes->push_back(std::to_string(samples.size()) + " scattered samples averaged into " +
                          std::to_string(cells) + " MERL cells (read back at the cell centres)");
    if (samples.channel_count() == 1)
      opts.notes->push_back("channel " + samples.channels()[0].name +
                            " written as R, G and B (MERL files hold RGB)");
  }
  write_merl(path, t);
}

bool detect_alta(std::span<const uint8_t> head) {
  return looks_like_alta(head);
}
void read_alta_file(const std::filesystem::path& path, Dataset& d) {
  AltaReadReport report;
  d.samples = read_alta(path, &report);
  d.notes = report.notes();
}

bool is_json(std::span<const uint8_t> head) {
  const auto first = std::find_if(head.begin(), head.end(), [](uint8_t c) {
    return c != ' ' && c != '\t' && c != '\r' && c != '\n';
  });
  return first != head.end() && (*first == '{' || *first == '[');
}
// Text that is no JSON document (a material, fit or plan is no sample file).
bool detect_csv(std::span<const uint8_t> head) {
  return !head.empty() && std::find(head.begin(), head.end(), uint8_t{0}) == head.end() &&
         !is_json(head);
}
void read_csv_file(const std::filesystem::path& path, Dataset& d) {
  d.samples = read_csv(path);
}
void write_csv_file(const std::filesystem::path& path, const Dataset& d, const WriteOptions&) {
  write_csv(path, d.to_samples());
}

constexpr std::string_view kStoreExtensions[] = {".exr"};
constexpr std::string_view kMerlExtensions[] = {".binary"};
constexpr std::string_view kCsvExtensions[] = {".csv"};

// The sample file formats, in the order their detection is tried (CSV, the text fallback, last).
// How to add one: see SampleFormatInfo in gonio/store/io.hpp.
constexpr SampleFormatInfo kSampleFormats[] = {
    {SampleFormat::Store, "store", "gonio store", kStoreExtensions, detect_store, read_store_file,
     write_store_file},
    {SampleFormat::Merl, "merl", "MERL binary", kMerlExtensions, detect_merl, read_merl_file,
     write_merl_file},
    {SampleFormat::Alta, "alta", "ALTA", {}, detect_alta, read_alta_file, nullptr},
    {SampleFormat::Csv, "csv", "CSV", kCsvExtensions, detect_csv, read_csv_file, write_csv_file},
};

const SampleFormatInfo& info_of(SampleFormat f) {
  for (const SampleFormatInfo& info : kSampleFormats)
    if (info.format == f) return info;
  throw Error("internal: sample format without a table entry");
}

// "a, b or c".
std::string listed(const std::vector<std::string>& items) {
  std::string out;
  for (std::size_t k = 0; k < items.size(); ++k)
    out += (k == 0 ? "" : k + 1 == items.size() ? " or " : ", ") + items[k];
  return out;
}

}  // namespace

std::span<const SampleFormatInfo> sample_formats() {
  return kSampleFormats;
}

const SampleFormatInfo* format_for_extension(std::string_view extension) {
  for (const SampleFormatInfo& info : kSampleFormats)
    if (info.write)
      for (std::string_view e : info.extensions)
        if (e == extension) return &info;
  return nullptr;
}

std::string writable_extensions() {
  std::vector<std::string> out;
  for (const SampleFormatInfo& info : kSampleFormats)
    if (info.write)
      for (std::string_view e : info.extensions) out.emplace_back(e);
  return listed(out);
}

std::string readable_formats() {
  std::vector<std::string> out;
  for (const SampleFormatInfo& info : kSampleFormats) out.emplace_back(info.description);
  return listed(out);
}

std::string to_string(SampleFormat f) {
  return std::string(info_of(f).name);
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
  for (const SampleFormatInfo& info : kSampleFormats)
    if (info.detect(head)) return info.format;
  // Say what a JSON document is rather than what a CSV reading of it would miss.
  if (is_json(head))
    throw Error(path.string() + ": a JSON document (a material, fit or plan?), not a data file " +
                "(a " + readable_formats() + " file)");
  throw Error(path.string() + ": unrecognised file format (not a " + readable_formats() + " file)");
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
  info_of(d.format).read(path, d);
  return d;
}

SampleSet read_samples(const std::filesystem::path& path, std::vector<std::string>* notes) {
  Dataset d = read_dataset(path);
  if (notes) notes->insert(notes->end(), d.notes.begin(), d.notes.end());
  return d.to_samples();
}

namespace {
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
    const SampleFormatInfo* info = format_for_extension(ext);
    if (!info) throw Error("cannot write '" + ext + "' files (use " + writable_extensions() + ")");
    info->write(path, d, opts);
  });
}

void write_samples(const std::filesystem::path& path, const SampleSet& samples,
                   const WriteOptions& opts) {
  Dataset d;
  d.samples = samples;
  write_dataset(path, d, opts);
}

}  // namespace gonio::store
