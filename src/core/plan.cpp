// Scan plans: geometric plan kinds from a SPEC, and the plan file (JSON, angles in degrees).
#include "gonio/core/plan.hpp"

#include <algorithm>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/core/random.hpp"

namespace gonio {

using nlohmann::json;

namespace {

constexpr int kPlanFormatVersion = 1;

struct SpecParts {
  std::string kind;
  std::vector<std::string> positional;
  std::vector<std::pair<std::string, std::string>> options;
};

SpecParts split_spec(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos || colon == 0)
    throw UsageError("plan SPEC '" + std::string(spec) +
                     "' is malformed (expected KIND:ARGS, e.g. random:500 or isogrid:5)");
  SpecParts parts;
  parts.kind = std::string(spec.substr(0, colon));
  std::string_view rest = spec.substr(colon + 1);
  while (true) {
    const auto comma = rest.find(',');
    const std::string_view item = rest.substr(0, comma);
    if (item.empty())
      throw UsageError("plan SPEC '" + std::string(spec) + "' has an empty argument");
    const auto eq = item.find('=');
    if (eq == std::string_view::npos) {
      if (!parts.options.empty())
        throw UsageError("plan SPEC '" + std::string(spec) +
                         "': positional arguments must come before key=value options");
      parts.positional.emplace_back(item);
    } else {
      parts.options.emplace_back(std::string(item.substr(0, eq)), std::string(item.substr(eq + 1)));
    }
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  return parts;
}

double parse_positive(const std::string& text, std::string_view spec, const char* what) {
  double v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || !std::isfinite(v) || !(v > 0))
    throw UsageError("plan SPEC '" + std::string(spec) + "': " + what +
                     " must be a positive number, got '" + text + "'");
  return v;
}

std::uint64_t parse_count(const std::string& text, std::string_view spec, const char* what,
                          std::uint64_t max) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || v == 0 || v > max)
    throw UsageError("plan SPEC '" + std::string(spec) + "': " + what +
                     " must be a whole number in [1, " + std::to_string(max) + "], got '" + text +
                     "'");
  return v;
}

// The polar angles of a regular grid: 0, STEP, 2 STEP, ... up to max_theta and below 90 degrees
// (a direction exactly at the horizon carries no light).
std::vector<double> theta_values(double step_deg, double max_theta_deg) {
  std::vector<double> out;
  for (long k = 0;; ++k) {
    const double t = static_cast<double>(k) * step_deg;
    if (t > max_theta_deg + 1e-9 || t >= 90.0 - 1e-9) break;
    out.push_back(t);
  }
  return out;
}

// Azimuths k STEP in [0, limit) (or [0, limit] when inclusive).
std::vector<double> phi_values(double step_deg, double limit_deg, bool inclusive) {
  std::vector<double> out;
  for (long k = 0;; ++k) {
    const double p = static_cast<double>(k) * step_deg;
    if (inclusive ? p > limit_deg + 1e-9 : p >= limit_deg - 1e-9) break;
    out.push_back(p);
  }
  return out;
}

// Directions of a grid over the hemisphere: one direction at the pole, all azimuths elsewhere.
std::vector<std::pair<double, double>> hemisphere_grid(double step, double max_theta,
                                                       double phi_limit, bool inclusive) {
  std::vector<std::pair<double, double>> dirs;
  for (double t : theta_values(step, max_theta)) {
    if (t == 0.0) {
      dirs.emplace_back(0.0, 0.0);
      continue;
    }
    for (double p : phi_values(step, phi_limit, inclusive)) dirs.emplace_back(t, p);
  }
  return dirs;
}

DirectionPair pair_deg(double ti, double pi, double to, double po) {
  return {deg_to_rad(ti), wrap_phi(deg_to_rad(pi)), deg_to_rad(to), wrap_phi(deg_to_rad(po))};
}

constexpr std::size_t kMaxPlanPoints = 50'000'000;

void check_size(std::size_t n, std::string_view spec) {
  if (n > kMaxPlanPoints)
    throw UsageError("plan SPEC '" + std::string(spec) + "' makes " + std::to_string(n) +
                     " points, more than the limit of " + std::to_string(kMaxPlanPoints));
}

