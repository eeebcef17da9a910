// Scan plans on a rig: one planning function for every SPEC, reachability reporting, ordering
// and the time estimate recorded in the plan file.
#include "gonio/acquisition/planning.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "gonio/acquisition/adaptive.hpp"
#include "gonio/acquisition/sweep.hpp"
#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

using nlohmann::json;

constexpr std::size_t kMaxChoices = 8;

bool same_angles(const AxisAngles& a, const AxisAngles& b) {
  for (int i = 0; i < kAxisCount; ++i)
    if (std::abs(a[static_cast<Axis>(i)] - b[static_cast<Axis>(i)]) > 1e-9) return false;
  return true;
}

json deg_point(const DirectionPair& d) {
  auto r = [](double rad) { return std::round(rad_to_deg(rad) * 1e9) / 1e9; };
  return json::array({r(d.theta_i), r(d.phi_i), r(d.theta_o), r(d.phi_o)});
}

Plan adaptive_plan(std::string_view spec, const Rig& rig, std::uint64_t seed) {
  Plan p = make_adaptive_plan(parse_adaptive_spec(spec, seed), rig);
  p.spec = std::string(spec);
  return p;
}

// A sweep plan as it records itself: its order and estimate are the sweeps'.
RigPlan sweep_rig_plan(const Plan& plan, const Rig& rig) {
  RigPlan out;
  out.plan = plan;
  const auto sweeps = acquisition::plan_sweeps(plan);
  Rig iso = rig;
  iso.isotropic_only = true;
  for (const auto& a : plan_axis_angles(plan, iso))
    if (a) out.angles.push_back(*a);
  out.estimate = acquisition::estimate_sweeps(rig, sweeps);
  out.generated_estimate = out.estimate;
  return out;
}

RigPlan plan_sweeps_on_rig(std::string_view spec, const Rig& rig) {
  acquisition::SweepPlan sp =
      acquisition::make_sweep_plan(acquisition::parse_sweep_spec(spec), rig);
  RigPlan out;
  out.plan = std::move(sp.plan);
  out.angles = std::move(sp.angles);
  out.estimate = sp.estimate;
  out.generated_estimate = sp.estimate;
  return out;
}

Plan sweep_plan(std::string_view spec, const Rig& rig, std::uint64_t) {
  return plan_sweeps_on_rig(spec, rig).plan;
}

// The plan kinds made for a rig. How to add one: see RigPlanKind in planning.hpp.
constexpr RigPlanKind kRigPlanKinds[] = {
    {"adaptive", "adaptive:N",
     "at most N geometries placed where a Phong fit is least certain (coarse=, batch=, "
     "candidates=, variant=)",
     adaptive_plan, nullptr},
    {"sweep", "sweep:STEP",
     "the geometries of isogrid:STEP measured while one axis sweeps (axis=tau|omega|delta, "
     "else the fastest; adaptive=N: sweeps through adaptive:N's geometries too, max_theta=)",
     sweep_plan, plan_sweeps_on_rig},
};

const RigPlanKind* find_rig_plan_kind(std::string_view path_or_spec) {
  const auto colon = path_or_spec.find(':');
  if (colon == std::string_view::npos) return nullptr;
  for (const RigPlanKind& k : kRigPlanKinds)
    if (k.name == path_or_spec.substr(0, colon)) return &k;
  return nullptr;
}

std::string joined(const std::vector<PlanKindInfo>& kinds, std::string_view PlanKindInfo::*field) {
  std::string out;
  for (const PlanKindInfo& k : kinds) out += (out.empty() ? "" : ", ") + std::string(k.*field);
  return out;
}

// A SPEC (not a plan file) of no kind: InvalidOption naming every kind, those made for a rig too.
void refuse_unknown_kind(std::string_view path_or_spec) {
  const std::filesystem::path file{std::string(path_or_spec)};
  std::error_code ec;
  const auto colon = path_or_spec.find(':');
  if (colon == std::string_view::npos || colon == 0 || std::filesystem::is_regular_file(file, ec) ||
      find_plan_kind(path_or_spec.substr(0, colon)))
    return;
  std::string detail = "'";
  detail.append(path_or_spec);
  detail.append("': unknown kind '");
  detail.append(path_or_spec.substr(0, colon));
  detail.append("' (known: ");
  detail.append(plan_kind_names());
  detail.append(")");
  throw InvalidOption("plan_spec", detail);
}

}  // namespace

std::span<const RigPlanKind> rig_plan_kinds() {
  return kRigPlanKinds;
}

std::vector<PlanKindInfo> all_plan_kinds() {
  std::vector<PlanKindInfo> out;
  for (const PlanKind& k : plan_kinds()) out.push_back({k.name, k.grammar, k.description, false});
  for (const RigPlanKind& k : kRigPlanKinds)
    out.push_back({k.name, k.grammar, k.description, true});
  return out;
}

std::string plan_kind_names() {
  return joined(all_plan_kinds(), &PlanKindInfo::name);
}

std::string plan_kind_grammars() {
  return joined(all_plan_kinds(), &PlanKindInfo::grammar);
}

