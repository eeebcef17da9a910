// Sweep sessions on the simulated rig, for sweeps of the detector arm and of the tilt: the
// readings placed along the sweeps with their smear, the rig time against the estimate, sigmas
// that account for the smear and the timing (z-scores against the truth on a broad and a sharp
// lobe), a stop and a resume, and a session killed with SIGKILL at random points and resumed
// packing the same bytes as an uninterrupted one.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <set>

#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/acquisition/sweep.hpp"
#include "session_test_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;
using test::slurp;

fs::path fresh_dir(const std::string& name) {
  return test::scratch_dir("sweep", name);
}

// Short calibration; a sweep's records are written together, synced every 1000.
SessionOptions sweep_options(const fs::path& dir) {
  SessionOptions o = test::short_session_options(dir, "sim");
  o.sync.every_records = 1000;
  return o;
}

// A small plan of the sweeps of `axis` (delta: the detector arm, 1401 readings in 7 sweeps; tau:
// the tilt, 3142 readings in 31 sweeps).
Plan small_sweep_plan(const std::string& axis) {
  const std::string step = axis == "tau" ? "15" : "30";
  return make_rig_plan("sweep:" + step + ",max_theta=60,axis=" + axis, default_sim_rig()).plan;
}

// The families the session tests run: the arm's and the tilt's.
const char* const kSweepAxes[] = {"delta", "tau"};

RigDevices sweep_devices(const Rig& rig, const std::string& material, std::uint64_t seed) {
  SimulationConfig sim;
  sim.material = load_sim_material(material);
  sim.material_name = material;
  sim.seed = seed;
  return make_simulated_rig(rig, sim);
}

TEST(SweepSession, ReadingsAlongTheSweepsWithTheirSmear) {
  const Rig rig = default_sim_rig();
  for (const std::string axis_name : kSweepAxes) {
    SCOPED_TRACE(axis_name);
    const Axis axis = parse_axis(axis_name);
    const Plan plan = small_sweep_plan(axis_name);
    const auto sweeps = acquisition::plan_sweeps(plan);
    ASSERT_FALSE(sweeps.empty());
    for (const auto& s : sweeps) EXPECT_EQ(s.axis, axis);
    const fs::path dir = fresh_dir("smear_" + axis_name);
    RigDevices dev = sweep_devices(rig, "plastic", 3);
    const SessionOptions o = sweep_options(dir);
    const SessionResult r = run_session(plan, rig, dev, o);
    ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
    EXPECT_EQ(r.summary.measured, plan.points.size());
    // The rig time of the samples is the estimate's (the set-up aside).
    const double estimate = acquisition::estimate_sweeps(rig, sweeps).total_s();
    EXPECT_NEAR(r.summary.rig_seconds - r.summary.setup_rig_seconds, estimate, 0.01 * estimate);

    const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
    ASSERT_EQ(scan.records.size(), plan.points.size());
    const auto axes = plan_axis_angles(plan, rig);
    double worst = 0;
    for (const SampleRecord& rec : scan.records) {
      // At constant speed a reading sweeps 10 deg/s x 50 ms; less on the ramps.
      EXPECT_GT(rec.smear_deg, 0.0);
      EXPECT_LE(rec.smear_deg, 0.5 + 1e-9);
      EXPECT_GT(rec.position_sigma_deg, 0.0);
      EXPECT_LT(rec.position_sigma_deg, 1e-3);
      // The position is the profile's at the middle of the window: the nominal one; the other
      // axes are where they were held.
      ASSERT_TRUE(axes[rec.index]);
      worst = std::max(worst, std::abs(rec.encoder[axis] - (*axes[rec.index])[axis]));
      for (Axis other : {Axis::Omega, Axis::Tau, Axis::Phi, Axis::Delta})
        if (other != axis) {
          EXPECT_NEAR(rec.encoder[other], (*axes[rec.index])[other], 1e-8);
        }
    }
    // The host's exchanges between readings (a status every 10) make the readings drift behind
    // their nominal times, by less than the time the plan leaves unread at the end of a sweep
    // (1% of it and 50 ms): positions are where the axis really was, every reading during the
    // move.
    EXPECT_GT(worst, 0.0);
    EXPECT_LT(worst, 0.8);
    EXPECT_EQ(pack_session(dir).size(), plan.points.size());
    fs::remove_all(dir);
  }
}

