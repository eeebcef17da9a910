// The simulation in motion (sweeps): a simulated stage's positions follow from the time since
// its move started (the same move gives the same positions whenever it starts), a status taken
// during a move reaches the host late while one at rest does not, and the simulated meter
// integrates the optical bench along the path the geometry travels during a reading.
#include <gtest/gtest.h>

#include <cmath>

#include "gonio/core/phong.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/pm100_physics.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"

namespace gonio {
namespace {

using namespace gonio::drivers;
using namespace gonio::sim;
using namespace std::chrono_literals;

struct Stage {
  explicit Stage(Clock::Duration start, std::chrono::microseconds latency = 0us)
      : clock(std::make_shared<VirtualClock>(start)), bus(clock) {
    SimAptConfig config;
    config.status_latency = latency;
    sim = std::make_shared<SimAptController>(config, clock);
    bus.add(sim);
    AptStageConfig sc;
    sc.serial = config.serial;
    stage = std::make_unique<AptStage>(bus, sc, clock);
    stage->home(60s);
  }
  std::shared_ptr<VirtualClock> clock;
  SimulatedBus bus;
  std::shared_ptr<SimAptController> sim;
  std::unique_ptr<AptStage> stage;
};

TEST(SimMotion, PositionsFollowTheTimeSinceTheMoveStarted) {
  // Two stages whose clocks differ by an awkward amount: the same move, the same positions.
  Stage a(0ns), b(std::chrono::nanoseconds(987'654'321'123));
  for (Stage* s : {&a, &b}) s->stage->start_move_absolute(40);
  std::vector<double> pa, pb;
  for (int k = 0; k < 40; ++k) {
    a.clock->advance(37ms);
    b.clock->advance(37ms);
    pa.push_back(a.sim->output_deg());
    pb.push_back(b.sim->output_deg());
    EXPECT_EQ(a.sim->moving(), pa.back() < 40 - 1e-3) << k;
  }
  EXPECT_EQ(pa, pb);
  EXPECT_GT(pa[10], pa[5]);
}

TEST(SimMotion, AStatusTakenDuringAMoveArrivesLate) {
  Stage s(0ns, 2000us);
  // At rest: at once.
  auto before = s.clock->now();
  (void)s.stage->status();
  EXPECT_LT(s.clock->now() - before, 1ms);
  s.stage->start_move_absolute(30);
  s.clock->advance(1500ms);  // cruising at 10 deg/s
  before = s.clock->now();
  const double truth = s.sim->motor_deg();
  const StageStatus st = s.stage->status();
  // It reports the position of the moment it was asked for, and comes 2 ms later.
  EXPECT_GE(s.clock->now() - before, 2ms);
  EXPECT_LT(s.clock->now() - before, 5ms);
  EXPECT_NEAR(st.position_deg, truth, 2.0 / s.sim->counts_per_degree());
  EXPECT_GT(s.sim->motor_deg() - truth, 0.015);  // the stage went on meanwhile
  EXPECT_NEAR(s.stage->wait_move(60s).position_deg, 30, 1e-3);
}

BrdfPtr phong_sample() {
  PhongModel m(PhongVariant::Normalized, 1, true);
  m.kd = {0.1};
  m.ks = {0.6};
  m.ka = {0.0};
  m.ns = {300};
  return std::make_shared<PhongBrdf>(m, std::vector<Channel>{{"Y", 550.0}});
}

TEST(SimMotion, TheMeterIntegratesAlongThePath) {
  auto clock = std::make_shared<VirtualClock>();
  // The detector sweeps through the specular lobe at 10 deg/s.
  const double theta_i = deg_to_rad(30);
  auto at = [&](double seconds) {
    return DirectionPair{theta_i, 0, deg_to_rad(26 + 10 * seconds), kPi};
  };
  const auto seconds = [&] { return std::chrono::duration<double>(clock->now()).count(); };
  OpticalBenchConfig optics;
  const BrdfPtr sample = phong_sample();
  auto bench = std::make_shared<OpticalBench>(optics, sample, [&] { return at(seconds()); });
  bool moving = true;
  bench->set_motion([&] { return moving; });
  Pm100SimConfig config;
  config.sample_time = 50ms;
  Pm100Physics meter(config, bench, clock);
  meter.set_auto_range(0, true);
  // The mean power over the 50 ms window, by a fine sum.
  OpticalBench fixed(optics, sample, [] { return DirectionPair{}; });
  auto mean_power = [&](double from) {
    double sum = 0;
    const int n = 20000;
    for (int k = 0; k < n; ++k) {
      const DirectionPair g = at(from + 0.05 * (k + 0.5) / n);
      fixed.set_geometry([g] { return g; });
      sum += fixed.detector_power(0);
    }
    return sum / n;
  };
  for (int k = 0; k < 5; ++k) {
    const double start = seconds();
    const double want = mean_power(start);
    const double got = meter.measure(0);
    EXPECT_NEAR(got, want, 1e-6 * want) << k;
    // Not the power at the end of the window (where a reading at rest is taken).
    fixed.set_geometry([g = at(start + 0.05)] { return g; });
    EXPECT_GT(std::abs(fixed.detector_power(0) - want), 1e-3 * want) << k;
    clock->advance(150ms);
  }
  // At rest a reading is the power at the end of its window, as before.
  moving = false;
  const double end = seconds() + 0.05;
  fixed.set_geometry([g = at(end)] { return g; });
  EXPECT_DOUBLE_EQ(meter.measure(0), fixed.detector_power(0));
}

}  // namespace
}  // namespace gonio
