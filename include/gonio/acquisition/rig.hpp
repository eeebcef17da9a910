// The rig model (a JSON rig file): which stage drives which axis of the standard 4-axis
// gonioreflectometer (sample omega, tau, phi; detector arm delta; fixed source), their units,
// limits and dynamics, the detector aperture and the radiometer.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/samples.hpp"

namespace gonio::acquisition {

enum class Axis { Omega = 0, Tau = 1, Phi = 2, Delta = 3 };
inline constexpr int kAxisCount = 4;
std::string to_string(Axis a);

struct AxisConfig {
  Axis axis = Axis::Omega;
  std::string serial;                  // USB serial of the APT controller driving it
  std::string stage_model = "K10CR1";  // informs counts per degree and the simulated stage
  double counts_per_degree = 409600.0 / 3.0;
  double min_deg = -180, max_deg = 180;  // travel limits in rig angles
  double home_offset_deg = 0;            // rig angle = stage angle - home offset
  double max_velocity_deg_s = 10;
  double acceleration_deg_s2 = 10;
  double settle_s = 0.1;
  double backlash_deg = 0;  // simulated stages only
};

struct DetectorConfig {
  double aperture_radius_mm = 2.5;
  double distance_mm = 250;
  // Exact solid angle of a circular aperture: 2 pi (1 - R / sqrt(R^2 + r^2)).
  double solid_angle_sr() const;
};

struct SourceConfig {
  // The detector arm cannot come closer than this to the source (retro-reflection is blocked).
  double min_detector_separation_deg = 5;
  double beam_power_w = 1e-3;  // simulated source
};

struct RadiometerConfig {
  std::string serial;
  std::vector<Channel> channels;  // one per meter channel
  double integration_s = 0.05;    // per reading, for time estimates
  int averaging = 1;
};

struct Rig {
  std::string name = "simulated";
  std::vector<AxisConfig> axes;  // one per Axis, in Axis order
  DetectorConfig detector;
  SourceConfig source;
  RadiometerConfig radiometer;
  bool isotropic_only = false;  // phi axis absent or fixed
  // Orientations with |tau| closer than this to 90 degrees are treated as singular (unreachable).
  double tau_singularity_margin_deg = 1.0;

  const AxisConfig& axis(Axis a) const { return axes.at(static_cast<int>(a)); }
};

// The simulated rig a "sim" device uses by default (also in rigs/sim-rig.json).
Rig default_sim_rig();
// Reads and validates a rig file; every error names the file and the offending field.
Rig read_rig(const std::filesystem::path& path);
// `source` names the document in error messages (a path, or "<default rig>").
Rig rig_from_json(const nlohmann::json& j, const std::string& source);
nlohmann::json to_json(const Rig& rig);
// Pretty-printed JSON; throws Error naming the path on failure.
void write_rig(const std::filesystem::path& path, const Rig& rig);
// Throws Error (prefixed with `source`) when a value is out of range or inconsistent.
void validate_rig(const Rig& rig, const std::string& source);
// "omega", "tau", "phi", "delta"; throws Error otherwise.
Axis parse_axis(std::string_view name);

}  // namespace gonio::acquisition