// z-scores of the packed samples against the ground truth at their geometry.
double z_std(const SampleSet& s, const Brdf& truth, double* mean_out = nullptr) {
  std::vector<double> z;
  double f[3];
  for (std::size_t k = 0; k < s.size(); ++k) {
    const DirectionPair d = s.direction(k);
    truth.eval(d.wi(), d.wo(), std::span<double>(f, truth.channels().size()));
    // The material's green channel is the one the meter's 532 nm reads.
    z.push_back((s.value(0)[k] - f[1]) / s.sigma(0)[k]);
  }
  double mean = 0, var = 0;
  for (double v : z) mean += v;
  mean /= static_cast<double>(z.size());
  for (double v : z) var += (v - mean) * (v - mean);
  if (mean_out) *mean_out = mean;
  return std::sqrt(var / static_cast<double>(z.size() - 1));
}

TEST(SweepSession, SigmaAccountsForSmearAndTimingOnBroadAndSharpLobes) {
  const Rig rig = default_sim_rig();
  for (const std::string axis : kSweepAxes)
    for (const std::string material : {"plastic", "glossy"}) {
      SCOPED_TRACE(axis);
      const Plan plan = make_rig_plan("sweep:15,max_theta=60,axis=" + axis, rig).plan;
      const fs::path dir = fresh_dir("z_" + axis + "_" + material);
      RigDevices dev = sweep_devices(rig, material, 11);
      SessionOptions o = sweep_options(dir);
      // A calibration precise enough that its common scale error stays well below the noise.
      o.calibration.dark_readings = 64;
      o.calibration.reference_readings = 256;
      const SessionResult r = run_session(plan, rig, dev, o);
      ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
      const SampleSet s = pack_session(dir);
      const BrdfPtr truth = load_sim_material(material);
      double mean = 0;
      const double sd = z_std(s, *truth, &mean);
      std::printf("%s sweeps, %s: z-scores against the truth: std %.3f, mean %.3f, %zu samples\n",
                  axis.c_str(), material.c_str(), sd, mean, s.size());
      EXPECT_GE(sd, 0.8) << material;
      EXPECT_LE(sd, 1.25) << material << " (mean " << mean << ")";
      fs::remove_all(dir);
    }
}

TEST(SweepSession, StoppedDuringASweepAndResumedPacksTheSameBytes) {
  const Rig rig = default_sim_rig();
  const Plan plan = small_sweep_plan("delta");
  const fs::path ref = fresh_dir("stop_ref");
  {
    RigDevices dev = sweep_devices(rig, "glossy", 5);
    ASSERT_EQ(run_session(plan, rig, dev, sweep_options(ref)).outcome, SessionOutcome::Complete);
  }
  const fs::path dir = fresh_dir("stopped");
  std::atomic<int> stop{0};
  std::size_t readings = 0;
  for (int level : {2, 1}) {
    RigDevices dev = sweep_devices(rig, "glossy", 5);
    auto inner = dev.before_reading;
    dev.before_reading = [&](std::uint64_t sample, std::uint64_t reading) {
      // Mid-way through a sweep.
      if (sample != kCalibrationSample && ++readings == 700) stop = level;
      if (inner) inner(sample, reading);
    };
    SessionOptions o = sweep_options(dir);
    o.resume = true;
    o.stop = &stop;
    const SessionResult r = run_session(plan, rig, dev, o);
    EXPECT_EQ(r.outcome, SessionOutcome::Interrupted) << r.message;
    // Only whole sweeps are in the journal.
    const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
    std::size_t whole = 0;
    for (const auto& s : acquisition::plan_sweeps(plan))
      if (s.first + s.points() <= scan.records.size()) whole = s.first + s.points();
    EXPECT_EQ(scan.records.size(), whole);
    stop = 0;
    readings = 0;
  }
  RigDevices dev = sweep_devices(rig, "glossy", 5);
  SessionOptions o = sweep_options(dir);
  o.resume = true;
  ASSERT_EQ(run_session(plan, rig, dev, o).outcome, SessionOutcome::Complete);
  pack_session(ref, ref / "packed.csv");
  pack_session(dir, dir / "packed.csv");
  EXPECT_EQ(slurp(dir / "packed.csv"), slurp(ref / "packed.csv"));
  fs::remove_all(ref);
  fs::remove_all(dir);
}

