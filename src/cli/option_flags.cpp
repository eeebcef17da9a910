// Library options fields to command-line flags (option_flags.hpp).
#include "option_flags.hpp"

#include <algorithm>
#include <utility>

namespace gonio::cli {
namespace {

// Fields whose flag is not their kebab-case name. How to add one: a line {field, flag}.
constexpr std::pair<std::string_view, std::string_view> kFlagExceptions[] = {
    {"format", "--to"},
    {"output", "-o"},
    {"material_name", "--name"},
    {"lights", "--light"},
    {"yaw_deg", "--yaw"},
    {"pitch_deg", "--pitch"},
    {"incidence_deg", "--theta-i"},
    {"max_theta_deg", "--max-theta"},
    {"ns_min", "--ns-range"},
    {"ns_max", "--ns-range"},
    {"fixed", "--fix"},
    {"plan_spec", "plan SPEC"},  // a positional SPEC or --plan: the messages name the SPEC
    {"reference_reflectance", "--reflectance"},
    {"dir", "--session"},
};

bool is_identifier(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
  });
}

}  // namespace

std::string flag_for_field(std::string_view field) {
  for (const auto& [name, flag] : kFlagExceptions)
    if (name == field) return std::string(flag);
  if (!is_identifier(field)) return std::string(field);
  std::string flag = "--";
  for (char c : field) flag += c == '_' ? '-' : c;
  return flag;
}

}  // namespace gonio::cli
