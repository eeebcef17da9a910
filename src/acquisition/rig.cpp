// The rig model: reading, validating and writing rig JSON files, and the default simulated rig.
#include "gonio/acquisition/rig.hpp"

#include <cmath>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"

namespace gonio::acquisition {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw Error("rig file " + source + ": " + what);
}

void reject_unknown_keys(const json& j, const std::set<std::string>& known,
                         const std::string& source, const std::string& where) {
  for (const auto& [key, value] : j.items()) {
    (void)value;
    if (!known.count(key)) fail(source, "unknown key \"" + key + "\" in " + where);
  }
}

const json& require_object(const json& j, const char* key, const std::string& source,
                           const std::string& where) {
  if (!j.contains(key)) fail(source, std::string("missing \"") + key + "\" in " + where);
  const json& v = j.at(key);
  if (!v.is_object())
    fail(source, std::string("\"") + key + "\" in " + where + " must be an object");
  return v;
}

// Reads an optional number into `out`, keeping the default when the key is absent.
void read_number(const json& j, const char* key, double& out, const std::string& source,
                 const std::string& where) {
  if (!j.contains(key)) return;
  const json& v = j.at(key);
  if (!v.is_number())
    fail(source, std::string("\"") + key + "\" in " + where + " must be a number");
  out = v.get<double>();
  if (!std::isfinite(out))
    fail(source, std::string("\"") + key + "\" in " + where + " is not finite");
}

void read_int(const json& j, const char* key, int& out, const std::string& source,
              const std::string& where) {
  if (!j.contains(key)) return;
  const json& v = j.at(key);
  if (!v.is_number_integer())
    fail(source, std::string("\"") + key + "\" in " + where + " must be an integer");
  const auto value = v.get<long long>();
  if (value < -1000000 || value > 1000000)
    fail(source, std::string("\"") + key + "\" in " + where + " is out of range");
  out = static_cast<int>(value);
}

void read_string(const json& j, const char* key, std::string& out, const std::string& source,
                 const std::string& where) {
  if (!j.contains(key)) return;
  const json& v = j.at(key);
  if (!v.is_string())
    fail(source, std::string("\"") + key + "\" in " + where + " must be a string");
  out = v.get<std::string>();
}

void read_bool(const json& j, const char* key, bool& out, const std::string& source,
               const std::string& where) {
  if (!j.contains(key)) return;
  const json& v = j.at(key);
  if (!v.is_boolean())
    fail(source, std::string("\"") + key + "\" in " + where + " must be true or false");
  out = v.get<bool>();
}

AxisConfig axis_from_json(const json& j, const std::string& source, std::size_t index) {
  const std::string where = "axes[" + std::to_string(index) + "]";
  if (!j.is_object()) fail(source, where + " must be an object");
  reject_unknown_keys(
      j,
      {"axis", "serial", "stage_model", "counts_per_degree", "min_deg", "max_deg",
       "home_offset_deg", "max_velocity_deg_s", "acceleration_deg_s2", "settle_s", "backlash_deg"},
      source, where);
  AxisConfig a;
  if (!j.contains("axis") || !j.at("axis").is_string())
    fail(source, where + " needs \"axis\": one of omega, tau, phi, delta");
  try {
    a.axis = parse_axis(j.at("axis").get<std::string>());
  } catch (const Error& e) {
    fail(source, where + ": " + e.what());
  }
  if (!j.contains("serial")) fail(source, where + " needs \"serial\"");
  read_string(j, "serial", a.serial, source, where);
  read_string(j, "stage_model", a.stage_model, source, where);
  read_number(j, "counts_per_degree", a.counts_per_degree, source, where);
  read_number(j, "min_deg", a.min_deg, source, where);
  read_number(j, "max_deg", a.max_deg, source, where);
  read_number(j, "home_offset_deg", a.home_offset_deg, source, where);
  read_number(j, "max_velocity_deg_s", a.max_velocity_deg_s, source, where);
  read_number(j, "acceleration_deg_s2", a.acceleration_deg_s2, source, where);
  read_number(j, "settle_s", a.settle_s, source, where);
  read_number(j, "backlash_deg", a.backlash_deg, source, where);
  return a;
}