// Refuses a grid whose size, estimated from its step before any direction is listed, is well
// over the limit: a tiny STEP would otherwise exhaust memory listing the directions.
// `axes`: the number of values along each of the grid's axes, as floor(range / step) + 1.
void check_estimate(std::initializer_list<double> axes, std::string_view spec) {
  double n = 1;
  for (double a : axes) n *= a;
  if (n > 2.0 * static_cast<double>(kMaxPlanPoints)) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", std::min(n, DBL_MAX));
    throw UsageError("plan SPEC '" + std::string(spec) + "' makes about " + buf +
                     " points, more than the limit of " + std::to_string(kMaxPlanPoints));
  }
}
double axis_values(double range, double step) {
  return std::floor(range / step) + 1;
}

// Degrees for a plan file: the short decimal when it converts back to the same radians.
double nice_degrees(double rad) {
  const double deg = rad_to_deg(rad);
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, deg, std::chars_format::general, 15);
  double rounded = deg;
  if (std::from_chars(buf, r.ptr, rounded).ec == std::errc() && deg_to_rad(rounded) == rad)
    return rounded;
  return deg;
}

}  // namespace

Plan make_plan(std::string_view spec, std::uint64_t seed) {
  const SpecParts parts = split_spec(spec);
  double max_theta = 90.0;
  for (const auto& [key, value] : parts.options) {
    if (key == "seed") {
      std::uint64_t s = 0;
      const auto r = std::from_chars(value.data(), value.data() + value.size(), s);
      if (r.ec != std::errc() || r.ptr != value.data() + value.size())
        throw UsageError("plan SPEC '" + std::string(spec) + "': seed must be a whole number");
      seed = s;
    } else if (key == "max_theta") {
      max_theta = parse_positive(value, spec, "max_theta");
      if (max_theta > 90.0)
        throw UsageError("plan SPEC '" + std::string(spec) + "': max_theta must be <= 90");
    } else {
      throw UsageError("plan SPEC '" + std::string(spec) + "': unknown option '" + key +
                       "' (known: seed, max_theta)");
    }
  }
  auto expect_args = [&](std::size_t n, const char* usage) {
    if (parts.positional.size() != n)
      throw UsageError("plan SPEC '" + std::string(spec) + "': expected " + usage);
  };

  Plan plan;
  plan.spec = std::string(spec);
  const std::string& kind = parts.kind;
  if (kind == "random") {
    expect_args(1, "random:N");
    const std::uint64_t n = parse_count(parts.positional[0], spec, "N", kMaxPlanPoints);
    // Uniform in solid angle: cos(theta) uniform on [cos(max_theta), 1], phi uniform.
    const double cmin = std::cos(deg_to_rad(max_theta));
    const CounterRng rng(seed, stream_id("plan.random"));
    plan.points.reserve(n);
    for (std::uint64_t k = 0; k < n; ++k) {
      auto dir = [&](std::uint64_t lane, double& theta, double& phi) {
        const double u = rng.uniform(k, lane);
        theta = std::acos(1.0 - u * (1.0 - cmin));
        phi = 2.0 * kPi * rng.uniform(k, lane + 1);
      };
      DirectionPair d;
      dir(0, d.theta_i, d.phi_i);
      dir(2, d.theta_o, d.phi_o);
      plan.points.push_back(d);
    }
    plan.extra["seed"] = seed;
  } else if (kind == "grid") {
    expect_args(1, "grid:STEP (degrees)");
    const double step = parse_positive(parts.positional[0], spec, "STEP");
    const double theta_n = axis_values(max_theta, step);
    const double dirs_n = theta_n * axis_values(360.0, step);
    check_estimate({dirs_n, dirs_n}, spec);
    const auto dirs = hemisphere_grid(step, max_theta, 360.0, false);
    check_size(dirs.size() * dirs.size(), spec);
    plan.points.reserve(dirs.size() * dirs.size());
    for (const auto& [ti, pi] : dirs)
      for (const auto& [to, po] : dirs) plan.points.push_back(pair_deg(ti, pi, to, po));
  } else if (kind == "isogrid") {
    // Isotropic materials depend on phi_o - phi_i only and are mirror-symmetric in it, so
    // phi_i = 0 and phi_o in [0, 180] cover every distinct geometry of the grid.
    expect_args(1, "isogrid:STEP (degrees)");
    const double step = parse_positive(parts.positional[0], spec, "STEP");
    const double theta_n = axis_values(max_theta, step);
    check_estimate({theta_n, theta_n, axis_values(180.0, step)}, spec);
    const auto thetas = theta_values(step, max_theta);
    const auto outs = hemisphere_grid(step, max_theta, 180.0, true);
    check_size(thetas.size() * outs.size(), spec);
    for (double ti : thetas)
      for (const auto& [to, po] : outs) plan.points.push_back(pair_deg(ti, 0.0, to, po));
  } else if (kind == "inplane") {
    // The plane of incidence on the forward side: phi_i = 0, phi_o = 180.
    expect_args(1, "inplane:STEP (degrees)");
    const double step = parse_positive(parts.positional[0], spec, "STEP");
    const double theta_n = axis_values(max_theta, step);
    check_estimate({theta_n, theta_n}, spec);
    const auto thetas = theta_values(step, max_theta);
    check_size(thetas.size() * thetas.size(), spec);
    for (double ti : thetas)
      for (double to : thetas) plan.points.push_back(pair_deg(ti, 0.0, to, 180.0));
  } else if (kind == "rusinkiewicz") {
    // Cell centres of an NH x ND x NP grid in (theta_h, theta_d, phi_d) over [0, 90] x [0, 90] x
    // [0, 180) degrees with phi_h = 0; combinations below the horizon (or above max_theta) are
    // not geometries and are left out, their number recorded as "skipped".
    expect_args(3, "rusinkiewicz:NH,ND,NP");
    const auto nh = parse_count(parts.positional[0], spec, "NH", 100000);
    const auto nd = parse_count(parts.positional[1], spec, "ND", 100000);
    const auto np = parse_count(parts.positional[2], spec, "NP", 100000);
    check_size(nh * nd * np, spec);
    const double lim = deg_to_rad(max_theta);
    std::size_t skipped = 0;
    for (std::uint64_t h = 0; h < nh; ++h)
      for (std::uint64_t d = 0; d < nd; ++d)
        for (std::uint64_t p = 0; p < np; ++p) {
          HalfDiff hd;
          hd.theta_h = (static_cast<double>(h) + 0.5) / static_cast<double>(nh) * (kPi / 2);
          hd.theta_d = (static_cast<double>(d) + 0.5) / static_cast<double>(nd) * (kPi / 2);
          hd.phi_d = (static_cast<double>(p) + 0.5) / static_cast<double>(np) * kPi;
          Vec3 wi, wo;
          from_half_diff(hd, wi, wo);
          const DirectionPair dp = DirectionPair::from_vectors(wi, wo);
          if (!(wi.z() > 1e-12) || !(wo.z() > 1e-12) || dp.theta_i > lim + 1e-12 ||
              dp.theta_o > lim + 1e-12) {
            ++skipped;
            continue;
          }
          plan.points.push_back(dp);
        }
    plan.extra["skipped"] = skipped;
  } else if (kind == "adaptive") {
    throw UsageError("plan SPEC '" + std::string(spec) +
                     "': adaptive plans are made for a rig (by gonio plan, synth, acquire, demo), "
                     "not here");
  } else {
    throw UsageError("plan SPEC '" + std::string(spec) + "': unknown kind '" + kind +
                     "' (known: random, grid, isogrid, inplane, rusinkiewicz, adaptive)");
  }
  if (max_theta != 90.0) plan.extra["max_theta"] = max_theta;
  return plan;
}

