// Parsing of device URIs (sim[:k=v,...], usb[:rig=RIG.json]) against the option table of
// device_uri.hpp, and of the simulated fault list against its table of fault kinds.
#include "gonio/acquisition/device_uri.hpp"

#include <charconv>
#include <cmath>
#include <stdexcept>

#include "gonio/acquisition/rig.hpp"
#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

constexpr const char* kFaultsField = "sim:faults";

const SimUriOption* sim_option(std::string_view key) {
  for (const auto& o : kSimUriOptions)
    if (key == o.name) return &o;
  return nullptr;
}

std::string sim_field(std::string_view key) {
  return "sim:" + std::string(key);
}

double check_sim_number(const std::string& uri_text, const SimUriOption& o,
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
  if (!ok || v < o.min || v > o.max || (o.whole && v != std::floor(v)))
    throw InvalidOption(sim_field(o.name), "must be " + std::string(o.accepts) + ", got '" + value +
                                               "' (device '" + uri_text + "')");
  return v;
}

std::string known_keys(std::string_view scheme) {
  std::string keys;
  const auto add = [&](std::string_view k) { keys += (keys.empty() ? "" : ", ") + std::string(k); };
  if (scheme == "sim")
    for (const auto& o : kSimUriOptions) add(o.name);
  else
    for (const auto k : kUsbUriOptions) add(k);
  return keys;
}

bool allowed_key(std::string_view scheme, std::string_view key) {
  if (scheme == "sim") return sim_option(key) != nullptr;
  for (const auto k : kUsbUriOptions)
    if (k == key) return true;
  return false;
}

// ---- faults ---------------------------------------------------------------------------------

[[noreturn]] void bad_fault(const std::string& detail) {
  throw InvalidOption(kFaultsField, detail);
}

std::uint64_t parse_count(const std::string& item, const std::string& s, const char* what) {
  std::uint64_t v = 0;
  const auto* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  if (s.empty() || r.ec != std::errc() || r.ptr != end)
    bad_fault("'" + item + "': " + what + " '" + s + "' is not a whole number");
  return v;
}

std::string axis_names() {
  std::string names;
  for (int i = 0; i < kAxisCount; ++i) names += (i ? ", " : "") + to_string(static_cast<Axis>(i));
  return names;
}

std::string known_faults() {
  std::string forms;
  for (const auto& k : kSimFaultKinds) forms += (forms.empty() ? "" : ", ") + std::string(k.form);
  return forms;
}

void apply_fault(const SimFaultKind& kind, const std::string& item, const std::string& arg,
                 SimFaults& f) {
  switch (kind.argument) {
    case SimFaultArgument::None:
      if (!arg.empty()) bad_fault("'" + std::string(kind.name) + "' takes no argument");
      f.*kind.flag = true;
      return;
    case SimFaultArgument::Interval:
    case SimFaultArgument::Point: {
      const bool interval = kind.argument == SimFaultArgument::Interval;
      const std::uint64_t n =
          arg.empty() ? kind.default_count
                      : parse_count(item, arg, interval ? "the interval" : "the transfer");
      if (interval && n < 2)
        bad_fault("'" + item + "': the interval N of " + std::string(kind.form) +
                  " must be at least 2");
      if (!interval && n == 0)
        bad_fault("'" + item + "': N of " + std::string(kind.form) + " must be positive");
      f.*kind.count = n;
      return;
    }
    case SimFaultArgument::AxisAngle:
    case SimFaultArgument::AxisSample: {
      const auto at = arg.find('@');
      const std::string axis = arg.substr(0, at);
      try {
        (void)parse_axis(axis);
      } catch (const Error&) {
        bad_fault("'" + item + "': '" + axis + "' is not an axis (" + axis_names() + ")");
      }
      if (at == std::string::npos) bad_fault("'" + item + "' is not " + std::string(kind.form));
      const std::string where = arg.substr(at + 1);
      f.*kind.axis = axis;
      if (kind.argument == SimFaultArgument::AxisSample) {
        f.*kind.count = parse_count(item, where, "the sample");
        return;
      }
      double deg = 0;
      try {
        std::size_t used = 0;
        deg = std::stod(where, &used);
        if (used != where.size() || !std::isfinite(deg)) throw std::invalid_argument(where);
      } catch (const std::exception&) {
        bad_fault("'" + item + "': '" + where + "' is not an angle in degrees");
      }
      f.*kind.angle = deg;
      return;
    }
  }
}

}  // namespace

double sim_uri_number(const DeviceUri& uri, std::string_view key) {
  const SimUriOption* o = sim_option(key);
  if (!o || !o->numeric)
    throw Error("device '" + uri.text + "': '" + std::string(key) +
                "' is not a numeric sim option");
  const auto it = uri.params.find(std::string(key));
  return check_sim_number(uri.text, *o,
                          it == uri.params.end() ? std::string(o->fallback) : it->second);
}

std::string sim_uri_text(const DeviceUri& uri, std::string_view key) {
  const SimUriOption* o = sim_option(key);
  if (!o) throw Error("device '" + uri.text + "': '" + std::string(key) + "' is no sim option");
  const auto it = uri.params.find(std::string(key));
  return it == uri.params.end() ? std::string(o->fallback) : it->second;
}

DeviceUri parse_device_uri(const std::string& text) {
  DeviceUri uri;
  uri.text = text;
  const auto colon = text.find(':');
  uri.scheme = text.substr(0, colon);
  if (uri.scheme != "sim" && uri.scheme != "usb")
    throw InvalidOption("device",
                        "'" + text + "' is not sim[:key=value,...] or usb[:rig=RIG.json]");
  if (colon == std::string::npos || colon + 1 == text.size()) return uri;
  std::size_t pos = colon + 1;
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw InvalidOption("device", "'" + text + "': '" + item + "' is not key=value");
    const std::string key = item.substr(0, eq);
    if (!allowed_key(uri.scheme, key))
      throw InvalidOption("device", "'" + text + "': unknown key '" + key +
                                        "' (known: " + known_keys(uri.scheme) + ")");
    if (uri.params.count(key))
      throw InvalidOption("device", "'" + text + "': '" + key + "' given twice");
    const std::string value = item.substr(eq + 1);
    if (uri.scheme == "sim") {
      // Every value is checked here, before anything is opened or created.
      const SimUriOption& o = *sim_option(key);
      if (o.numeric) {
        (void)check_sim_number(text, o, value);
      } else if (key == "faults") {
        try {
          (void)parse_sim_faults(value);
        } catch (const InvalidOption& e) {
          throw InvalidOption(e.field(), e.detail() + " (device '" + text + "')");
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
    const std::string name = item.substr(0, colon);
    const std::string arg = colon == std::string::npos ? "" : item.substr(colon + 1);
    const SimFaultKind* kind = nullptr;
    for (const auto& k : kSimFaultKinds)
      if (name == k.name) kind = &k;
    if (!kind) bad_fault("has an unknown fault '" + item + "' (known: " + known_faults() + ")");
    apply_fault(*kind, item, arg, f);
    if (plus == std::string::npos) break;
    pos = plus + 1;
  }
  return f;
}

}  // namespace gonio::acquisition
