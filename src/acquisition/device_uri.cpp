// Parsing of device URIs (sim[:k=v,...], usb[:rig=RIG.json]) with the accepted range of every
// simulator option, and of the simulated fault list.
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

// The numeric options of a sim URI and what each accepts.
struct SimNumberOption {
  const char* key;
  double min, max;
  bool whole;
  const char* range;  // as the message states it
};

// noise: a scale of the detector noise model, up to read noise of 20% of the range (beyond that
// a reading is noise alone). drift: over a long session (10^4 s) at most the largest meter range
// (10 mW). stray: a fraction of the source power.
constexpr SimNumberOption kSimNumberOptions[] = {
    {"noise", 0.0, 1000.0, false, "a number from 0 to 1000"},
    {"seed", 0.0, 9.0e15, true, "a whole number from 0 to 9e15"},
    {"drift", -1e-6, 1e-6, false, "a number of W/s from -1e-6 to 1e-6"},
    {"stray", 0.0, 1.0, false, "a fraction from 0 to 1"},
};

const SimNumberOption* sim_number_option(const std::string& key) {
  for (const auto& o : kSimNumberOptions)
    if (key == o.key) return &o;
  return nullptr;
}

double check_sim_number(const std::string& uri_text, const SimNumberOption& o,
                        const std::string& value) {
  double v = 0;
  bool ok = false;
  try {
    std::size_t used = 0;
    v = std::stod(value, &used);
    ok = used == value.size() && std::isfinite(v);
  } catch (const std::exception&) {
    ok = false;
  }
  const std::string wanted = std::string(o.key) + " must be " + o.range;
  if (!ok)
    throw UsageError("device '" + uri_text + "': " + o.key + " '" + value +
                     "' is not a finite number (" + wanted + ")");
  if (v < o.min || v > o.max || (o.whole && v != std::floor(v)))
    throw UsageError("device '" + uri_text + "': " + o.key + " '" + value + "' is out of range (" +
                     wanted + ")");
  return v;
}

}  // namespace

double sim_uri_number(const DeviceUri& uri, const std::string& key, double fallback) {
  const SimNumberOption* o = sim_number_option(key);
  if (!o) throw Error("device '" + uri.text + "': '" + key + "' is not a numeric sim option");
  const auto it = uri.params.find(key);
  if (it == uri.params.end()) return fallback;
  return check_sim_number(uri.text, *o, it->second);
}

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
    const std::string value = item.substr(eq + 1);
    if (uri.scheme == "sim") {
      // Every value is checked here, before anything is opened or created.
      if (const SimNumberOption* o = sim_number_option(key)) {
        (void)check_sim_number(text, *o, value);
      } else if (key == "faults") {
        try {
          (void)parse_sim_faults(value);
        } catch (const UsageError& e) {
          throw UsageError("device '" + text + "': " + e.what());
        }
      }
    }
    uri.params[key] = value;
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
