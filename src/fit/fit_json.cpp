// Presenting a fit: FIT.json (conventions.md) and a readable table; parsing robust-loss options.
#include <charconv>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/fit/fit.hpp"

namespace gonio::fit {

RobustLoss parse_robust_loss(std::string_view text) {
  const auto colon = text.find(':');
  const std::string_view kind = text.substr(0, colon);
  RobustLoss r;
  if (kind == "huber") {
    r.kind = RobustLoss::Kind::Huber;
  } else if (kind == "cauchy") {
    r.kind = RobustLoss::Kind::Cauchy;
  } else {
    throw InvalidOption("robust", "must be huber:S or cauchy:S, got '" + std::string(text) + "'");
  }
  if (colon == std::string_view::npos)
    throw InvalidOption(
        "robust", "'" + std::string(text) + "' needs a scale, e.g. " + std::string(kind) + ":0.01");
  const std::string scale(text.substr(colon + 1));
  double s = 0;
  std::size_t used = 0;
  try {
    s = std::stod(scale, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != scale.size() || scale.empty() || !(s > 0) || !std::isfinite(s))
    throw InvalidOption("robust", "scale '" + scale + "' must be a positive number");
  r.scale = s;
  return r;
}

std::string to_string(const RobustLoss& loss) {
  std::ostringstream os;
  os.precision(17);
  os << (loss.kind == RobustLoss::Kind::Huber ? "huber:" : "cauchy:") << loss.scale;
  return os.str();
}

namespace {

nlohmann::json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

nlohmann::json goodness_json(const ChannelGoodness& g) {
  return {{"rmse_y", g.rmse_y},
          {"rmse_fr", g.rmse_fr},
          {"median_rel_error", g.median_rel},
          {"p95_rel_error", g.p95_rel},
          {"samples", g.samples}};
}

}  // namespace

MaterialDoc to_material(const FitResult& r) {
  MaterialDoc doc;
  doc.model = "phong";
  doc.variant = to_string(r.model.variant);
  doc.channels = r.channels;
  const std::size_t C = r.model.channels();
  auto ns_json = [&](auto&& value_of) {
    if (r.model.shared_ns()) return value_of(3 * C);
    nlohmann::json a = nlohmann::json::array();
    for (std::size_t c = 0; c < C; ++c) a.push_back(value_of(3 * C + c));
    return a;
  };
  const std::vector<double> x = r.model.to_vector();
  auto block = [&](std::size_t first, auto&& value_of) {
    nlohmann::json a = nlohmann::json::array();
    for (std::size_t c = 0; c < C; ++c) a.push_back(value_of(first + c));
    return a;
  };
  auto param = [&](std::size_t i) { return nlohmann::json(x[i]); };
  auto sd = [&](std::size_t i) { return number_or_null(i < r.stddev.size() ? r.stddev[i] : NAN); };
  doc.params = {{"ka", block(0, param)},
                {"kd", block(C, param)},
                {"ks", block(2 * C, param)},
                {"ns", ns_json(param)}};
  doc.stddev = {
      {"ka", block(0, sd)}, {"kd", block(C, sd)}, {"ks", block(2 * C, sd)}, {"ns", ns_json(sd)}};
  FitInfo info = r.info;
  info.extra["parameters"] = r.parameter_names;
  info.extra["correlation"] = r.correlation;
  nlohmann::json per_channel = nlohmann::json::object();
  for (std::size_t c = 0; c < r.goodness.size(); ++c) {
    const std::string name = c < r.channels.size() && !r.channels[c].name.empty()
                                 ? r.channels[c].name
                                 : std::to_string(c);
    per_channel[name] = goodness_json(r.goodness[c]);
  }
  info.extra["goodness"] = {{"overall", goodness_json(r.overall)}, {"channels", per_channel}};
  doc.fit = std::move(info);
  return doc;
}

std::string format_fit_table(const FitResult& r) {
  std::ostringstream os;
  const std::size_t C = r.model.channels();
  auto label = [&](std::size_t c) {
    return c < r.channels.size() && !r.channels[c].name.empty() ? r.channels[c].name
                                                                : std::to_string(c);
  };
  auto pm = [](double v, double s) {
    std::ostringstream o;
    o << std::setprecision(5) << v << " +- ";
    if (std::isfinite(s))
      o << std::setprecision(2) << s;
    else
      o << "?";
    return o.str();
  };
  os << "Phong (" << to_string(r.model.variant) << ") fit, loss " << r.info.loss << ": "
     << r.info.samples << " samples, cost " << std::setprecision(6) << r.info.cost << ", "
     << r.info.iterations << " iterations, " << (r.info.converged ? "converged" : "NOT converged")
     << ", " << std::setprecision(3) << r.info.seconds << " s\n";
  os << std::left << std::setw(8) << "channel" << std::setw(24) << "ka" << std::setw(24) << "kd"
     << std::setw(24) << "ks" << std::setw(24) << "ns" << std::setw(11) << "rmse_y" << std::setw(11)
     << "med rel"
     << "p95 rel\n";
  for (std::size_t c = 0; c < C; ++c) {
    os << std::setw(8) << label(c) << std::setw(24) << pm(r.model.ka[c], r.stddev_ka(c))
       << std::setw(24) << pm(r.model.kd[c], r.stddev_kd(c)) << std::setw(24)
       << pm(r.model.ks[c], r.stddev_ks(c)) << std::setw(24)
       << pm(r.model.ns_of(c), r.stddev_ns(c));
    const ChannelGoodness g = c < r.goodness.size() ? r.goodness[c] : ChannelGoodness{};
    os << std::setprecision(3) << std::setw(11) << g.rmse_y << std::setw(11) << g.median_rel
       << g.p95_rel << "\n";
  }
  os << "overall rmse_y " << std::setprecision(4) << r.overall.rmse_y << ", rmse_fr "
     << r.overall.rmse_fr << " 1/sr, median rel " << r.overall.median_rel << ", p95 rel "
     << r.overall.p95_rel << "\n";
  for (const auto& w : r.info.warnings) os << "warning: " << w << "\n";
  return os.str();
}

}  // namespace gonio::fit