AxisConfig k10cr1_axis(Axis axis, std::string serial, double min_deg, double max_deg) {
  AxisConfig a;
  a.axis = axis;
  a.serial = std::move(serial);
  a.stage_model = "K10CR1";
  a.counts_per_degree = 409600.0 / 3.0;
  a.min_deg = min_deg;
  a.max_deg = max_deg;
  a.home_offset_deg = 0;
  a.max_velocity_deg_s = 10;
  a.acceleration_deg_s2 = 10;
  a.settle_s = 0.1;
  a.backlash_deg = 0;
  return a;
}

}  // namespace

std::string to_string(Axis a) {
  switch (a) {
    case Axis::Omega:
      return "omega";
    case Axis::Tau:
      return "tau";
    case Axis::Phi:
      return "phi";
    case Axis::Delta:
      return "delta";
  }
  return "unknown";
}

Axis parse_axis(std::string_view name) {
  if (name == "omega") return Axis::Omega;
  if (name == "tau") return Axis::Tau;
  if (name == "phi") return Axis::Phi;
  if (name == "delta") return Axis::Delta;
  throw Error("unknown axis \"" + std::string(name) + "\" (expected omega, tau, phi or delta)");
}

double DetectorConfig::solid_angle_sr() const {
  const double r = aperture_radius_mm, d = distance_mm;
  return 2.0 * kPi * (1.0 - d / std::sqrt(d * d + r * r));
}

Rig default_sim_rig() {
  Rig rig;
  rig.name = "simulated";
  rig.axes = {k10cr1_axis(Axis::Omega, "55000001", -180, 180),
              k10cr1_axis(Axis::Tau, "55000002", -90, 90),
              k10cr1_axis(Axis::Phi, "55000003", -180, 180),
              k10cr1_axis(Axis::Delta, "55000004", -175, 175)};
  rig.detector.aperture_radius_mm = 2.5;
  rig.detector.distance_mm = 250;
  rig.source.min_detector_separation_deg = 5;
  rig.source.beam_power_w = 1e-3;
  rig.radiometer.serial = "P5000001";
  rig.radiometer.channels = {Channel{"P", 532.0}};
  rig.radiometer.integration_s = 0.05;
  rig.radiometer.averaging = 1;
  rig.isotropic_only = false;
  rig.tau_singularity_margin_deg = 1.0;
  return rig;
}