std::string plan_kinds_help() {
  std::string out;
  for (const PlanKindInfo& k : all_plan_kinds())
    out += "  " + std::string(k.grammar) + "  " + std::string(k.description) + "\n";
  return out;
}

bool plan_needs_rig(std::string_view path_or_spec) {
  return find_rig_plan_kind(path_or_spec) != nullptr;
}

std::vector<AxisAngles> reachable_solutions(const Rig& rig, const DirectionPair& d,
                                            std::size_t max_choices) {
  max_choices = std::clamp<std::size_t>(max_choices, 1, kMaxChoices);
  std::vector<AxisAngles> out;
  const Solution first = solve(rig, d);
  if (!first.angles) return out;
  out.push_back(*first.angles);
  auto add = [&](const AxisAngles& a) {
    if (out.size() >= max_choices || !check_reachable(rig, a).reachable) return;
    for (const auto& o : out)
      if (same_angles(o, a)) return;
    out.push_back(a);
  };
  for (const AxisAngles& c : candidate_solutions(rig, d)) {
    add(c);
    // Whole turns of the rotation axes that stay within the limits.
    for (Axis ax : {Axis::Phi, Axis::Omega, Axis::Delta}) {
      if (ax == Axis::Phi && rig.isotropic_only) continue;
      for (double turn : {-360.0, 360.0}) {
        AxisAngles t = c;
        t[ax] += turn;
        add(t);
      }
    }
  }
  return out;
}