json to_json(const Plan& plan) {
  json j = json::object();
  for (const auto& [key, v] : plan.extra.items()) {
    if (key == "format" || key == "version" || key == "spec" || key == "angles" || key == "points")
      throw Error("plan extra key '" + key + "' clashes with a plan file field");
    j[key] = v;
  }
  j["format"] = "gonio-plan";
  j["version"] = kPlanFormatVersion;
  j["spec"] = plan.spec;
  j["angles"] = "degrees";
  json pts = json::array();
  for (const DirectionPair& d : plan.points)
    pts.push_back({nice_degrees(d.theta_i), nice_degrees(d.phi_i), nice_degrees(d.theta_o),
                   nice_degrees(d.phi_o)});
  j["points"] = std::move(pts);
  return j;
}

Plan plan_from_json(const json& j, const std::string& source) {
  auto fail = [&](const std::string& why) -> void { throw Error(source + ": " + why); };
  if (!j.is_object()) fail("a plan file must be a JSON object");
  if (auto it = j.find("format"); it == j.end() || *it != "gonio-plan")
    fail("not a gonio plan file (\"format\": \"gonio-plan\" missing)");
  if (auto it = j.find("version");
      it == j.end() || !it->is_number_integer() || it->get<int>() != kPlanFormatVersion)
    fail("unsupported plan file version (expected " + std::to_string(kPlanFormatVersion) + ")");
  if (auto it = j.find("angles"); it != j.end() && *it != "degrees")
    fail("plan angles must be in \"degrees\"");
  Plan plan;
  if (auto it = j.find("spec"); it != j.end()) {
    if (!it->is_string()) fail("\"spec\" must be a string");
    plan.spec = it->get<std::string>();
  }
  const auto pts = j.find("points");
  if (pts == j.end() || !pts->is_array()) fail("\"points\" must be an array");
  plan.points.reserve(pts->size());
  for (std::size_t k = 0; k < pts->size(); ++k) {
    const json& p = (*pts)[k];
    const std::string where = "points[" + std::to_string(k) + "]";
    if (!p.is_array() || p.size() != 4)
      fail(where + " must be [theta_i, phi_i, theta_o, phi_o] in degrees");
    double v[4];
    for (int a = 0; a < 4; ++a) {
      if (!p[a].is_number()) fail(where + " holds a value that is not a number");
      v[a] = p[a].get<double>();
      if (!std::isfinite(v[a])) fail(where + " holds a value that is not finite");
    }
    if (!(v[0] >= 0 && v[0] <= 90) || !(v[2] >= 0 && v[2] <= 90))
      fail(where + ": theta outside [0, 90] degrees");
    plan.points.push_back(pair_deg(v[0], v[1], v[2], v[3]));
  }
  for (const auto& [key, v] : j.items())
    if (key != "format" && key != "version" && key != "spec" && key != "angles" && key != "points")
      plan.extra[key] = v;
  return plan;
}

