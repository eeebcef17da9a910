// A stop request (Ctrl-C) while the session calibrates: the procedure stops at the next reading
// instead of finishing its hundreds of readings, the run ends as interrupted (saying it was
// during calibration) with no calibration and no sample kept, and a resume calibrates afresh and
// measures exactly what an uninterrupted run does.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>

#include "../test_files.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/plan.hpp"
#include "session_test_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

Plan plan() {
  return make_plan("random:12", 17);
}

// Counts the meter readings of the calibration and of the samples.
struct ReadingCounts {
  std::uint64_t calibration = 0, samples = 0;
};

SessionResult run(const fs::path& dir, bool resume, std::atomic<int>* stop, ReadingCounts& counts,
                  std::uint64_t stop_at_calibration_reading) {
  const Rig rig = default_sim_rig();
  RigDevices dev = test::sim_devices(rig, 4);
  dev.before_reading = [&counts, stop, stop_at_calibration_reading](std::uint64_t sample,
                                                                    std::uint64_t) {
    if (sample != kCalibrationSample) {
      ++counts.samples;
      return;
    }
    if (++counts.calibration == stop_at_calibration_reading && stop) stop->store(1);
  };
  SessionOptions o;  // the full calibration: 8 ranges x 64 darks and 64 reference readings
  o.dir = dir;
  o.resume = resume;
  o.device_uri = "sim:seed=4";
  o.stop = stop;
  return run_session(plan(), rig, dev, o);
}

TEST(SessionCalibrationStop, AStopRequestEndsTheCalibrationAtTheNextReading) {
  const fs::path dir = test::scratch_dir("calstop", "stop");
  std::atomic<int> stop{0};
  ReadingCounts counts;
  const auto wall_start = std::chrono::steady_clock::now();
  const SessionResult r = run(dir, false, &stop, counts, 10);
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  EXPECT_EQ(r.outcome, SessionOutcome::Interrupted) << r.message;
  EXPECT_NE(r.message.find("during calibration"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("before the first sample of this run; 0 of "), std::string::npos)
      << r.message;
  EXPECT_NE(r.message.find(" samples are in the journal"), std::string::npos) << r.message;
  // The reading that raised the request was taken; no other one after it.
  EXPECT_EQ(counts.calibration, 10u);
  EXPECT_EQ(counts.samples, 0u);
  EXPECT_EQ(r.summary.measured, 0u);
  // Against an uninterrupted run: its set-up (homing and the whole calibration, about 30 s of
  // rig time) ends far later than the stopped run does.
  const fs::path whole_dir = test::scratch_dir("calstop", "stop_whole");
  ReadingCounts whole_counts;
  const SessionResult whole = run(whole_dir, false, nullptr, whole_counts, 0);
  fs::remove_all(whole_dir);
  ASSERT_EQ(whole.outcome, SessionOutcome::Complete) << whole.message;
  EXPECT_GT(whole_counts.calibration, 8u * 64u);
  EXPECT_LT(r.summary.rig_seconds, whole.summary.setup_rig_seconds - 20.0)
      << "stopped run " << r.summary.rig_seconds << " s, whole set-up "
      << whole.summary.setup_rig_seconds << " s";
  EXPECT_LT(wall_s, 60.0);
  EXPECT_FALSE(fs::exists(SessionPaths{dir}.calibration()));
  const std::string events = test::slurp(SessionPaths{dir}.events());
  EXPECT_NE(events.find("\"interrupted\""), std::string::npos) << events;
  fs::remove_all(dir);
}

TEST(SessionCalibrationStop, TheStopIsSeenInTheReferencePhaseToo) {
  const fs::path dir = test::scratch_dir("calstop", "reference");
  std::atomic<int> stop{0};
  ReadingCounts counts;
  // 8 ranges x 64 darks come first; stop among the reference readings.
  const SessionResult r = run(dir, false, &stop, counts, 8 * 64 + 5);
  EXPECT_EQ(r.outcome, SessionOutcome::Interrupted) << r.message;
  EXPECT_NE(r.message.find("during calibration"), std::string::npos) << r.message;
  EXPECT_EQ(counts.calibration, 8u * 64u + 5u);
  EXPECT_EQ(counts.samples, 0u);
  EXPECT_FALSE(fs::exists(SessionPaths{dir}.calibration()));
  fs::remove_all(dir);
}

TEST(SessionCalibrationStop, ResumeAfterAStoppedCalibrationMeasuresWhatAFullRunDoes) {
  const fs::path stopped = test::scratch_dir("calstop", "resumed");
  const fs::path whole = test::scratch_dir("calstop", "whole");
  std::atomic<int> stop{0};
  ReadingCounts counts;
  ASSERT_EQ(run(stopped, false, &stop, counts, 30).outcome, SessionOutcome::Interrupted);
  ReadingCounts resumed_counts;
  const SessionResult resumed = run(stopped, true, nullptr, resumed_counts, 0);
  ASSERT_EQ(resumed.outcome, SessionOutcome::Complete) << resumed.message;
  EXPECT_TRUE(fs::exists(SessionPaths{stopped}.calibration()));
  ReadingCounts whole_counts;
  ASSERT_EQ(run(whole, false, nullptr, whole_counts, 0).outcome, SessionOutcome::Complete);
  // The calibration was measured again from its start, reading for reading.
  EXPECT_EQ(resumed_counts.calibration, whole_counts.calibration);
  const fs::path a = stopped / "a.csv", b = whole / "b.csv";
  pack_session(stopped, a);
  pack_session(whole, b);
  EXPECT_EQ(test::slurp(a), test::slurp(b));
  EXPECT_FALSE(test::slurp(a).empty());
  fs::remove_all(stopped);
  fs::remove_all(whole);
}

}  // namespace
}  // namespace gonio
