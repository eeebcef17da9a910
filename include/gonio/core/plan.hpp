// Scan plans: the list of (wi, wo) geometries to measure, from a SPEC (cli.md) or a plan file.
// Core handles the geometric kinds (random, grid, isogrid, inplane, rusinkiewicz); the acquisition
// layer adds adaptive plans and ordering on a rig.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio {

struct Plan {
  std::string spec;                    // the SPEC it was made from, e.g. "isogrid:5"
  std::vector<DirectionPair> points;   // radians
  nlohmann::json extra = nlohmann::json::object();  // kind-specific facts (unreachable, order...)
};

// Makes a plan from a SPEC: "random:N", "grid:STEP", "isogrid:STEP", "inplane:STEP",
// "rusinkiewicz:NH,ND,NP". Options of a kind may follow after commas ("random:500,seed=3",
// "grid:10,max_theta=80"). Throws UsageError for a malformed SPEC.
Plan make_plan(std::string_view spec, std::uint64_t seed = 0);

Plan read_plan(const std::filesystem::path& path);
void write_plan(const std::filesystem::path& path, const Plan& plan);
nlohmann::json to_json(const Plan& plan);
Plan plan_from_json(const nlohmann::json& j, const std::string& source);

// A path to an existing plan file, or else an inline SPEC.
Plan load_plan(std::string_view path_or_spec, std::uint64_t seed = 0);

}  // namespace gonio
