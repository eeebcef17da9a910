// Time a rig needs: per-axis trapezoidal motion profiles, concurrent axes, settling and the
// radiometer's integration (docs/kinematics.md, "Time model").
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/acquisition/rig.hpp"

namespace gonio::acquisition {

// Seconds one axis needs to travel `distance_deg` from rest to rest: accelerate at the axis's
// acceleration up to its maximum velocity, cruise, decelerate (a triangle when too short to reach
// full speed).
double axis_move_time(const AxisConfig& axis, double distance_deg);

// The axes move concurrently, each with its own profile, and each settles after it stops.
struct MoveTime {
  double motion_s = 0;  // until the last axis stops
  double settle_s = 0;  // further wait until the last axis has settled
  double total() const { return motion_s + settle_s; }
};
MoveTime move_time(const Rig& rig, const AxisAngles& from, const AxisAngles& to);

// Seconds the radiometer needs per sample: integration x averaging for each channel in turn.
double reading_time(const Rig& rig);

struct TimeEstimate {
  std::size_t samples = 0;
  double motion_s = 0;
  double settle_s = 0;
  double integration_s = 0;
  double total_s() const { return motion_s + settle_s + integration_s; }
};

// The rig's position before the first move: every axis at 0 (the homed position).
AxisAngles home_position();

// Time to visit `sequence` in order from `start` and take one reading at each position.
TimeEstimate estimate_time(const Rig& rig, const std::vector<AxisAngles>& sequence,
                           const AxisAngles& start = home_position());

// Rig time a session spends once, before its first sample: the calibration readings (on each
// channel, `dark_readings` darks on each of `ranges` ranges, `reference_readings` of the
// reference and two to find the reference's range), at the reading time of one channel each.
// Homing costs nothing in this model: the rig starts at its home position.
double setup_time(const Rig& rig, std::size_t ranges, int dark_readings, int reference_readings);

nlohmann::json to_json(const TimeEstimate& e);
// "2 h 05 min 13 s", "41.3 s".
std::string format_duration(double seconds);
// One line per component, as the command line prints an estimate.
std::string format_estimate(const TimeEstimate& e, const Rig& rig);

}  // namespace gonio::acquisition