Plan read_plan(const std::filesystem::path& path) {
  const json j = read_json_file(path, "plan file");
  return plan_from_json(j, path.string());
}

void write_plan(const std::filesystem::path& path, const Plan& plan) {
  // One point per line: readable and diff-friendly even for large plans.
  json j = to_json(plan);
  const json points = std::move(j["points"]);
  j.erase("points");
  std::string text = j.dump(2);
  text.pop_back();  // the closing brace
  while (!text.empty() && text.back() == '\n') text.pop_back();
  text += ",\n  \"points\": [";
  for (std::size_t k = 0; k < points.size(); ++k) {
    text += k == 0 ? "\n    " : ",\n    ";
    text += points[k].dump();
  }
  text += points.empty() ? "]\n}\n" : "\n  ]\n}\n";
  write_output_file(path, text);
}

Plan load_plan(std::string_view path_or_spec, std::uint64_t seed) {
  const std::filesystem::path p{std::string(path_or_spec)};
  std::error_code ec;
  if (std::filesystem::is_regular_file(p, ec)) return read_plan(p);
  if (path_or_spec.find(':') == std::string_view::npos)
    throw UsageError("'" + std::string(path_or_spec) +
                     "' is neither a plan file nor a plan SPEC (e.g. random:500, isogrid:5)");
  return make_plan(path_or_spec, seed);
}

}  // namespace gonio
