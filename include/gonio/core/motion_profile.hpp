// The rest-to-rest velocity profile of a stage move: accelerate at `acceleration` up to
// `velocity`, cruise, brake; triangular when the distance is too short to reach the velocity.
// The simulated controller moves by it and a sweep places its readings on it.
#pragma once

#include <cmath>

namespace gonio {

// Seconds a move over `distance` (>= 0) takes.
inline double profile_duration(double distance, double velocity, double acceleration) {
  const double v = velocity, a = acceleration;
  const double d_acc = v * v / (2 * a);
  if (2 * d_acc >= distance) return 2 * std::sqrt(distance / a);
  return 2 * (v / a) + (distance - 2 * d_acc) / v;
}

// Distance covered `t` seconds after the start: 0 before it, `distance` after the end.
inline double profile_distance(double distance, double velocity, double acceleration, double t) {
  const double v = velocity, a = acceleration;
  const double total = profile_duration(distance, v, a);
  if (t <= 0) return 0;
  if (t >= total) return distance;
  const double t_acc = 2 * (v * v / (2 * a)) >= distance ? total / 2 : v / a;
  if (t < t_acc) return 0.5 * a * t * t;
  if (t <= total - t_acc) return 0.5 * a * t_acc * t_acc + a * t_acc * (t - t_acc);
  return distance - 0.5 * a * (total - t) * (total - t);
}

}  // namespace gonio