void validate_rig(const Rig& rig, const std::string& source) {
  if (rig.axes.size() != static_cast<std::size_t>(kAxisCount))
    fail(source,
         "needs exactly 4 axes (omega, tau, phi, delta), found " + std::to_string(rig.axes.size()));
  std::set<std::string> serials;
  for (int i = 0; i < kAxisCount; ++i) {
    const AxisConfig& a = rig.axes[i];
    const std::string where = "axis " + to_string(a.axis);
    if (static_cast<int>(a.axis) != i) fail(source, "axes out of order at " + where);
    if (a.serial.size() != 8 || a.serial.find_first_not_of("0123456789") != std::string::npos)
      fail(source, where + ": serial \"" + a.serial + "\" is not an 8-digit APT serial number");
    if (!serials.insert(a.serial).second)
      fail(source, where + ": serial " + a.serial + " drives more than one axis");
    auto finite = [&](double v, const char* name) {
      if (!std::isfinite(v)) fail(source, where + ": " + name + " is not finite");
    };
    finite(a.counts_per_degree, "counts_per_degree");
    finite(a.min_deg, "min_deg");
    finite(a.max_deg, "max_deg");
    finite(a.home_offset_deg, "home_offset_deg");
    finite(a.max_velocity_deg_s, "max_velocity_deg_s");
    finite(a.acceleration_deg_s2, "acceleration_deg_s2");
    finite(a.settle_s, "settle_s");
    finite(a.backlash_deg, "backlash_deg");
    if (a.counts_per_degree <= 0) fail(source, where + ": counts_per_degree must be positive");
    if (!(a.min_deg < a.max_deg)) fail(source, where + ": min_deg must be below max_deg");
    if (a.min_deg < -720 || a.max_deg > 720)
      fail(source, where + ": limits must lie within [-720, 720] degrees");
    if (a.max_velocity_deg_s <= 0) fail(source, where + ": max_velocity_deg_s must be positive");
    if (a.acceleration_deg_s2 <= 0) fail(source, where + ": acceleration_deg_s2 must be positive");
    if (a.settle_s < 0 || a.settle_s > 3600)
      fail(source, where + ": settle_s must be in [0, 3600]");
    if (a.backlash_deg < 0 || a.backlash_deg > 10)
      fail(source, where + ": backlash_deg must be in [0, 10]");
  }
  const auto& d = rig.detector;
  if (!(d.aperture_radius_mm > 0) || !std::isfinite(d.aperture_radius_mm))
    fail(source, "detector aperture_radius_mm must be positive");
  if (!(d.distance_mm > 0) || !std::isfinite(d.distance_mm))
    fail(source, "detector distance_mm must be positive");
  if (d.aperture_radius_mm >= d.distance_mm)
    fail(source, "detector aperture_radius_mm must be smaller than distance_mm");
  const auto& s = rig.source;
  if (!(s.min_detector_separation_deg >= 0 && s.min_detector_separation_deg < 90))
    fail(source, "source min_detector_separation_deg must be in [0, 90)");
  if (!(s.beam_power_w > 0) || !std::isfinite(s.beam_power_w))
    fail(source, "source beam_power_w must be positive");
  const auto& r = rig.radiometer;
  if (r.serial.empty()) fail(source, "radiometer serial is empty");
  if (r.channels.empty()) fail(source, "radiometer needs at least one channel");
  std::set<std::string> names;
  for (const auto& c : r.channels) {
    if (c.name.empty()) fail(source, "radiometer channel with an empty name");
    if (!names.insert(c.name).second)
      fail(source, "radiometer channel \"" + c.name + "\" repeated");
    if (c.wavelength_nm && !(*c.wavelength_nm > 0 && std::isfinite(*c.wavelength_nm)))
      fail(source, "radiometer channel \"" + c.name + "\": wavelength_nm must be positive");
  }
  if (!(r.integration_s > 0 && r.integration_s <= 3600))
    fail(source, "radiometer integration_s must be in (0, 3600]");
  if (r.averaging < 1 || r.averaging > 100000)
    fail(source, "radiometer averaging must be in [1, 100000]");
  if (!(rig.tau_singularity_margin_deg >= 0 && rig.tau_singularity_margin_deg < 45))
    fail(source, "tau_singularity_margin_deg must be in [0, 45)");
}

