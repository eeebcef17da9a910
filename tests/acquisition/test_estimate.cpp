// Rig time model: trapezoidal profiles against a numerically integrated motion, concurrent axes,
// settling and integration sums by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "gonio/acquisition/estimate.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

// Time to cover `distance` by stepping a bang-coast-bang controller: accelerate while the
// remaining distance exceeds the braking distance and the speed is below the maximum.
double simulated_move_time(double distance, double v_max, double acc) {
  const double dt = 1e-5;
  double x = 0, v = 0, t = 0;
  while (x < distance) {
    const double braking = v * v / (2 * acc);
    double a = 0;
    if (distance - x <= braking)
      a = -acc;
    else if (v < v_max)
      a = acc;
    v = std::clamp(v + a * dt, 0.0, v_max);
    if (v == 0 && a < 0) break;
    x += v * dt;
    t += dt;
  }
  return t;
}

TEST(Estimate, TrapezoidalProfileByHand) {
  AxisConfig a;
  a.max_velocity_deg_s = 10;
  a.acceleration_deg_s2 = 10;
  EXPECT_DOUBLE_EQ(axis_move_time(a, 0), 0);
  EXPECT_NEAR(axis_move_time(a, 5), 2 * std::sqrt(0.5), 1e-12);  // triangle
  EXPECT_NEAR(axis_move_time(a, 10), 2.0, 1e-12);                // just reaches full speed
  EXPECT_NEAR(axis_move_time(a, 30), 4.0, 1e-12);                // 1 s up, 2 s cruise, 1 s down
  EXPECT_NEAR(axis_move_time(a, -30), 4.0, 1e-12);
}

TEST(Estimate, ProfileAgreesWithIntegratedMotion) {
  AxisConfig a;
  for (double v : {5.0, 20.0})
    for (double acc : {4.0, 40.0})
      for (double d : {0.5, 3.0, 17.0, 120.0}) {
        a.max_velocity_deg_s = v;
        a.acceleration_deg_s2 = acc;
        EXPECT_NEAR(axis_move_time(a, d), simulated_move_time(d, v, acc), 2e-2)
            << "v " << v << " a " << acc << " d " << d;
      }
}

TEST(Estimate, AxesMoveConcurrentlyAndSettle) {
  Rig rig = default_sim_rig();
  rig.axes[0].settle_s = 0.5;  // omega
  rig.axes[3].settle_s = 0.1;  // delta
  AxisAngles from, to;
  to.omega = 5;   // 1.414 s
  to.delta = 30;  // 4 s
  MoveTime m = move_time(rig, from, to);
  EXPECT_NEAR(m.motion_s, 4.0, 1e-12);
  // Omega settles at 1.914 s, delta at 4.1 s: 0.1 s after the last stop.
  EXPECT_NEAR(m.settle_s, 0.1, 1e-12);
  to.delta = 1;  // 0.632 s; omega now finishes last and settles at 1.914 s
  m = move_time(rig, from, to);
  EXPECT_NEAR(m.motion_s, 2 * std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(m.settle_s, 0.5, 1e-12);
  // No move, no settling.
  m = move_time(rig, to, to);
  EXPECT_EQ(m.total(), 0.0);
}

TEST(Estimate, SequenceSums) {
  Rig rig = default_sim_rig();
  rig.radiometer.integration_s = 0.2;
  rig.radiometer.averaging = 3;
  AxisAngles p1, p2;
  p1.delta = 30;  // 4 s from home + 0.1 settle
  p2 = p1;
  p2.tau = 10;  // 2 s + 0.1 settle
  const TimeEstimate e = estimate_time(rig, {p1, p2, p2});
  EXPECT_EQ(e.samples, 3u);
  EXPECT_NEAR(e.motion_s, 6.0, 1e-12);
  EXPECT_NEAR(e.settle_s, 0.2, 1e-12);
  EXPECT_NEAR(e.integration_s, 3 * 0.6, 1e-12);
  EXPECT_NEAR(e.total_s(), 8.0, 1e-12);
  EXPECT_EQ(to_json(e).at("samples"), 3);
}

TEST(Estimate, Durations) {
  EXPECT_EQ(format_duration(41.26), "41.3 s");
  EXPECT_EQ(format_duration(61), "1 min 01 s");
  EXPECT_EQ(format_duration(2 * 3600 + 5 * 60 + 13), "2 h 05 min 13 s");
}

}  // namespace
}  // namespace gonio
