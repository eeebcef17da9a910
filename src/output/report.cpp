// The HTML report: plain HTML and CSS with inline SVG and data: URI images; its options' checks.
#include "gonio/output/report.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <memory>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/render.hpp"
#include "gonio/store/io.hpp"
#include "option_text.hpp"

namespace gonio::output {

namespace {

std::string fmt(double v, int digits = 5) {
  if (!std::isfinite(v)) return v > 0 ? "&#8734;" : "n/a";
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

std::string json_scalar(const nlohmann::json& j) {
  if (j.is_string()) return j.get<std::string>();
  if (j.is_number_float()) return fmt(j.get<double>(), 6);
  return j.dump();
}

// Rows "name | value per channel +- stddev" for every parameter of the fit.
std::string fit_table(const MaterialDoc& doc) {
  std::ostringstream os;
  os << "<table class=\"fit\"><tr><th>parameter</th>";
  for (const Channel& c : doc.channels) os << "<th>" << markup_escape(c.name) << "</th>";
  os << "</tr>\n";
  for (auto it = doc.params.begin(); it != doc.params.end(); ++it) {
    os << "<tr><td>" << markup_escape(it.key()) << "</td>";
    const nlohmann::json* sd = doc.stddev.is_object() && doc.stddev.contains(it.key())
                                   ? &doc.stddev.at(it.key())
                                   : nullptr;
    for (std::size_t c = 0; c < doc.channels.size(); ++c) {
      const nlohmann::json& v =
          it.value().is_array() && c < it.value().size() ? it.value()[c] : it.value();
      if (!it.value().is_array() && c > 0) {
        os << "<td class=\"shared\">(shared)</td>";
        continue;
      }
      os << "<td>" << (v.is_number() ? fmt(v.get<double>()) : markup_escape(v.dump()));
      if (sd) {
        const nlohmann::json& s = sd->is_array() && c < sd->size() ? (*sd)[c] : *sd;
        if (s.is_number())
          os << " &#177; " << fmt(s.get<double>(), 2);
        else if (s.is_null())
          os << " &#177; &#8734;";
      }
      os << "</td>";
    }
    os << "</tr>\n";
  }
  os << "</table>\n";
  if (doc.fit) {
    const FitInfo& f = *doc.fit;
    os << "<table class=\"facts\">";
    os << "<tr><td>model</td><td>" << markup_escape(doc.model) << " " << markup_escape(doc.variant)
       << "</td></tr>";
    os << "<tr><td>loss</td><td>" << markup_escape(f.loss) << "</td></tr>";
    os << "<tr><td>cost</td><td>" << fmt(f.cost) << "</td></tr>";
    os << "<tr><td>RMSE of y</td><td>" << fmt(f.rmse_y) << "</td></tr>";
    os << "<tr><td>samples</td><td>" << f.samples << "</td></tr>";
    os << "<tr><td>iterations</td><td>" << f.iterations << "</td></tr>";
    os << "<tr><td>converged</td><td>" << (f.converged ? "yes" : "no") << "</td></tr>";
    os << "<tr><td>seconds</td><td>" << fmt(f.seconds, 3) << "</td></tr>";
    for (const auto& w : f.warnings)
      os << "<tr><td>warning</td><td>" << markup_escape(w) << "</td></tr>";
    os << "</table>\n";
  }
  return os.str();
}

std::string img_tag(const Image& img, const std::string& alt) {
  return "<figure><img alt=\"" + markup_escape(alt) + "\" width=\"" + std::to_string(img.width()) +
         "\" height=\"" + std::to_string(img.height()) + "\" src=\"" +
         data_uri("image/png", encode_png(img)) + "\"><figcaption>" + markup_escape(alt) +
         "</figcaption></figure>\n";
}

}  // namespace

void ReportOptions::validate() const {
  if (preview_size < 1 || preview_size > kMaxRenderSize)
    throw InvalidOption("preview_size", "must be between 1 and " + std::to_string(kMaxRenderSize) +
                                            " pixels, got " + std::to_string(preview_size));
}

void check_report_path(const std::filesystem::path& path) {
  const std::string ext = store::lower_extension(path);
  for (std::string_view known : kReportExtensions)
    if (known == ext) return;
  throw InvalidOption(
      "output",
      path.string() + ": unknown report type '" + ext + "' (use " +
          join_names(kReportExtensions, [](std::string_view e) { return std::string(e); }) + ")");
}

nlohmann::json session_facts(const std::filesystem::path& dir) {
  if (!std::filesystem::is_directory(dir)) throw Error(dir.string() + ": not a session directory");
  nlohmann::json facts = nlohmann::json::object();
  nlohmann::json files = nlohmann::json::object();
  std::vector<std::filesystem::path> entries;
  for (const auto& e : std::filesystem::directory_iterator(dir)) entries.push_back(e.path());
  std::sort(entries.begin(), entries.end());
  for (const auto& p : entries) {
    if (!std::filesystem::is_regular_file(p)) continue;
    files[p.filename().string()] = std::filesystem::file_size(p);
    if (p.extension() != ".json" || std::filesystem::file_size(p) > (4u << 20)) continue;
    std::ifstream in(p);
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.is_object()) continue;
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.value().is_primitive())
        facts[p.stem().string() + "." + it.key()] = it.value();
      else if (it.value().is_object())
        for (auto jt = it.value().begin(); jt != it.value().end(); ++jt)
          if (jt.value().is_primitive())
            facts[p.stem().string() + "." + it.key() + "." + jt.key()] = jt.value();
    }
  }
  facts["files"] = files;
  return facts;
}

