// Scan plans: the table of geometric plan kinds made from a SPEC, and the plan file (JSON, angles
// in degrees, unknown keys refused).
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

// A SPEC out of its grammar: InvalidOption on the field "plan_spec", detail "'SPEC'" + what
// (what starts with ": " or " ").
[[noreturn]] void bad_spec(std::string_view spec, const std::string& what) {
  throw InvalidOption("plan_spec", "'" + std::string(spec) + "'" + what);
}

SpecParts split_spec(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos || colon == 0)
    bad_spec(spec, " is malformed (expected KIND:ARGS, e.g. random:500 or isogrid:5)");
  SpecParts parts;
  parts.kind = std::string(spec.substr(0, colon));
  std::string_view rest = spec.substr(colon + 1);
  while (true) {
    const auto comma = rest.find(',');
    const std::string_view item = rest.substr(0, comma);
    if (item.empty()) bad_spec(spec, " has an empty argument");
    const auto eq = item.find('=');
    if (eq == std::string_view::npos) {
      if (!parts.options.empty())
        bad_spec(spec, ": positional arguments must come before key=value options");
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
    bad_spec(spec, ": " + std::string(what) + " must be a positive number, got '" + text + "'");
  return v;
}

std::uint64_t parse_count(const std::string& text, std::string_view spec, const char* what,
                          std::uint64_t max) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || v == 0 || v > max)
    bad_spec(spec, ": " + std::string(what) + " must be a whole number in [1, " +
                       std::to_string(max) + "], got '" + text + "'");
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
    bad_spec(spec, " makes " + std::to_string(n) + " points, more than the limit of " +
                       std::to_string(kMaxPlanPoints));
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
    bad_spec(spec, " makes about " + std::string(buf) + " points, more than the limit of " +
                       std::to_string(kMaxPlanPoints));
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

// The parsed SPEC: its parts and the options every kind takes.
struct SpecArgs {
  std::string_view spec;
  SpecParts parts;
  double max_theta = 90.0;
  std::uint64_t seed = 0;

  void expect_args(std::size_t n, const char* usage) const {
    if (parts.positional.size() != n) bad_spec(spec, ": expected " + std::string(usage));
  }
};

SpecArgs parse_args(std::string_view spec, std::uint64_t seed) {
  SpecArgs a;
  a.spec = spec;
  a.parts = split_spec(spec);
  a.seed = seed;
  for (const auto& [key, value] : a.parts.options) {
    if (key == "seed") {
      std::uint64_t s = 0;
      const auto r = std::from_chars(value.data(), value.data() + value.size(), s);
      if (r.ec != std::errc() || r.ptr != value.data() + value.size())
        bad_spec(spec, ": seed must be a whole number");
      a.seed = s;
    } else if (key == "max_theta") {
      a.max_theta = parse_positive(value, spec, "max_theta");
      if (a.max_theta > 90.0) bad_spec(spec, ": max_theta must be <= 90");
    } else {
      bad_spec(spec, ": unknown option '" + key + "' (known: seed, max_theta)");
    }
  }
  return a;
}

void random_plan(const SpecArgs& a, Plan& plan) {
  a.expect_args(1, "random:N");
  const std::uint64_t n = parse_count(a.parts.positional[0], a.spec, "N", kMaxPlanPoints);
  // Uniform in solid angle: cos(theta) uniform on [cos(max_theta), 1], phi uniform.
  const double cmin = std::cos(deg_to_rad(a.max_theta));
  const CounterRng rng(a.seed, stream_id("plan.random"));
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
  plan.extra["seed"] = a.seed;
}

void grid_plan(const SpecArgs& a, Plan& plan) {
  a.expect_args(1, "grid:STEP (degrees)");
  const double step = parse_positive(a.parts.positional[0], a.spec, "STEP");
  const double theta_n = axis_values(a.max_theta, step);
  const double dirs_n = theta_n * axis_values(360.0, step);
  check_estimate({dirs_n, dirs_n}, a.spec);
  const auto dirs = hemisphere_grid(step, a.max_theta, 360.0, false);
  check_size(dirs.size() * dirs.size(), a.spec);
  plan.points.reserve(dirs.size() * dirs.size());
  for (const auto& [ti, pi] : dirs)
    for (const auto& [to, po] : dirs) plan.points.push_back(pair_deg(ti, pi, to, po));
}

void isogrid_plan(const SpecArgs& a, Plan& plan) {
  // Isotropic materials depend on phi_o - phi_i only and are mirror-symmetric in it, so
  // phi_i = 0 and phi_o in [0, 180] cover every distinct geometry of the grid.
  a.expect_args(1, "isogrid:STEP (degrees)");
  const double step = parse_positive(a.parts.positional[0], a.spec, "STEP");
  const double theta_n = axis_values(a.max_theta, step);
  check_estimate({theta_n, theta_n, axis_values(180.0, step)}, a.spec);
  const auto thetas = theta_values(step, a.max_theta);
  const auto outs = hemisphere_grid(step, a.max_theta, 180.0, true);
  check_size(thetas.size() * outs.size(), a.spec);
  for (double ti : thetas)
    for (const auto& [to, po] : outs) plan.points.push_back(pair_deg(ti, 0.0, to, po));
}