Rig rig_from_json(const json& j, const std::string& source) {
  if (!j.is_object()) fail(source, "the document must be a JSON object");
  reject_unknown_keys(j,
                      {"name", "axes", "detector", "source", "radiometer", "isotropic_only",
                       "tau_singularity_margin_deg"},
                      source, "the rig");
  Rig rig = default_sim_rig();
  read_string(j, "name", rig.name, source, "the rig");
  read_bool(j, "isotropic_only", rig.isotropic_only, source, "the rig");
  read_number(j, "tau_singularity_margin_deg", rig.tau_singularity_margin_deg, source, "the rig");

  if (!j.contains("axes")) fail(source, "missing \"axes\"");
  const json& axes = j.at("axes");
  if (!axes.is_array()) fail(source, "\"axes\" must be an array");
  if (axes.size() != static_cast<std::size_t>(kAxisCount))
    fail(source, "\"axes\" needs exactly 4 entries (omega, tau, phi, delta), found " +
                     std::to_string(axes.size()));
  std::vector<std::optional<AxisConfig>> by_axis(kAxisCount);
  for (std::size_t i = 0; i < axes.size(); ++i) {
    AxisConfig a = axis_from_json(axes[i], source, i);
    auto& slot = by_axis[static_cast<int>(a.axis)];
    if (slot) fail(source, "axis " + to_string(a.axis) + " appears twice");
    slot = a;
  }
  rig.axes.clear();
  for (auto& a : by_axis) rig.axes.push_back(*a);  // all four present: size 4 and no repeats

  const json& det = require_object(j, "detector", source, "the rig");
  reject_unknown_keys(det, {"aperture_radius_mm", "distance_mm"}, source, "detector");
  read_number(det, "aperture_radius_mm", rig.detector.aperture_radius_mm, source, "detector");
  read_number(det, "distance_mm", rig.detector.distance_mm, source, "detector");

  if (j.contains("source")) {
    const json& src = require_object(j, "source", source, "the rig");
    reject_unknown_keys(src, {"min_detector_separation_deg", "beam_power_w"}, source, "source");
    read_number(src, "min_detector_separation_deg", rig.source.min_detector_separation_deg, source,
                "source");
    read_number(src, "beam_power_w", rig.source.beam_power_w, source, "source");
  }

  const json& rad = require_object(j, "radiometer", source, "the rig");
  reject_unknown_keys(rad, {"serial", "channels", "integration_s", "averaging"}, source,
                      "radiometer");
  if (!rad.contains("serial")) fail(source, "radiometer needs \"serial\"");
  read_string(rad, "serial", rig.radiometer.serial, source, "radiometer");
  read_number(rad, "integration_s", rig.radiometer.integration_s, source, "radiometer");
  read_int(rad, "averaging", rig.radiometer.averaging, source, "radiometer");
  if (rad.contains("channels")) {
    const json& chans = rad.at("channels");
    if (!chans.is_array()) fail(source, "radiometer \"channels\" must be an array");
    if (chans.size() > 64) fail(source, "radiometer has more than 64 channels");
    rig.radiometer.channels.clear();
    for (std::size_t i = 0; i < chans.size(); ++i) {
      const std::string where = "radiometer channels[" + std::to_string(i) + "]";
      const json& c = chans[i];
      if (!c.is_object()) fail(source, where + " must be an object");
      reject_unknown_keys(c, {"name", "wavelength_nm"}, source, where);
      Channel ch;
      if (!c.contains("name")) fail(source, where + " needs \"name\"");
      read_string(c, "name", ch.name, source, where);
      if (c.contains("wavelength_nm")) {
        double w = 0;
        read_number(c, "wavelength_nm", w, source, where);
        ch.wavelength_nm = w;
      }
      rig.radiometer.channels.push_back(ch);
    }
  }
  validate_rig(rig, source);
  return rig;
}

Rig read_rig(const std::filesystem::path& path) {
  return rig_from_json(read_json_file(path, "rig file"), path.string());
}

json to_json(const Rig& rig) {
  json axes = json::array();
  for (const auto& a : rig.axes) {
    axes.push_back({{"axis", to_string(a.axis)},
                    {"serial", a.serial},
                    {"stage_model", a.stage_model},
                    {"counts_per_degree", a.counts_per_degree},
                    {"min_deg", a.min_deg},
                    {"max_deg", a.max_deg},
                    {"home_offset_deg", a.home_offset_deg},
                    {"max_velocity_deg_s", a.max_velocity_deg_s},
                    {"acceleration_deg_s2", a.acceleration_deg_s2},
                    {"settle_s", a.settle_s},
                    {"backlash_deg", a.backlash_deg}});
  }
  const json channels = channels_json(rig.radiometer.channels);
  return {{"name", rig.name},
          {"isotropic_only", rig.isotropic_only},
          {"tau_singularity_margin_deg", rig.tau_singularity_margin_deg},
          {"axes", axes},
          {"detector",
           {{"aperture_radius_mm", rig.detector.aperture_radius_mm},
            {"distance_mm", rig.detector.distance_mm}}},
          {"source",
           {{"min_detector_separation_deg", rig.source.min_detector_separation_deg},
            {"beam_power_w", rig.source.beam_power_w}}},
          {"radiometer",
           {{"serial", rig.radiometer.serial},
            {"channels", channels},
            {"integration_s", rig.radiometer.integration_s},
            {"averaging", rig.radiometer.averaging}}}};
}

void write_rig(const std::filesystem::path& path, const Rig& rig) {
  std::ofstream out(path);
  if (!out) throw Error("rig file " + path.string() + ": cannot open for writing");
  out << to_json(rig).dump(2) << "\n";
  out.flush();
  if (!out) throw Error("rig file " + path.string() + ": write failed");
}

}  // namespace gonio::acquisition
