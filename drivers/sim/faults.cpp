// Parsing and printing of the fault-injection plan of the simulated devices.
#include "gonio/drivers/faults.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "gonio/core/error.hpp"

namespace gonio {

namespace {

std::uint64_t parse_count(std::string_view item, std::string_view value) {
  std::uint64_t n = 0;
  const auto* end = value.data() + value.size();
  auto [p, ec] = std::from_chars(value.data(), end, n);
  if (ec != std::errc() || p != end || n == 0)
    throw Error("fault '" + std::string(item) + "': expected a count >= 1 after '@'");
  return n;
}

double parse_angle(std::string_view item, std::string_view value) {
  try {
    std::size_t used = 0;
    const double d = std::stod(std::string(value), &used);
    if (used != value.size() || !std::isfinite(d)) throw Error("");
    return d;
  } catch (const std::exception&) {
    throw Error("fault '" + std::string(item) + "': expected an angle in degrees after '@'");
  }
}

}  // namespace

bool FaultPlan::empty() const {
  return disconnect_at_transfer == 0 && drop_reply_at.empty() && corrupt_reply_at.empty() &&
         truncate_reply_at.empty() && !mute && !silent && !stalled && !limit_at_deg;
}

FaultPlan FaultPlan::parse(std::string_view text) {
  FaultPlan plan;
  std::size_t at = 0;
  while (at <= text.size()) {
    std::size_t end = text.find_first_of(",+", at);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view item = text.substr(at, end - at);
    at = end + 1;
    if (item.empty()) continue;
    const std::size_t sep = item.find('@');
    const std::string_view name = item.substr(0, sep);
    const std::string_view value = sep == std::string_view::npos ? "" : item.substr(sep + 1);
    const bool has_value = sep != std::string_view::npos;
    if (name == "disconnect" && has_value)
      plan.disconnect_at_transfer = parse_count(item, value);
    else if (name == "drop" && has_value)
      plan.drop_reply_at.push_back(parse_count(item, value));
    else if (name == "corrupt" && has_value)
      plan.corrupt_reply_at.push_back(parse_count(item, value));
    else if (name == "truncate" && has_value)
      plan.truncate_reply_at.push_back(parse_count(item, value));
    else if (name == "limit" && has_value)
      plan.limit_at_deg = parse_angle(item, value);
    else if (name == "mute" && !has_value)
      plan.mute = true;
    else if (name == "silent" && !has_value)
      plan.silent = true;
    else if (name == "stall" && !has_value)
      plan.stalled = true;
    else
      throw Error("unknown fault '" + std::string(item) +
                  "' (known: disconnect@K, drop@K, corrupt@K, truncate@K, mute, silent, stall, "
                  "limit@DEG)");
  }
  return plan;
}

std::string FaultPlan::to_string() const {
  std::string out;
  auto add = [&](const std::string& s) { out += (out.empty() ? "" : ",") + s; };
  if (disconnect_at_transfer) add("disconnect@" + std::to_string(disconnect_at_transfer));
  for (auto k : drop_reply_at) add("drop@" + std::to_string(k));
  for (auto k : corrupt_reply_at) add("corrupt@" + std::to_string(k));
  for (auto k : truncate_reply_at) add("truncate@" + std::to_string(k));
  if (mute) add("mute");
  if (silent) add("silent");
  if (stalled) add("stall");
  if (limit_at_deg) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "limit@%g", *limit_at_deg);
    add(buf);
  }
  return out;
}

}  // namespace gonio
