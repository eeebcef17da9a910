// Sub-commands of the store group: `info` (what a data file holds) and `convert` (between the
// store, CSV, MERL and ALTA formats).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "commands.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/store.hpp"

using namespace gonio::store;

namespace gonio::cli {

namespace {

nlohmann::json range_of(std::span<const double> v, bool valid_only) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  std::size_t n = 0;
  for (double x : v) {
    if (valid_only && !cell_valid(x)) continue;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    ++n;
  }
  if (!n) return nullptr;
  return {lo, hi};
}

nlohmann::json describe(const std::filesystem::path& path) {
  nlohmann::json j;
  const SampleFormat fmt = detect_format(path);
  j["file"] = path.string();
  j["format"] = to_string(fmt);
  j["size_bytes"] = std::filesystem::file_size(path);
  if (fmt == SampleFormat::Store) {
    const StoreSummary s = inspect_store(path);
    j["store_version"] = std::to_string(s.version_major) + "." + std::to_string(s.version_minor);
    j["metadata"] = s.metadata;
    nlohmann::json parts = nlohmann::json::array();
    for (const auto& p : s.parts)
      parts.push_back({{"kind", p.kind},
                       {"payload_bytes", p.payload_bytes},
                       {"summary", p.summary},
                       {"precision", p.precision}});
    j["parts"] = parts;
    nlohmann::json prec = nlohmann::json::object();
    for (const auto& p : s.parts) prec[p.kind] = p.precision;
    j["precision"] = prec;
  } else if (fmt == SampleFormat::Merl) {
    j["precision"] = "float64 values as stored (exact)";
  } else {
    j["precision"] = "as written in the text file";
  }
  const Dataset d = read_dataset(path);
  print_read_notes(d.notes);
  if (!d.metadata.empty() && !j.contains("metadata")) j["metadata"] = d.metadata;
  auto table_info = [&](const char* kind, const std::vector<Channel>& ch,
                        const std::vector<std::vector<double>>& values, nlohmann::json dims) {
    nlohmann::json t{{"kind", kind}, {"dims", dims}, {"channels", channels_json(ch)}};
    // Cells valid in every channel.
    std::size_t valid = 0;
    if (!values.empty())
      for (std::size_t i = 0; i < values[0].size(); ++i) {
        bool all = true;
        for (const auto& v : values) all = all && cell_valid(v[i]);
        valid += all;
      }
    t["cells"] = values.empty() ? 0 : values[0].size();
    t["valid_cells"] = valid;
    nlohmann::json ranges = nlohmann::json::object();
    for (std::size_t c = 0; c < ch.size(); ++c) ranges[ch[c].name] = range_of(values[c], true);
    t["value_range"] = ranges;
    return t;
  };
  nlohmann::json tables = nlohmann::json::array();
  if (d.isotropic)
    tables.push_back(
        table_info("isotropic", d.isotropic->channels, d.isotropic->values,
                   {d.isotropic->n_theta_h, d.isotropic->n_theta_d, d.isotropic->n_phi_d}));
  if (d.anisotropic)
    tables.push_back(table_info("anisotropic", d.anisotropic->channels, d.anisotropic->values,
                                {d.anisotropic->n_theta_i, d.anisotropic->n_phi_i,
                                 d.anisotropic->n_theta_o, d.anisotropic->n_phi_o}));
  if (!tables.empty()) j["tables"] = tables;

  const SampleSet s = d.to_samples();
  j["channels"] = channels_json(s.channels());
  j["samples"] = s.size();
  j["samples_from"] = d.samples ? "scattered samples" : "valid table cells (cell centres)";
  j["has_sigma"] = s.has_sigma();
  auto deg_range = [&](std::span<const double> v) -> nlohmann::json {
    auto r = range_of(v, false);
    if (r.is_null()) return r;
    return {rad_to_deg(r[0].get<double>()), rad_to_deg(r[1].get<double>())};
  };
  j["coverage_deg"] = {{"theta_i", deg_range(s.theta_i())},
                       {"phi_i", deg_range(s.phi_i())},
                       {"theta_o", deg_range(s.theta_o())},
                       {"phi_o", deg_range(s.phi_o())}};
  nlohmann::json ranges = nlohmann::json::object();
  for (std::size_t c = 0; c < s.channel_count(); ++c)
    ranges[s.channels()[c].name] = range_of(s.value(c), false);
  j["value_range"] = ranges;
  return j;
}

void print_text(const nlohmann::json& j) {
  auto& o = std::cout;
  o << j["file"].get<std::string>() << "\n";
  o << "  format:    " << j["format"].get<std::string>();
  if (j.contains("store_version"))
    o << " (store version " << j["store_version"].get<std::string>() << ")";
  o << "\n  size:      " << j["size_bytes"].get<std::size_t>() << " bytes\n";
  o << "  channels: ";
  for (const auto& c : j["channels"]) {
    o << " " << c["name"].get<std::string>();
    if (c.contains("wavelength_nm")) o << " (" << c["wavelength_nm"].get<double>() << " nm)";
  }
  o << "\n  samples:   " << j["samples"].get<std::size_t>() << " ("
    << j["samples_from"].get<std::string>() << ")"
    << (j["has_sigma"].get<bool>() ? ", with sigma" : "") << "\n";
  if (j.contains("tables"))
    for (const auto& t : j["tables"])
      o << "  table:     " << t["kind"].get<std::string>() << " " << t["dims"].dump() << ", "
        << t["valid_cells"].get<std::size_t>() << " of " << t["cells"].get<std::size_t>()
        << " cells valid\n";
  o << "  coverage (deg):";
  for (const auto& [k, v] : j["coverage_deg"].items()) o << " " << k << " " << v.dump();
  o << "\n  f_r range (1/sr):";
  for (const auto& [k, v] : j["value_range"].items()) o << " " << k << " " << v.dump();
  o << "\n  precision: " << j["precision"].dump() << "\n";
  if (j.contains("metadata") && !j["metadata"].empty()) {
    o << "  metadata:\n";
    for (const auto& [k, v] : j["metadata"].items()) o << "    " << k << ": " << v.dump() << "\n";
  }
}

}  // namespace

