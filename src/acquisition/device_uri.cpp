// Parsing of device URIs (sim[:k=v,...], usb[:rig=RIG.json]) and of the simulated fault list.
#include <charconv>
#include <cmath>
#include <set>
#include <stdexcept>

#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"

namespace gonio {

namespace {

std::uint64_t parse_count(const std::string& s, const std::string& what) {
  std::uint64_t v = 0;
  const auto* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  if (s.empty() || r.ec != std::errc() || r.ptr != end)
    throw UsageError("device URI: " + what + " '" + s + "' is not a whole number");
  return v;
}

}  // namespace

DeviceUri parse_device_uri(const std::string& text) {
  DeviceUri uri;
  uri.text = text;
  const auto colon = text.find(':');
  uri.scheme = text.substr(0, colon);
  std::set<std::string> allowed;
  if (uri.scheme == "sim")
    allowed = {"material", "noise", "seed", "faults", "rig", "drift", "stray"};
  else if (uri.scheme == "usb")
    allowed = {"rig"};
  else
    throw UsageError("device '" + text + "': expected sim[:key=value,...] or usb[:rig=RIG.json]");
  if (colon == std::string::npos || colon + 1 == text.size()) return uri;
  std::size_t pos = colon + 1;
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw UsageError("device '" + text + "': '" + item + "' is not key=value");
    const std::string key = item.substr(0, eq);
    if (!allowed.count(key)) {
      std::string keys;
      for (const auto& k : allowed) keys += (keys.empty() ? "" : ", ") + k;
      throw UsageError("device '" + text + "': unknown key '" + key + "' (known: " + keys + ")");
    }
    if (uri.params.count(key)) throw UsageError("device '" + text + "': '" + key + "' given twice");
    uri.params[key] = item.substr(eq + 1);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return uri;
}

SimFaults parse_sim_faults(const std::string& text) {
  SimFaults f;
  if (text.empty() || text == "none") return f;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const auto plus = text.find('+', pos);
    const std::string item =
        text.substr(pos, plus == std::string::npos ? std::string::npos : plus - pos);
    const auto colon = item.find(':');
    const std::string kind = item.substr(0, colon);
    const std::string arg = colon == std::string::npos ? "" : item.substr(colon + 1);
    if (kind == "timeout") {
      f.timeout_every = arg.empty() ? 50 : parse_count(arg, "timeout interval");
      if (f.timeout_every < 2) throw UsageError("faults: timeout interval must be at least 2");
    } else if (kind == "corrupt" || kind == "truncate") {
      std::uint64_t& every = kind == "corrupt" ? f.corrupt_every : f.truncate_every;
      every = arg.empty() ? 50 : parse_count(arg, kind + " interval");
      if (every < 2) throw UsageError("faults: " + kind + " interval must be at least 2");
    } else if (kind == "disconnect") {
      f.disconnect_after = arg.empty() ? 500 : parse_count(arg, "disconnect point");
      if (f.disconnect_after == 0) throw UsageError("faults: disconnect point must be positive");
    } else if (kind == "saturate") {
      if (!arg.empty()) throw UsageError("faults: 'saturate' takes no argument");
      f.saturate = true;
    } else if (kind == "limit" || kind == "stall") {
      const auto at = arg.find('@');
      const std::string axis = arg.substr(0, at);
      try {
        (void)parse_axis(axis);
      } catch (const Error&) {
        throw UsageError("faults: '" + item + "': '" + axis +
                         "' is not an axis (omega, tau, phi, delta)");
      }
      if (at == std::string::npos)
        throw UsageError("faults: '" + item + "' needs @" +
                         (kind == "limit" ? "DEG (where the switch is)" : "N (the first sample)"));
      const std::string where = arg.substr(at + 1);
      if (kind == "limit") {
        f.limit_axis = axis;
        try {
          std::size_t used = 0;
          f.limit_deg = std::stod(where, &used);
          if (used != where.size() || !std::isfinite(f.limit_deg)) throw std::invalid_argument("");
        } catch (const std::exception&) {
          throw UsageError("faults: '" + item + "': '" + where + "' is not an angle in degrees");
        }
      } else {
        f.stall_axis = axis;
        f.stall_from_sample = parse_count(where, "sample number");
      }
    } else {
      throw UsageError(
          "faults: unknown fault '" + item +
          "' (timeout[:N], corrupt[:N], truncate[:N], disconnect[:N], saturate, limit:AXIS@DEG, "
          "stall:AXIS@N)");
    }
    if (plus == std::string::npos) break;
    pos = plus + 1;
  }
  return f;
}

}  // namespace gonio
