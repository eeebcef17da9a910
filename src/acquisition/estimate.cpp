// The rig time model: trapezoidal per-axis motion, concurrent axes, settling, integration.
#include "gonio/acquisition/estimate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace gonio::acquisition {

double axis_move_time(const AxisConfig& axis, double distance_deg) {
  const double d = std::abs(distance_deg);
  if (d == 0) return 0;
  const double v = axis.max_velocity_deg_s, a = axis.acceleration_deg_s2;
  // Distance covered while accelerating to v and braking again.
  const double ramp = v * v / a;
  if (d <= ramp) return 2.0 * std::sqrt(d / a);
  return d / v + v / a;
}

MoveTime move_time(const Rig& rig, const AxisAngles& from, const AxisAngles& to) {
  double stop = 0, settled = 0;
  for (int i = 0; i < kAxisCount; ++i) {
    const Axis ax = static_cast<Axis>(i);
    const AxisConfig& cfg = rig.axes[i];
    const double d = to[ax] - from[ax];
    // A step below half an encoder count is no move: the controller's target does not change.
    if (d == 0 || (cfg.counts_per_degree > 0 && std::abs(d) < 0.5 / cfg.counts_per_degree))
      continue;
    const double t = axis_move_time(cfg, d);
    stop = std::max(stop, t);
    settled = std::max(settled, t + cfg.settle_s);
  }
  return {stop, settled - stop};
}

double reading_time(const Rig& rig) {
  const double channels =
      static_cast<double>(std::max<std::size_t>(1, rig.radiometer.channels.size()));
  return rig.radiometer.integration_s * rig.radiometer.averaging * channels;
}

double setup_time(const Rig& rig, std::size_t ranges, int dark_readings, int reference_readings) {
  const double per_channel = static_cast<double>(ranges) * std::max(0, dark_readings) +
                             std::max(0, reference_readings) + 2.0;
  // reading_time() is one reading on every channel in turn.
  return per_channel * reading_time(rig);
}

AxisAngles home_position() {
  return {};
}

TimeEstimate estimate_time(const Rig& rig, const std::vector<AxisAngles>& sequence,
                           const AxisAngles& start) {
  TimeEstimate e;
  e.samples = sequence.size();
  AxisAngles at = start;
  const double read = reading_time(rig);
  for (const AxisAngles& next : sequence) {
    const MoveTime m = move_time(rig, at, next);
    e.motion_s += m.motion_s;
    e.settle_s += m.settle_s;
    e.integration_s += read;
    at = next;
  }
  return e;
}

nlohmann::json to_json(const TimeEstimate& e) {
  return {{"samples", e.samples},
          {"motion_s", e.motion_s},
          {"settle_s", e.settle_s},
          {"integration_s", e.integration_s},
          {"total_s", e.total_s()}};
}

std::string format_duration(double seconds) {
  char buf[64];
  if (!std::isfinite(seconds)) return "unknown";
  if (seconds < 60) {
    std::snprintf(buf, sizeof buf, "%.1f s", seconds);
    return buf;
  }
  const auto total = static_cast<long long>(std::llround(seconds));
  const long long h = total / 3600, m = (total % 3600) / 60, s = total % 60;
  if (h > 0)
    std::snprintf(buf, sizeof buf, "%lld h %02lld min %02lld s", h, m, s);
  else
    std::snprintf(buf, sizeof buf, "%lld min %02lld s", m, s);
  return buf;
}

std::string format_estimate(const TimeEstimate& e, const Rig& rig) {
  std::string out;
  char line[160];
  std::snprintf(line, sizeof line, "predicted acquisition time on rig '%s' for %zu samples: %s\n",
                rig.name.c_str(), e.samples, format_duration(e.total_s()).c_str());
  out += line;
  std::snprintf(line, sizeof line, "  motion       %s\n", format_duration(e.motion_s).c_str());
  out += line;
  std::snprintf(line, sizeof line, "  settle       %s\n", format_duration(e.settle_s).c_str());
  out += line;
  std::snprintf(line, sizeof line, "  integration  %s\n", format_duration(e.integration_s).c_str());
  out += line;
  return out;
}

}  // namespace gonio::acquisition
