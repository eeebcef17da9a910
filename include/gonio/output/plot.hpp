// Plots of measured samples against a fitted material: polar plots of in-plane slices at several
// incidence angles (measured points with 1-sigma bars, the fitted curve per channel, radius
// log10 f_r) and theta_h x theta_d images of the data and of the fit (phi_d averaged). Written
// as SVG directly; PNG by rendering that SVG in headless Chromium. The plot file types are one
// table (plot_file_types()).
#pragma once

#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/samples.hpp"

namespace gonio::output {

// The most incidence slices a plot draws.
inline constexpr std::size_t kMaxPlotSlices = 6;

struct PlotOptions {
  // Incidence angles of the slices (degrees, each in [0, 90), at most kMaxPlotSlices); empty: up
  // to four chosen from the data.
  std::vector<double> incidence_deg;
  double theta_tolerance_deg = 2.5;  // |theta_i - slice angle| for a sample to count; >= 0
  double plane_tolerance_deg = 3.0;  // distance of dphi from 0 or 180 degrees; >= 0
  double decades = 3.0;              // radial range below the largest value; > 0
  int max_points_per_slice = 400;    // evenly thinned beyond this; >= 1
  std::string title = "gonio";

  // Throws InvalidOption naming the first field out of its domain.
  void validate() const;
};

// What went into a plot (for tests and the report).
struct PlotSummary {
  std::vector<double> incidence_deg;
  std::vector<std::size_t> points_per_slice;
  std::size_t curves = 0;  // fitted polylines drawn
};

// The plot file types write_plot writes, chosen by the file's extension.
enum class PlotFileType { Svg, Png };
struct PlotFileTypeInfo {
  PlotFileType type;
  std::string_view extension;    // lower case, with the dot
  std::string_view description;  // one line
};
std::span<const PlotFileTypeInfo> plot_file_types();
// The type of `path` from its extension in any case; InvalidOption on field "output" (the file
// to write) for another extension, listing the known ones.
PlotFileType plot_file_type(const std::filesystem::path& path);

// The SVG document (options validated first). `fit` may be null (measured points only); `data` may
// be empty (curves only).
std::string plot_svg(const SampleSet& data, const Brdf* fit, const PlotOptions& opts = {},
                     PlotSummary* summary = nullptr);

// Writes .svg, or .png through Chromium (/usr/bin/chromium, or $GONIO_CHROMIUM), as
// plot_file_type chooses; Error when Chromium is missing or fails.
PlotSummary write_plot(const std::filesystem::path& path, const SampleSet& data, const Brdf* fit,
                       const PlotOptions& opts = {});

// Renders an SVG document to a PNG of width x height pixels with headless Chromium.
void svg_to_png(const std::string& svg, int width, int height, const std::filesystem::path& png);

// Path of the Chromium executable to use ($GONIO_CHROMIUM or /usr/bin/chromium); empty if absent.
std::filesystem::path chromium_path();
// Runs Chromium headless with the flags an offline, sandbox-free run needs plus `args`, with a
// fresh profile directory and a time limit; returns the exit status and captures stdout/stderr.
int run_chromium(const std::vector<std::string>& args, std::string* out, std::string* err,
                 int timeout_seconds = 60);

}  // namespace gonio::output