void inplane_plan(const SpecArgs& a, Plan& plan) {
  // The plane of incidence on the forward side: phi_i = 0, phi_o = 180.
  a.expect_args(1, "inplane:STEP (degrees)");
  const double step = parse_positive(a.parts.positional[0], a.spec, "STEP");
  const double theta_n = axis_values(a.max_theta, step);
  check_estimate({theta_n, theta_n}, a.spec);
  const auto thetas = theta_values(step, a.max_theta);
  check_size(thetas.size() * thetas.size(), a.spec);
  for (double ti : thetas)
    for (double to : thetas) plan.points.push_back(pair_deg(ti, 0.0, to, 180.0));
}

void rusinkiewicz_plan(const SpecArgs& a, Plan& plan) {
  // Cell centres of an NH x ND x NP grid in (theta_h, theta_d, phi_d) over [0, 90] x [0, 90] x
  // [0, 180) degrees with phi_h = 0; combinations below the horizon (or above a.max_theta) are
  // not geometries and are left out, their number recorded as "skipped".
  a.expect_args(3, "rusinkiewicz:NH,ND,NP");
  const auto nh = parse_count(a.parts.positional[0], a.spec, "NH", 100000);
  const auto nd = parse_count(a.parts.positional[1], a.spec, "ND", 100000);
  const auto np = parse_count(a.parts.positional[2], a.spec, "NP", 100000);
  check_size(nh * nd * np, a.spec);
  const double lim = deg_to_rad(a.max_theta);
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
}

// A kind's factory: the SPEC parsed, its points made, the options recorded.
template <void (*Make)(const SpecArgs&, Plan&)>
Plan make_kind(std::string_view spec, std::uint64_t seed) {
  const SpecArgs a = parse_args(spec, seed);
  Plan plan;
  plan.spec = std::string(spec);
  Make(a, plan);
  if (a.max_theta != 90.0) plan.extra["max_theta"] = a.max_theta;
  return plan;
}

// The geometric plan kinds. How to add one: see PlanKind in gonio/core/plan.hpp.
constexpr PlanKind kPlanKinds[] = {
    {"random", "random:N", "N geometries uniform in solid angle (both directions)",
     make_kind<random_plan>},
    {"grid", "grid:STEP", "every pair of directions of a STEP-degree grid over the hemisphere",
     make_kind<grid_plan>},
    {"isogrid", "isogrid:STEP",
     "the grid for isotropic materials: phi_i = 0, phi_o in [0, 180] (rotated on the rig)",
     make_kind<isogrid_plan>},
    {"inplane", "inplane:STEP", "the plane of incidence: phi_i = 0, phi_o = 180",
     make_kind<inplane_plan>},
    {"rusinkiewicz", "rusinkiewicz:NH,ND,NP",
     "cell centres of an NH x ND x NP grid in (theta_h, theta_d, phi_d)",
     make_kind<rusinkiewicz_plan>},
};

}  // namespace

std::span<const PlanKind> plan_kinds() {
  return kPlanKinds;
}

const PlanKind* find_plan_kind(std::string_view name) {
  for (const PlanKind& k : kPlanKinds)
    if (k.name == name) return &k;
  return nullptr;
}

Plan make_plan(std::string_view spec, std::uint64_t seed) {
  const SpecArgs a = parse_args(spec, seed);  // malformed SPECs and options first
  if (const PlanKind* kind = find_plan_kind(a.parts.kind)) return kind->make(spec, seed);
  std::string known;
  for (const PlanKind& k : kPlanKinds) known += (known.empty() ? "" : ", ") + std::string(k.name);
  bad_spec(spec, ": unknown kind '" + a.parts.kind + "' (known: " + known + ")");
}

namespace {

// How to add one: see plan_extra_keys() in gonio/core/plan.hpp.
constexpr std::string_view kPlanExtraKeys[] = {
    "seed",          "max_theta",  "skipped",  // plan kinds
    "rig",           "requested",  "unreachable",
    "order",         "isotropic",  "estimate",  // planning on a rig
    "axes_order",    "axes",       "adaptive",
    "sweeps",        "sweep_axis", "sweep_axis_estimates_s",
    "sweep_coverage"};
constexpr std::string_view kPlanFileKeys[] = {"format", "version", "spec", "angles", "points"};

bool listed(std::span<const std::string_view> keys, const std::string& key) {
  return std::find(keys.begin(), keys.end(), key) != keys.end();
}

}  // namespace

std::span<const std::string_view> plan_extra_keys() {
  return kPlanExtraKeys;
}

json to_json(const Plan& plan) {
  json j = json::object();
  for (const auto& [key, v] : plan.extra.items()) {
    if (listed(kPlanFileKeys, key))
      throw Error("plan extra key '" + key + "' clashes with a plan file field");
    if (!listed(kPlanExtraKeys, key))
      throw Error("plan extra key '" + key + "' is not a plan file field (kPlanExtraKeys)");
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
  for (const auto& [key, v] : j.items()) {
    if (listed(kPlanFileKeys, key)) continue;
    if (!listed(kPlanExtraKeys, key)) {
      std::string known;
      for (auto keys : {std::span<const std::string_view>(kPlanFileKeys),
                        std::span<const std::string_view>(kPlanExtraKeys)})
        for (std::string_view k : keys) known += (known.empty() ? "" : ", ") + std::string(k);
      fail("unknown key '" + key + "' (known: " + known + ")");
    }
    plan.extra[key] = v;
  }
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
    throw InvalidOption("plan_spec", "'" + std::string(path_or_spec) +
                                         "' is neither a plan file nor a SPEC (e.g. random:500, "
                                         "isogrid:5)");
  return make_plan(path_or_spec, seed);
}

}  // namespace gonio