// Runs the sweep session in a child that SIGKILLs itself after `records` records or `readings`
// readings of this run (0: never); returns the wait status.
int run_child(const Plan& plan, const fs::path& dir, std::size_t records, std::size_t readings) {
  const pid_t pid = ::fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    int code = 4;
    try {
      const Rig rig = default_sim_rig();
      RigDevices dev = sweep_devices(rig, "glossy", 9);
      std::size_t n = 0;
      auto inner = dev.before_reading;
      dev.before_reading = [&](std::uint64_t sample, std::uint64_t reading) {
        if (readings && ++n >= readings) ::raise(SIGKILL);
        if (inner) inner(sample, reading);
      };
      SessionOptions o = test::short_session_options(dir, "sim");
      o.resume = true;
      o.sync.every_records = 50;
      o.after_record = [&](std::size_t k) {
        if (records && k >= records) ::raise(SIGKILL);
      };
      code = run_session(plan, rig, dev, o).outcome == SessionOutcome::Complete ? 0 : 3;
    } catch (...) {
      code = 5;
    }
    ::_exit(code);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return status;
}

class SweepKill : public ::testing::TestWithParam<std::string> {};

TEST_P(SweepKill, KilledAtRandomPointsAndResumedPacksTheSameBytes) {
  const Plan plan = small_sweep_plan(GetParam());
  const fs::path ref = fresh_dir("kill_ref_" + GetParam());
  ASSERT_EQ(run_child(plan, ref, 0, 0), 0);
  pack_session(ref, ref / "packed.csv");
  const std::string want = slurp(ref / "packed.csv");

  const fs::path dir = fresh_dir("killed_" + GetParam());
  std::mt19937_64 rng(20261218);
  int kills = 0, runs = 0;
  bool complete = false;
  while (!complete && runs < 100) {
    ++runs;
    std::size_t records = 0, readings = 0;
    if (kills < 12) {
      if (rng() % 2)
        records = 1 + rng() % 150;  // part-way through writing a sweep's records
      else
        readings = 1 + rng() % 400;  // part-way through a sweep, or in the calibration
    }
    const int status = run_child(plan, dir, records, readings);
    ASSERT_NE(status, -1);
    if (WIFSIGNALED(status)) {
      ASSERT_EQ(WTERMSIG(status), SIGKILL);
      ++kills;
      continue;
    }
    ASSERT_TRUE(WIFEXITED(status));
    ASSERT_EQ(WEXITSTATUS(status), 0) << "run " << runs;
    complete = true;
  }
  ASSERT_TRUE(complete);
  EXPECT_GE(kills, 10);
  pack_session(dir, dir / "packed.csv");
  EXPECT_EQ(slurp(dir / "packed.csv"), want) << "after " << kills << " kills";
  // No sample was recorded twice.
  const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
  std::set<std::uint64_t> seen;
  for (const auto& r : scan.records) EXPECT_TRUE(seen.insert(r.index).second) << r.index;
  fs::remove_all(ref);
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(SweepSession, SweepKill, ::testing::Values("delta", "tau"));

}  // namespace
}  // namespace gonio
