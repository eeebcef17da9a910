// Polar slice plots and theta_h x theta_d images as SVG; the plot options' checks and the table
// of plot file types.
#include "gonio/output/plot.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"
#include "gonio/store/io.hpp"
#include "option_text.hpp"

namespace gonio::output {

void PlotOptions::validate() const {
  if (incidence_deg.size() > kMaxPlotSlices)
    throw InvalidOption("incidence_deg", "holds " + std::to_string(incidence_deg.size()) +
                                             " angles; a plot has at most " +
                                             std::to_string(kMaxPlotSlices) + " slices");
  for (double t : incidence_deg)
    if (!(t >= 0 && t < 90))
      throw InvalidOption("incidence_deg",
                          "angles must lie in [0, 90) degrees, got " + value_text(t));
  if (!(theta_tolerance_deg >= 0 && std::isfinite(theta_tolerance_deg)))
    throw InvalidOption("theta_tolerance_deg",
                        "must be a finite number >= 0, got " + value_text(theta_tolerance_deg));
  if (!(plane_tolerance_deg >= 0 && std::isfinite(plane_tolerance_deg)))
    throw InvalidOption("plane_tolerance_deg",
                        "must be a finite number >= 0, got " + value_text(plane_tolerance_deg));
  if (!(decades > 0 && std::isfinite(decades)))
    throw InvalidOption("decades", "must be a finite number > 0, got " + value_text(decades));
  if (max_points_per_slice < 1)
    throw InvalidOption("max_points_per_slice",
                        "must be at least 1, got " + std::to_string(max_points_per_slice));
}

namespace {

// The plot file types. How to add one: an enumerator in PlotFileType, a row here and its case in
// write_plot; the messages and the command line's help follow from the row.
constexpr PlotFileTypeInfo kPlotFileTypes[] = {
    {PlotFileType::Svg, ".svg", "SVG drawing"},
    {PlotFileType::Png, ".png", "PNG image, the SVG rendered by headless Chromium"},
};

}  // namespace

std::span<const PlotFileTypeInfo> plot_file_types() {
  return kPlotFileTypes;
}

PlotFileType plot_file_type(const std::filesystem::path& path) {
  const std::string ext = store::lower_extension(path);
  for (const PlotFileTypeInfo& t : kPlotFileTypes)
    if (t.extension == ext) return t.type;
  throw InvalidOption(
      "output", path.string() + ": unknown plot type '" + ext + "' (use " +
                    join_names(kPlotFileTypes,
                               [](const PlotFileTypeInfo& t) { return std::string(t.extension); }) +
                    ")");
}

namespace {

std::string f2(double v) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(2) << v;
  return os.str();
}

std::string channel_colour(const Channel& c, std::size_t i) {
  if (c.name == "R") return "#d62728";
  if (c.name == "G") return "#2ca02c";
  if (c.name == "B") return "#1f77b4";
  static const char* palette[] = {"#444444", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
  return palette[i % 6];
}

// A sample's place in an in-plane slice: signed theta_o (degrees; positive on the specular side).
struct SlicePoint {
  double theta_o_signed;
  std::size_t index;
};

bool in_plane(double dphi, double tol, int& side) {
  const double d = rad_to_deg(dphi);  // [0, 360)
  if (std::abs(d - 180) <= tol) {
    side = 1;
    return true;
  }
  if (d <= tol || d >= 360 - tol) {
    side = -1;
    return true;
  }
  return false;
}

// A perceptual-ish colour ramp (dark blue - teal - yellow) for t in [0, 1].
std::array<std::uint8_t, 3> ramp(double t) {
  static const double stops[5][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 4;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  std::array<std::uint8_t, 3> c;
  for (int k = 0; k < 3; ++k)
    c[static_cast<std::size_t>(k)] =
        static_cast<std::uint8_t>(std::lround(stops[i][k] * (1 - f) + stops[i + 1][k] * f));
  return c;
}

double mean_channels(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

}  // namespace

std::string plot_svg(const SampleSet& data, const Brdf* fit, const PlotOptions& opts,
                     PlotSummary* summary) {
  opts.validate();
  const std::vector<Channel> channels = fit ? fit->channels() : data.channels();
  if (channels.empty()) throw Error("nothing to plot: no data and no fit");
  if (fit && !data.empty() && data.channel_count() != fit->channels().size())
    throw Error("the data has " + std::to_string(data.channel_count()) +
                " channels but the fit has " + std::to_string(fit->channels().size()));
  const std::size_t nc = channels.size();
  PlotSummary sum;

  // Incidence angles: given, or the most populated in-plane theta_i values of the data.
  std::vector<double> angles = opts.incidence_deg;
  if (angles.empty()) {
    std::map<int, std::size_t> hist;
    for (std::size_t i = 0; i < data.size(); ++i) {
      const IsotropicAngles a = isotropic_reduce(data.direction(i));
      int side;
      if (in_plane(a.dphi, opts.plane_tolerance_deg, side) || a.theta_o < deg_to_rad(1))
        ++hist[static_cast<int>(std::lround(rad_to_deg(a.theta_i)))];
    }
    std::vector<std::pair<std::size_t, int>> by_count;
    for (auto [deg, n] : hist) by_count.push_back({n, deg});
    std::sort(by_count.rbegin(), by_count.rend());
    for (auto [n, deg] : by_count) {
      if (angles.size() >= 4 || deg > 80) continue;
      bool far = true;
      for (double a : angles) far = far && std::abs(a - deg) > 2 * opts.theta_tolerance_deg + 5;
      if (far) angles.push_back(deg);
    }
    if (angles.empty()) angles = {0, 30, 45, 60};
    std::sort(angles.begin(), angles.end());
  }
  sum.incidence_deg = angles;

  // Slices of the data.
  std::vector<std::vector<SlicePoint>> slices(angles.size());
  for (std::size_t i = 0; i < data.size(); ++i) {
    const IsotropicAngles a = isotropic_reduce(data.direction(i));
    int side = 1;
    const bool plane = in_plane(a.dphi, opts.plane_tolerance_deg, side);
    if (!plane && a.theta_o > deg_to_rad(1)) continue;
    for (std::size_t s = 0; s < angles.size(); ++s)
      if (std::abs(rad_to_deg(a.theta_i) - angles[s]) <= opts.theta_tolerance_deg)
        slices[s].push_back({side * rad_to_deg(a.theta_o), i});
  }
  for (auto& sl : slices) {
    if (static_cast<int>(sl.size()) > opts.max_points_per_slice) {
      std::vector<SlicePoint> thin;
      const double step = static_cast<double>(sl.size()) / opts.max_points_per_slice;
      for (int k = 0; k < opts.max_points_per_slice; ++k)
        thin.push_back(sl[static_cast<std::size_t>(k * step)]);
      sl = thin;
    }
    sum.points_per_slice.push_back(sl.size());
  }

  // Fitted curves, per slice and channel, theta_o from -89 to 89 degrees.
  std::vector<std::vector<std::vector<double>>> curves(angles.size());
  std::vector<double> fr(nc);
  if (fit) {
    for (std::size_t s = 0; s < angles.size(); ++s) {
      curves[s].assign(nc, {});
      const Vec3 wi = spherical_to_cartesian(deg_to_rad(angles[s]), 0.0);
      for (int t = -89; t <= 89; ++t) {
        const Vec3 wo = spherical_to_cartesian(deg_to_rad(std::abs(t)), t >= 0 ? kPi : 0.0);
        fit->eval(wi, wo, fr);
        for (std::size_t c = 0; c < nc; ++c) curves[s][c].push_back(fr[c]);
      }
    }
  }

  // Radial scale: log10 f_r over `decades` below the largest value shown.
  double vmax = 0;
  for (std::size_t s = 0; s < angles.size(); ++s) {
    for (const SlicePoint& p : slices[s])
      for (std::size_t c = 0; c < nc; ++c) vmax = std::max(vmax, data.value(c)[p.index]);
    for (const auto& cc : curves[s])
      for (double v : cc) vmax = std::max(vmax, v);
  }
  if (!(vmax > 0)) vmax = 1;
  const double lmax = std::ceil(std::log10(vmax) * 2) / 2;
  const double lmin = lmax - opts.decades;
  const double R = 120;
  auto radius = [&](double f) {
    if (!(f > 0)) return 0.0;
    return R * std::clamp((std::log10(f) - lmin) / (lmax - lmin), 0.0, 1.0);
  };

  const int panel_w = 290, top = 60, panel_h = 190;
  const int W = std::max(1200, panel_w * static_cast<int>(angles.size()) + 40);
  const int heat_top = top + panel_h + 50, heat = 270;
  const int H = heat_top + heat + 90;
  std::ostringstream os;
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H
     << "\" viewBox=\"0 0 " << W << ' ' << H << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  os << "<rect width=\"" << W << "\" height=\"" << H << "\" fill=\"#ffffff\"/>\n";
  os << "<text x=\"20\" y=\"28\" font-size=\"18\">" << markup_escape(opts.title)
     << ": in-plane slices (radius log10 f_r, 1/sr)</text>\n";
  // Legend.
  int lx = 20;
  for (std::size_t c = 0; c < nc; ++c) {
    const std::string col = channel_colour(channels[c], c);
    os << "<circle cx=\"" << lx + 5 << "\" cy=\"45\" r=\"3\" fill=\"" << col << "\"/>";
    os << "<line x1=\"" << lx + 12 << "\" y1=\"45\" x2=\"" << lx + 30 << "\" y2=\"45\" stroke=\""
       << col << "\" stroke-width=\"2\"/>";
    os << "<text x=\"" << lx + 34 << "\" y=\"49\">" << markup_escape(channels[c].name)
       << "</text>\n";
    lx += 70;
  }
  os << "<text x=\"" << lx << "\" y=\"49\" fill=\"#555\">points: measured (bars 1 sigma); lines: "
     << (fit ? "fit" : "no fit given") << "</text>\n";

  for (std::size_t s = 0; s < angles.size(); ++s) {
    const double cx = 20 + panel_w * static_cast<double>(s) + panel_w / 2.0;
    const double cy = top + panel_h - 20;
    os << "<g class=\"slice\" data-theta-i=\"" << angles[s] << "\">\n";
    // Grid: a half circle per decade and radial lines every 30 degrees.
    for (int k = 1; k <= static_cast<int>(opts.decades); ++k) {
      const double r = R * k / opts.decades;
      os << "<path d=\"M " << f2(cx - r) << ' ' << f2(cy) << " A " << f2(r) << ' ' << f2(r)
         << " 0 0 1 " << f2(cx + r) << ' ' << f2(cy) << "\" fill=\"none\" stroke=\"#ccc\"/>";
      os << "<text x=\"" << f2(cx + 2) << "\" y=\"" << f2(cy - r + 11)
         << "\" font-size=\"9\" fill=\"#888\">1e" << f2(lmin + (lmax - lmin) * k / opts.decades)
         << "</text>\n";
    }
    for (int a = -90; a <= 90; a += 30) {
      const double t = deg_to_rad(a);
      os << "<line x1=\"" << f2(cx) << "\" y1=\"" << f2(cy) << "\" x2=\""
         << f2(cx + R * std::sin(t)) << "\" y2=\"" << f2(cy - R * std::cos(t))
         << "\" stroke=\"#e2e2e2\"/>";
    }
    // Incident direction (light on the negative side).
    const double ti = deg_to_rad(angles[s]);
    os << "<line x1=\"" << f2(cx - (R + 12) * std::sin(ti)) << "\" y1=\""
       << f2(cy - (R + 12) * std::cos(ti)) << "\" x2=\"" << f2(cx - (R - 10) * std::sin(ti))
       << "\" y2=\"" << f2(cy - (R - 10) * std::cos(ti))
       << "\" stroke=\"#000\" stroke-width=\"2\"/>\n";
    os << "<text x=\"" << f2(cx - 40) << "\" y=\"" << f2(cy + 16) << "\">theta_i = " << angles[s]
       << "&#176; (" << slices[s].size() << " pts)</text>\n";
    // Fitted curves.
    if (fit)
      for (std::size_t c = 0; c < nc; ++c) {
        os << "<polyline class=\"fit\" fill=\"none\" stroke-width=\"1.5\" stroke=\""
           << channel_colour(channels[c], c) << "\" points=\"";
        for (int t = -89; t <= 89; ++t) {
          const double r = radius(curves[s][c][static_cast<std::size_t>(t + 89)]);
          const double a = deg_to_rad(t);
          os << f2(cx + r * std::sin(a)) << ',' << f2(cy - r * std::cos(a)) << ' ';
        }
        os << "\"/>\n";
        ++sum.curves;
      }
    // Measured points with sigma bars (radial).
    for (const SlicePoint& p : slices[s]) {
      const double a = deg_to_rad(p.theta_o_signed);
      const double sa = std::sin(a), ca = std::cos(a);
      for (std::size_t c = 0; c < nc; ++c) {
        const double v = data.value(c)[p.index];
        const std::string col = channel_colour(channels[c], c);
        if (data.has_sigma()) {
          const double sg = data.sigma(c)[p.index];
          const double r0 = radius(v - sg), r1 = radius(v + sg);
          os << "<line class=\"sigma\" x1=\"" << f2(cx + r0 * sa) << "\" y1=\"" << f2(cy - r0 * ca)
             << "\" x2=\"" << f2(cx + r1 * sa) << "\" y2=\"" << f2(cy - r1 * ca) << "\" stroke=\""
             << col << "\" stroke-opacity=\"0.6\"/>";
        }
        const double r = radius(v);
        os << "<circle class=\"measured\" cx=\"" << f2(cx + r * sa) << "\" cy=\"" << f2(cy - r * ca)
           << "\" r=\"2\" fill=\"" << col << "\"/>";
      }
      os << "\n";
    }
    os << "</g>\n";
  }

  // theta_h x theta_d images (phi_d averaged; mean over channels), data and fit.
  constexpr int NB = 45;
  auto cell = [](double theta) {
    return std::clamp(static_cast<int>(rad_to_deg(theta) / 90.0 * NB), 0, NB - 1);
  };
  std::vector<double> data_sum(NB * NB, 0.0);
  std::vector<int> data_n(NB * NB, 0);
  std::vector<double> v(nc);
  for (std::size_t i = 0; i < data.size(); ++i) {
    const DirectionPair d = data.direction(i);
    const HalfDiff hd = to_half_diff(d.wi(), d.wo());
    for (std::size_t c = 0; c < nc; ++c) v[c] = data.value(c)[i];
    const int k = cell(hd.theta_h) + NB * (NB - 1 - cell(hd.theta_d));
    data_sum[static_cast<std::size_t>(k)] += mean_channels(v);
    ++data_n[static_cast<std::size_t>(k)];
  }
  auto heat_png = [&](auto value_of) {
    std::vector<std::uint8_t> px(NB * NB * 3);
    for (int k = 0; k < NB * NB; ++k) {
      const double val = value_of(k);
      std::array<std::uint8_t, 3> c = {235, 235, 235};
      if (val > 0) c = ramp((std::log10(val) - lmin) / (lmax - lmin));
      for (int j = 0; j < 3; ++j)
        px[static_cast<std::size_t>(3 * k + j)] = c[static_cast<std::size_t>(j)];
    }
    return data_uri("image/png", encode_png_rgb8(NB, NB, px));
  };
  struct Heat {
    std::string label, uri;
  };
  std::vector<Heat> heats;
  if (!data.empty())
    heats.push_back({"measured (mean over phi_d and channels)", heat_png([&](int k) {
                       const auto kk = static_cast<std::size_t>(k);
                       return data_n[kk] ? data_sum[kk] / data_n[kk] : -1.0;
                     })});
  if (fit)
    heats.push_back({"fit (phi_d = 90 deg, mean over channels)", heat_png([&](int k) {
                       const int h = k % NB, d = NB - 1 - k / NB;
                       HalfDiff hd{deg_to_rad((h + 0.5) * 90.0 / NB), 0.0,
                                   deg_to_rad((d + 0.5) * 90.0 / NB), kPi / 2};
                       Vec3 wi, wo;
                       from_half_diff(hd, wi, wo);
                       if (!(wi.z() > 0) || !(wo.z() > 0)) return -1.0;
                       fit->eval(wi, wo, fr);
                       return mean_channels(fr);
                     })});
  for (std::size_t k = 0; k < heats.size(); ++k) {
    const int x0 = 60 + static_cast<int>(k) * (heat + 110);
    os << "<g class=\"table-image\">\n";
    os << "<text x=\"" << x0 << "\" y=\"" << heat_top - 8 << "\">" << markup_escape(heats[k].label)
       << "</text>\n";
    os << "<image x=\"" << x0 << "\" y=\"" << heat_top << "\" width=\"" << heat << "\" height=\""
       << heat << "\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\""
       << heats[k].uri << "\"/>\n";
    os << "<rect x=\"" << x0 << "\" y=\"" << heat_top << "\" width=\"" << heat << "\" height=\""
       << heat << "\" fill=\"none\" stroke=\"#333\"/>\n";
    for (int a = 0; a <= 90; a += 30) {
      const double px = x0 + heat * a / 90.0, py = heat_top + heat - heat * a / 90.0;
      os << "<text x=\"" << f2(px - 6) << "\" y=\"" << heat_top + heat + 14 << "\">" << a
         << "</text>";
      os << "<text x=\"" << x0 - 24 << "\" y=\"" << f2(py + 4) << "\">" << a << "</text>\n";
    }
    os << "<text x=\"" << x0 + heat / 2 - 40 << "\" y=\"" << heat_top + heat + 30
       << "\">theta_h (deg)</text>";
    os << "<text x=\"" << x0 - 40 << "\" y=\"" << heat_top - 22
       << "\" font-size=\"10\">theta_d</text>\n";
    os << "</g>\n";
  }
  // Colour bar.
  const int bx = 60 + 2 * (heat + 110);
  for (int k = 0; k < 20; ++k) {
    const auto c = ramp((19 - k) / 19.0);
    os << "<rect x=\"" << bx << "\" y=\"" << heat_top + k * heat / 20 << "\" width=\"18\" height=\""
       << heat / 20 + 1 << "\" fill=\"rgb(" << int{c[0]} << ',' << int{c[1]} << ',' << int{c[2]}
       << ")\"/>";
  }
  os << "<text x=\"" << bx + 24 << "\" y=\"" << heat_top + 10 << "\">1e" << f2(lmax) << "</text>";
  os << "<text x=\"" << bx + 24 << "\" y=\"" << heat_top + heat << "\">1e" << f2(lmin) << "</text>";
  os << "<text x=\"" << bx << "\" y=\"" << heat_top + heat + 30 << "\">f_r (1/sr)</text>\n";
  os << "</svg>\n";
  if (summary) *summary = sum;
  return os.str();
}

PlotSummary write_plot(const std::filesystem::path& path, const SampleSet& data, const Brdf* fit,
                       const PlotOptions& opts) {
  const PlotFileType type = plot_file_type(path);
  PlotSummary sum;
  const std::string svg = plot_svg(data, fit, opts, &sum);
  switch (type) {
    case PlotFileType::Svg:
      write_file(path, svg);
      break;
    case PlotFileType::Png: {
      // The SVG's own size.
      const auto wpos = svg.find("width=\""), hpos = svg.find("height=\"");
      const int w = std::stoi(svg.substr(wpos + 7)), h = std::stoi(svg.substr(hpos + 8));
      svg_to_png(svg, w, h, path);
      break;
    }
  }
  return sum;
}

}  // namespace gonio::output