RigPlan plan_on_rig(const Plan& input, const Rig& rig_in, const PlanningOptions& options) {
  RigPlan out;
  const bool isotropic =
      options.isotropic.value_or(input.spec.rfind("isogrid:", 0) == 0) || rig_in.isotropic_only;
  Rig rig = rig_in;
  rig.isotropic_only = isotropic;
  std::vector<std::vector<AxisAngles>> choices;
  std::vector<DirectionPair> targets;
  choices.reserve(input.points.size());
  // Large plans keep fewer alternatives per target to bound memory.
  const std::size_t max_choices = input.points.size() > 200'000 ? 2 : kMaxChoices;
  for (std::size_t k = 0; k < input.points.size(); ++k) {
    const DirectionPair& d = input.points[k];
    auto sols = reachable_solutions(rig, d, max_choices);
    if (sols.empty()) {
      out.unreachable.push_back({k, d, solve(rig, d).reason});
      continue;
    }
    targets.push_back(d);
    choices.push_back(std::move(sols));
  }

  std::vector<AxisAngles> generated;
  generated.reserve(choices.size());
  for (const auto& c : choices) generated.push_back(c.front());
  out.generated_estimate = estimate_time(rig, generated);

  std::string method = "as generated";
  std::vector<std::size_t> order(choices.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  if (options.optimise_order && !choices.empty()) {
    OrderResult r = order_for_time(rig, choices, home_position(), options.order);
    order = std::move(r.order);
    out.angles = std::move(r.angles);
    method = r.method;
  } else {
    out.angles = generated;
  }
  out.estimate = estimate_time(rig, out.angles);
  // Never worse than the generated order.
  if (out.estimate.total_s() > out.generated_estimate.total_s()) {
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    out.angles = generated;
    out.estimate = out.generated_estimate;
    method = "as generated (no shorter order found)";
  }

  out.plan.spec = input.spec;
  out.plan.extra = input.extra;
  for (const char* key :
       {"rig", "requested", "unreachable", "order", "estimate", "axes", "axes_order", "isotropic"})
    out.plan.extra.erase(key);
  out.plan.points.reserve(order.size());
  // The direction recorded is the target; forward kinematics of the chosen angles reproduces it
  // (to rounding), or its rotation about the normal on a rig that holds phi.
  if (isotropic) {
    for (const AxisAngles& a : out.angles) out.plan.points.push_back(forward_kinematics(a));
  } else {
    for (std::size_t k : order) out.plan.points.push_back(targets[k]);
  }

  json unreachable = json::array();
  for (const auto& u : out.unreachable)
    unreachable.push_back(
        {{"index", u.index}, {"point", deg_point(u.target)}, {"reason", u.reason}});
  json axes = json::array();
  for (const auto& a : out.angles) {
    auto r = [](double v) { return std::round(v * 1e9) / 1e9; };
    axes.push_back(json::array({r(a.omega), r(a.tau), r(a.phi), r(a.delta)}));
  }
  json estimate = to_json(out.estimate);
  estimate["rig"] = rig.name;
  estimate["generated_order_total_s"] = out.generated_estimate.total_s();
  out.plan.extra["rig"] = rig.name;
  out.plan.extra["requested"] = input.points.size();
  out.plan.extra["unreachable"] = std::move(unreachable);
  out.plan.extra["order"] = method;
  if (isotropic)
    out.plan.extra["isotropic"] =
        "phi held at 0: points are the requested geometries rotated about the normal";
  out.plan.extra["estimate"] = std::move(estimate);
  out.plan.extra["axes_order"] = "omega, tau, phi, delta (degrees)";
  out.plan.extra["axes"] = std::move(axes);
  return out;
}

RigPlan make_rig_plan(std::string_view path_or_spec, const Rig& rig,
                      const PlanningOptions& options) {
  if (const RigPlanKind* kind = find_rig_plan_kind(path_or_spec)) {
    if (kind->plan) return kind->plan(path_or_spec, rig);
    return plan_on_rig(kind->make(path_or_spec, rig, options.seed), rig, options);
  }
  refuse_unknown_kind(path_or_spec);
  Plan loaded = load_plan(path_or_spec, options.seed);
  // A sweep plan's order is its sweeps': kept as it is.
  if (acquisition::is_sweep_plan(loaded)) return sweep_rig_plan(loaded, rig);
  return plan_on_rig(loaded, rig, options);
}

Plan load_plan_for_rig(std::string_view path_or_spec, const Rig& rig,
                       const PlanningOptions& options) {
  if (plan_needs_rig(path_or_spec)) return make_rig_plan(path_or_spec, rig, options).plan;
  refuse_unknown_kind(path_or_spec);
  return load_plan(path_or_spec, options.seed);
}

std::vector<std::optional<AxisAngles>> plan_axis_angles(const Plan& plan, const Rig& rig) {
  std::vector<std::optional<AxisAngles>> out(plan.points.size());
  const json* axes = nullptr;
  if (auto it = plan.extra.find("axes");
      it != plan.extra.end() && it->is_array() && it->size() == plan.points.size())
    axes = &*it;
  for (std::size_t k = 0; k < plan.points.size(); ++k) {
    const DirectionPair& d = plan.points[k];
    if (axes) {
      const json& row = (*axes)[k];
      if (row.is_array() && row.size() == 4 && row[0].is_number() && row[1].is_number() &&
          row[2].is_number() && row[3].is_number()) {
        AxisAngles a{row[0].get<double>(), row[1].get<double>(), row[2].get<double>(),
                     row[3].get<double>()};
        // Use the recorded angles only when they are reachable and give this geometry.
        const DirectionPair f = forward_kinematics(a);
        const bool same = rig.isotropic_only
                              ? std::abs(std::cos(f.theta_i) - std::cos(d.theta_i)) < 1e-6 &&
                                    std::abs(std::cos(f.theta_o) - std::cos(d.theta_o)) < 1e-6
                              : (f.wi() - d.wi()).norm() < 1e-6 && (f.wo() - d.wo()).norm() < 1e-6;
        if (same && check_reachable(rig, a).reachable) {
          out[k] = a;
          continue;
        }
      }
    }
    out[k] = solve(rig, d).angles;
  }
  return out;
}

std::string format_unreachable(const std::vector<UnreachableTarget>& unreachable,
                               std::size_t max_examples) {
  if (unreachable.empty()) return "";
  struct Group {
    std::size_t count = 0;
    std::string example;
    bool varied = false;
  };
  std::map<std::string, Group> by_reason;
  for (const auto& u : unreachable) {
    // Group by the reason without its numbers so "omega 181 deg" and "omega 185 deg" count once.
    const std::string& r = u.reason;
    std::string key;
    for (std::size_t i = 0; i < r.size();) {
      const bool starts_number =
          std::isdigit(static_cast<unsigned char>(r[i])) ||
          (r[i] == '-' && i + 1 < r.size() && std::isdigit(static_cast<unsigned char>(r[i + 1])));
      if (!starts_number) {
        key += r[i++];
        continue;
      }
      ++i;
      while (i < r.size() && (std::isdigit(static_cast<unsigned char>(r[i])) || r[i] == '.' ||
                              ((r[i] == 'e' || r[i] == 'E') && i + 1 < r.size() &&
                               (r[i + 1] == '+' || r[i + 1] == '-' ||
                                std::isdigit(static_cast<unsigned char>(r[i + 1]))))))
        i += (r[i] == 'e' || r[i] == 'E') ? 2 : 1;
      key += '#';
    }
    Group& g = by_reason[key];
    if (g.count++ == 0)
      g.example = r;
    else if (g.example != r)
      g.varied = true;
  }
  std::string out =
      std::to_string(unreachable.size()) +
      " target(s) unreachable on this rig (listed under \"unreachable\" in the plan):\n";
  for (const auto& [key, entry] : by_reason)
    out += "  " + std::to_string(entry.count) + (entry.varied ? " x e.g. " : " x ") +
           entry.example + "\n";
  char line[200];
  for (std::size_t k = 0; k < unreachable.size() && k < max_examples; ++k) {
    const auto& u = unreachable[k];
    std::snprintf(line, sizeof line, "  (%.4g, %.4g, %.4g, %.4g) deg: %s\n",
                  rad_to_deg(u.target.theta_i), rad_to_deg(u.target.phi_i),
                  rad_to_deg(u.target.theta_o), rad_to_deg(u.target.phi_o), u.reason.c_str());
    out += line;
  }
  if (unreachable.size() > max_examples)
    out += "  ... and " + std::to_string(unreachable.size() - max_examples) + " more\n";
  return out;
}

}  // namespace gonio::acquisition
