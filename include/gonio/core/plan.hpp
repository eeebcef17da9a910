// Scan plans: the list of (wi, wo) geometries to measure, from a SPEC (cli.md) or a plan file.
// Core handles the geometric kinds (the table plan_kinds()); the acquisition layer adds the kinds
// made for a rig (adaptive) and ordering on a rig.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio {

struct Plan {
  std::string spec;                                 // the SPEC it was made from, e.g. "isogrid:5"
  std::vector<DirectionPair> points;                // radians
  nlohmann::json extra = nlohmann::json::object();  // kind-specific facts (unreachable, order...)
};

// One geometric kind of plan SPEC ("KIND:ARGS[,key=value...]", options seed= and max_theta=).
// How to add one: a function making its points in src/core/plan.cpp and a line in kPlanKinds
// there; make_plan and every list and help text of the command line (through the acquisition
// layer's all_plan_kinds(), which adds the kinds made for a rig) follow from the table.
struct PlanKind {
  std::string_view name;         // "random"
  std::string_view grammar;      // "random:N"
  std::string_view description;  // one line
  Plan (*make)(std::string_view spec, std::uint64_t seed);
};
std::span<const PlanKind> plan_kinds();
// The kind named `name` ("random", not "random:10"), or nullptr.
const PlanKind* find_plan_kind(std::string_view name);

// The extra keys a plan file may hold besides format, version, spec, angles and points: those
// the plan kinds and the acquisition layer's planning write. How to add one: a line in
// kPlanExtraKeys (src/core/plan.cpp); to_json refuses to write, and plan_from_json to read, any
// other.
std::span<const std::string_view> plan_extra_keys();

// Makes a plan from a SPEC of a kind of plan_kinds() ("random:500,seed=3",
// "grid:10,max_theta=80"). Throws InvalidOption (field "plan_spec") for a malformed SPEC.
Plan make_plan(std::string_view spec, std::uint64_t seed = 0);

Plan read_plan(const std::filesystem::path& path);
void write_plan(const std::filesystem::path& path, const Plan& plan);
nlohmann::json to_json(const Plan& plan);
Plan plan_from_json(const nlohmann::json& j, const std::string& source);

// A path to an existing plan file, or else an inline SPEC (InvalidOption "plan_spec" when it is
// neither).
Plan load_plan(std::string_view path_or_spec, std::uint64_t seed = 0);

}  // namespace gonio