void register_store_commands(CLI::App& app) {
  struct InfoArgs {
    std::string file;
    bool json = false;
  };
  auto info = std::make_shared<InfoArgs>();
  auto* i = app.add_subcommand("info",
                               "Describe a data file: format, channels, samples, coverage, "
                               "value range, precision, size, metadata");
  i->add_option("FILE", info->file, readable_formats() + " file")->required();
  i->add_flag("--json", info->json, "print one JSON document");
  i->callback([info] {
    const auto j = describe(info->file);
    if (info->json)
      std::cout << j.dump(2) << "\n";
    else
      print_text(j);
  });

  struct ConvertArgs {
    std::string in, out;
    std::optional<double> precision;
  };
  auto conv = std::make_shared<ConvertArgs>();
  // The formats and their extensions come from the table of sample formats (store/io.hpp).
  std::string written;
  for (const SampleFormatInfo& f : sample_formats())
    for (std::string_view e : f.write ? f.extensions : std::span<const std::string_view>{})
      written += (written.empty() ? "" : ", ") + std::string(e) + " " + std::string(f.description);
  auto* c = app.add_subcommand("convert",
                               "Convert between formats: input detected by content, "
                               "output by extension (" +
                                   written + ")");
  c->add_option("IN", conv->in, "input file (" + readable_formats() + ")")->required();
  c->add_option("OUT", conv->out, "output file (" + writable_extensions() + ")")->required();
  c->add_option("--precision", conv->precision,
                "maximum relative error kept where the data has no sigma, in [1e-7, 0.5] "
                "(default 1e-4)");
  c->callback([conv] {
    if (conv->precision && !(*conv->precision >= 1e-7 && *conv->precision <= 0.5))
      throw UsageError("--precision must be in [1e-7, 0.5]");
    const std::string ext = lower_extension(conv->out);
    if (!format_for_extension(ext))
      throw UsageError("cannot write '" + ext + "' files: OUT must end in " +
                       writable_extensions());
    const Dataset d = read_dataset(conv->in);
    print_read_notes(d.notes);
    WriteOptions opts;
    opts.precision = conv->precision;
    std::vector<std::string> notes;
    opts.notes = &notes;
    write_dataset(conv->out, d, opts);
    for (const auto& n : notes) std::cerr << "gonio convert: note: " << n << "\n";
    std::cerr << "gonio convert: " << conv->in << " (" << to_string(d.format) << ") -> "
              << conv->out << " (" << std::filesystem::file_size(conv->out) << " bytes)\n";
  });
}

}  // namespace gonio::cli