std::string report_html(const ReportInputs& in, const ReportOptions& opts) {
  opts.validate();
  std::ostringstream os;
  os << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  os << "<title>" << markup_escape(in.title) << "</title>\n";
  // Error recording first, so that it sees everything after it.
  // Script errors, rejected promises, resources that fail to load and console.error calls all
  // count as errors.
  os << "<script>\nwindow.__gonioErrors = [];\n"
        "window.addEventListener('error', function (e) {\n"
        "  var t = e.target;\n"
        "  window.__gonioErrors.push(t && t !== window && (t.src || t.href)\n"
        "      ? 'failed to load ' + (t.src || t.href) : String(e.message));\n"
        "}, true);\n"
        "window.addEventListener('unhandledrejection', function (e) {\n"
        "  window.__gonioErrors.push('unhandled rejection: ' + String(e.reason));\n"
        "});\n"
        "(function () {\n"
        "  var original = console.error;\n"
        "  console.error = function () {\n"
        "    window.__gonioErrors.push('console.error: ' + Array.prototype.join.call(arguments, ' "
        "'));\n"
        "    return original.apply(console, arguments);\n"
        "  };\n"
        "})();\n"
        "</script>\n";
  os << "<style>\nbody{font-family:sans-serif;margin:24px;color:#222;max-width:1280px}\n"
        "table{border-collapse:collapse;margin:8px 0 16px}\n"
        "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}\n"
        "th{background:#f2f2f2}td.shared{color:#999}\n"
        "figure{display:inline-block;margin:0 12px 12px 0}figcaption{font-size:12px;color:#555}\n"
        "svg{max-width:100%;height:auto}\n</style>\n</head>\n<body>\n";
  os << "<h1>" << markup_escape(in.title) << "</h1>\n";

  if (!in.data.empty()) {
    const SampleSet& d = in.data;
    double ti_max = 0, to_max = 0;
    for (std::size_t i = 0; i < d.size(); ++i) {
      ti_max = std::max(ti_max, d.theta_i()[i]);
      to_max = std::max(to_max, d.theta_o()[i]);
    }
    os << "<h2>Data</h2>\n<table class=\"facts\">";
    os << "<tr><td>source</td><td>" << markup_escape(in.data_name) << "</td></tr>";
    os << "<tr><td>samples</td><td>" << d.size() << "</td></tr>";
    os << "<tr><td>channels</td><td>";
    for (const Channel& c : d.channels()) {
      os << markup_escape(c.name);
      if (c.wavelength_nm) os << " (" << fmt(*c.wavelength_nm, 4) << " nm)";
      os << " ";
    }
    os << "</td></tr>";
    os << "<tr><td>uncertainties</td><td>" << (d.has_sigma() ? "1-sigma per sample" : "none")
       << "</td></tr>";
    os << "<tr><td>max theta_i / theta_o</td><td>" << fmt(rad_to_deg(ti_max), 4) << "&#176; / "
       << fmt(rad_to_deg(to_max), 4) << "&#176;</td></tr>";
    os << "</table>\n";
  }

  BrdfPtr fit_brdf;
  if (in.fit) {
    fit_brdf = make_brdf(*in.fit);
    os << "<h2>Fit</h2>\n" << fit_table(*in.fit);
  }

  if (!in.data.empty() || fit_brdf) {
    os << "<h2>Plots</h2>\n";
    PlotOptions po;
    po.title = in.data_name.empty() ? "gonio" : in.data_name;
    os << "<div class=\"plot\">" << plot_svg(in.data, fit_brdf.get(), po) << "</div>\n";
  }

  if (opts.previews && (fit_brdf || in.measured)) {
    os << "<h2>Preview renders</h2>\n<div class=\"previews\">\n";
    RenderOptions ro;
    ro.width = ro.height = opts.preview_size;
    const Mesh sphere = make_uv_sphere();
    if (fit_brdf) {
      for (Shading s : {Shading::Flat, Shading::Gouraud, Shading::Phong}) {
        ro.shading = s;
        os << img_tag(render_image(sphere, *fit_brdf, ro), "fit, " + to_string(s) + " shading");
      }
      ro.shading = Shading::Phong;
      os << img_tag(render_image(make_box(), *fit_brdf, ro), "fit, box (per-face normals)");
    }
    if (in.measured) {
      ro.shading = Shading::Phong;
      os << img_tag(render_image(sphere, *in.measured, ro), "measured (table lookup)");
    }
    os << "</div>\n";
  }

  // Each renderer's own model fitted to the data, rendered beside the measurement by table lookup
  // with the same light and camera, and its fidelity E (docs/models.md).
  if (opts.previews && in.measured && !in.data.empty() &&
      in.measured->channels().size() == in.data.channel_count()) {
    os << "<h2>Exports against the measurement</h2>\n"
          "<p>Left: the measured data by table lookup; right: the export, each renderer's own "
          "model fitted to the data. E is the fidelity measure (cube-root, cosine-weighted, polar "
          "angles up to 80&#176;, uniform in solid angle; 0 is the measurement).</p>\n"
          "<div class=\"previews\">\n";
    RenderOptions ro;
    ro.width = ro.height = opts.preview_size;
    const Mesh sphere = make_uv_sphere();
    for (const ExportFormatInfo& f : export_formats()) {
      if (f.fit_model.empty()) continue;
      fit::ModelFitOptions fo;
      fo.model = std::string(f.fit_model);
      if (f.fit_model == "phong" || f.fit_model == "phong-normalized") fo.fixed = {{"ka", 0.0}};
      try {
        const fit::ModelFitResult r = fit::fit_model(in.data, fo);
        const BrdfPtr exported = std::make_shared<ModelBrdf>(r.model, in.data.channels());
        os << img_tag(render_side_by_side(sphere, {in.measured, exported}, ro),
                      std::string(f.name) + ": E " + fmt(r.fidelity, 3));
      } catch (const Error& e) {
        os << "<p>" << markup_escape(std::string(f.name)) << ": " << markup_escape(e.what())
           << "</p>\n";
      }
    }
    os << "</div>\n";
  }

  if (!in.session.empty()) {
    os << "<h2>Session</h2>\n<table class=\"facts\">";
    for (auto it = in.session.begin(); it != in.session.end(); ++it) {
      if (it.key() == "files" && it.value().is_object()) continue;
      os << "<tr><td>" << markup_escape(it.key()) << "</td><td>"
         << markup_escape(json_scalar(it.value())) << "</td></tr>";
    }
    os << "</table>\n";
    if (in.session.contains("files") && in.session["files"].is_object()) {
      os << "<table class=\"files\"><tr><th>file</th><th>bytes</th></tr>";
      for (auto it = in.session["files"].begin(); it != in.session["files"].end(); ++it)
        os << "<tr><td>" << markup_escape(it.key()) << "</td><td>"
           << markup_escape(it.value().dump()) << "</td></tr>";
      os << "</table>\n";
    }
  }

  os << "<p id=\"render-check\" data-errors=\"pending\" data-broken-images=\"pending\" "
        "style=\"color:#999;font-size:11px\">generated by gonio "
     << GONIO_VERSION << "</p>\n";
  os << "<script>\nwindow.addEventListener('load', function () {\n"
        "  var broken = 0, imgs = document.images;\n"
        "  for (var i = 0; i < imgs.length; i++)\n"
        "    if (!imgs[i].complete || imgs[i].naturalWidth === 0) broken++;\n"
        "  var el = document.getElementById('render-check');\n"
        "  var external = 0, entries = performance.getEntriesByType('resource');\n"
        "  for (var j = 0; j < entries.length; j++)\n"
        "    if (!/^(data|blob|about):/.test(entries[j].name)) external++;\n"
        "  el.setAttribute('data-errors', String(window.__gonioErrors.length));\n"
        "  el.setAttribute('data-error-text', window.__gonioErrors.join(' | '));\n"
        "  el.setAttribute('data-external-requests', String(external));\n"
        "  el.setAttribute('data-broken-images', String(broken));\n"
        "  el.setAttribute('data-images', String(imgs.length));\n"
        "  el.setAttribute('data-svgs', String(document.querySelectorAll('svg').length));\n"
        "});\n</script>\n";
  os << "</body>\n</html>\n";
  return os.str();
}

void write_report(const std::filesystem::path& path, const ReportInputs& in,
                  const ReportOptions& opts) {
  check_report_path(path);
  write_file(path, report_html(in, opts));
}

}  // namespace gonio::output
