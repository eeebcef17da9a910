// One self-contained HTML report (no external resources; opens offline): the data summary, the
// fit table with uncertainties, inline SVG plots, preview renders as data: URIs, and the facts of
// an acquisition session. A tiny inline script records script errors and broken images into the
// page (#render-check) so a headless browser can check it.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "gonio/core/brdf.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::output {

struct ReportInputs {
  std::string title = "gonio report";
  std::string data_name;  // shown as the data's source
  SampleSet data;         // may be empty
  std::optional<MaterialDoc> fit;
  BrdfPtr measured;  // optional: a measured material rendered beside the fit
  nlohmann::json session = nlohmann::json::object();  // facts shown in a table (session_facts)
};

struct ReportOptions {
  int preview_size = 200;  // width and height of each preview render, 1 to kMaxRenderSize
  bool previews = true;

  // Throws InvalidOption naming the field out of its domain (preview_size).
  void validate() const;
};

// The extensions a report file may have (lower case, with the dot).
inline constexpr std::string_view kReportExtensions[] = {".html", ".htm"};
// Throws InvalidOption on field "output" (the file to write) unless `path` has one of
// kReportExtensions in any case, listing them.
void check_report_path(const std::filesystem::path& path);

// Facts of a session directory: the scalar fields of its top-level JSON files (name -> value,
// prefixed with the file's stem), the files and their sizes. Throws Error if it is not a
// directory.
nlohmann::json session_facts(const std::filesystem::path& dir);

// The page (options validated first).
std::string report_html(const ReportInputs& in, const ReportOptions& opts = {});
// Writes report_html to `path` (check_report_path first).
void write_report(const std::filesystem::path& path, const ReportInputs& in,
                  const ReportOptions& opts = {});

}  // namespace gonio::output
