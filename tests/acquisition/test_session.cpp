// Acquisition sessions on the simulated rig through the full protocol stack:
// the folder, the event log, packing, stop requests, resume without
// re-measuring, and refused misuse.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "../test_files.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

using gonio::test::slurp;

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  return test::scratch_dir("session", name);
}

SimulationConfig sim_config(const std::string& material = "plastic", std::uint64_t seed = 7) {
  SimulationConfig c;
  c.material = load_sim_material(material);
  c.material_name = material;
  c.seed = seed;
  return c;
}

SessionOptions options(const fs::path& dir) {
  SessionOptions o;
  o.dir = dir;
  o.device_uri = "sim:seed=7";
  o.calibration.dark_readings = 4;
  o.calibration.reference_readings = 4;
  return o;
}

SessionResult run(const Plan& plan, const fs::path& dir, bool resume,
                  std::function<void(SessionOptions&)> tweak = {}) {
  const Rig rig = default_sim_rig();
  RigDevices dev = make_simulated_rig(rig, sim_config());
  SessionOptions o = options(dir);
  o.resume = resume;
  if (tweak) tweak(o);
  return run_session(plan, rig, dev, o);
}

Plan small_plan() {
  return make_plan("random:40", 11);
}

std::size_t count_events(const fs::path& dir, const std::string& event) {
  std::ifstream in(SessionPaths{dir}.events());
  std::size_t n = 0;
  for (std::string line; std::getline(in, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j.value("event", "") == event) ++n;
  }
  return n;
}

TEST(Session, CompletesAndPacksEveryReachablePoint) {
  const fs::path dir = fresh_dir("complete");
  const Plan plan = small_plan();
  const SessionResult r = run(plan, dir, false);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  const SessionPaths p{dir};
  for (const auto& f : {p.session(), p.plan(), p.rig(), p.calibration(), p.journal(), p.events()})
    EXPECT_TRUE(fs::exists(f)) << f;
  EXPECT_EQ(r.summary.planned, plan.points.size());
  EXPECT_EQ(r.summary.measured + r.summary.unreachable, plan.points.size());
  EXPECT_EQ(r.summary.measured_this_run, r.summary.measured);
  EXPECT_GT(r.summary.rig_seconds,
            1.0);  // homing, moves and readings on the virtual clock
  EXPECT_EQ(count_events(dir, "start"), 1u);
  EXPECT_EQ(count_events(dir, "complete"), 1u);

  PackReport rep;
  const SampleSet s = pack_session(dir, &rep);
  EXPECT_EQ(s.size(), r.summary.measured);
  ASSERT_TRUE(s.has_sigma());
  // The packed directions are those of the plan up to encoder quantisation, in
  // plan order.
  const JournalScan scan = scan_journal(p.journal(), 1);
  ASSERT_EQ(scan.records.size(), s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const DirectionPair want = plan.points[scan.records[i].index];
    const DirectionPair got = s.direction(i);
    EXPECT_NEAR(got.theta_i, want.theta_i, 1e-5);
    EXPECT_NEAR(got.theta_o, want.theta_o, 1e-5);
    const Vec3 dwo = got.wo() - want.wo();
    EXPECT_LT(dwo.norm(), 1e-5);
    EXPECT_GT(s.sigma(0)[i], 0.0);
  }
  fs::remove_all(dir);
}

TEST(Session, ResumeOfACompleteSessionMeasuresNothing) {
  const fs::path dir = fresh_dir("again");
  const Plan plan = small_plan();
  ASSERT_EQ(run(plan, dir, false).outcome, SessionOutcome::Complete);
  const std::string journal = slurp(SessionPaths{dir}.journal());
  // Starting again in the same folder without resume is refused.
  EXPECT_THROW(run(plan, dir, false), SessionExists);
  // A different plan is refused on resume.
  EXPECT_THROW(run(make_plan("random:41", 11), dir, true), PlanMismatch);
  const SessionResult r = run(plan, dir, true);
  EXPECT_EQ(r.outcome, SessionOutcome::Complete);
  EXPECT_EQ(r.summary.measured_this_run, 0u);
  EXPECT_EQ(slurp(SessionPaths{dir}.journal()), journal);
  // Resuming without a plan uses the stored one.
  EXPECT_EQ(run(Plan{}, dir, true).outcome, SessionOutcome::Complete);
  fs::remove_all(dir);
}

// The message of the Error reading the session in `dir` throws ("" when it throws none).
std::string read_error(const fs::path& dir) {
  try {
    read_session(dir);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Every file the session wrote reads back; a key the reader does not know, in session.json or in
// calibration.json, is refused with its name and the file, and a resume refuses it too.
TEST(Session, UnknownKeysInTheFolderAreRefusedByName) {
  const fs::path dir = fresh_dir("keys");
  const Plan plan = small_plan();
  ASSERT_EQ(run(plan, dir, false).outcome, SessionOutcome::Complete);
  const SessionPaths paths{dir};
  EXPECT_EQ(read_error(dir), "");
  const std::string session = slurp(paths.session());
  const std::string calibration = slurp(paths.calibration());

  nlohmann::json meta = nlohmann::json::parse(session);
  meta["plan_pointz"] = 3;
  test::spill(paths.session(), meta.dump(1) + "\n");
  std::string e = read_error(dir);
  EXPECT_NE(e.find(paths.session().string() + ": unknown key \"plan_pointz\""), std::string::npos)
      << e;
  EXPECT_THROW(run(plan, dir, true), Error);
  meta = nlohmann::json::parse(session);
  meta["channels"][0]["wavelength"] = 550;
  test::spill(paths.session(), meta.dump(1) + "\n");
  e = read_error(dir);
  EXPECT_NE(e.find(paths.session().string() + ": unknown key \"wavelength\" in a channel"),
            std::string::npos)
      << e;
  test::spill(paths.session(), session);

  nlohmann::json cal = nlohmann::json::parse(calibration);
  cal["dark_drift"] = 0.1;
  test::spill(paths.calibration(), cal.dump(1) + "\n");
  e = read_error(dir);
  EXPECT_NE(e.find(paths.calibration().string() + ": unknown key \"dark_drift\""),
            std::string::npos)
      << e;
  cal = nlohmann::json::parse(calibration);
  cal["channels"][0]["darks"][1]["sigma_w"] = 0;
  test::spill(paths.calibration(), cal.dump(1) + "\n");
  e = read_error(dir);
  EXPECT_NE(e.find(": channel 0: a dark level: unknown key \"sigma_w\""), std::string::npos) << e;
  cal = nlohmann::json::parse(calibration);
  cal["channels"][0]["shot"] = 0;
  test::spill(paths.calibration(), cal.dump(1) + "\n");
  e = read_error(dir);
  EXPECT_NE(e.find(": channel 0: unknown key \"shot\""), std::string::npos) << e;

  test::spill(paths.calibration(), calibration);
  EXPECT_EQ(read_error(dir), "");
  EXPECT_EQ(run(plan, dir, true).outcome, SessionOutcome::Complete);
  fs::remove_all(dir);
}

// The options are checked before the folder is touched; the error names the field.
TEST(Session, OptionsOutOfTheirDomainNameTheField) {
  const fs::path dir = fresh_dir("options");
  auto field_of = [&](std::function<void(SessionOptions&)> tweak) -> std::string {
    try {
      run(small_plan(), dir, false, tweak);
    } catch (const InvalidOption& e) {
      return e.field();
    }
    return "";
  };
  EXPECT_EQ(field_of([](SessionOptions& o) { o.max_retries = -1; }), "max_retries");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.max_retries = 31; }), "max_retries");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.first_backoff = std::chrono::milliseconds(-1); }),
            "first_backoff");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.max_reopens = 0; }), "max_reopens");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.move_timeout = {}; }), "move_timeout");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.home_timeout = {}; }), "home_timeout");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.initial_range_w = 0; }), "initial_range_w");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.dir.clear(); }), "dir");
  EXPECT_EQ(field_of([](SessionOptions& o) { o.calibration.dark_readings = 1; }), "dark_readings");
  EXPECT_EQ(field_of([](SessionOptions& o) {
              o.calibration.method = CalibrationMethod::Relative;
              o.calibration.reference_reflectance = 1.5;
            }),
            "reference_reflectance");
  EXPECT_FALSE(fs::exists(dir));
  // An empty plan for a new session is an argument out of its domain too.
  try {
    run(Plan{}, dir, false);
    ADD_FAILURE() << "an empty plan was taken";
  } catch (const InvalidOption& e) {
    EXPECT_EQ(std::string(e.what()), "plan has no points");
  }
  fs::remove_all(dir);
}

TEST(Session, StopRequestFinishesTheSampleAndResumeMatchesAnUninterruptedRun) {
  const Plan plan = small_plan();
  const fs::path ref = fresh_dir("ref");
  ASSERT_EQ(run(plan, ref, false).outcome, SessionOutcome::Complete);
  const SampleSet want = pack_session(ref);

  const fs::path dir = fresh_dir("stopped");
  std::atomic<int> stop{0};
  const SessionResult r = run(plan, dir, false, [&](SessionOptions& o) {
    o.stop = &stop;
    o.after_record = [&](std::size_t n) {
      if (n == 9) stop = 1;  // as the first SIGINT does
    };
  });
  EXPECT_EQ(r.outcome, SessionOutcome::Interrupted);
  EXPECT_NE(r.message.find("interrupted after 9 of "), std::string::npos) << r.message;
  EXPECT_EQ(scan_journal(SessionPaths{dir}.journal(), 1).records.size(), 9u);
  EXPECT_EQ(count_events(dir, "interrupted"), 1u);

  const SessionResult r2 = run(plan, dir, true);
  ASSERT_EQ(r2.outcome, SessionOutcome::Complete) << r2.message;
  EXPECT_EQ(r2.summary.measured_this_run, r.summary.planned - r.summary.unreachable - 9);
  EXPECT_EQ(format_csv(pack_session(dir)), format_csv(want));
  fs::remove_all(ref);
  fs::remove_all(dir);
}

TEST(Session, SecondStopRequestAbandonsTheCurrentSample) {
  const Plan plan = small_plan();
  const fs::path dir = fresh_dir("abandon");
  std::atomic<int> stop{0};
  const Rig rig = default_sim_rig();
  RigDevices dev = make_simulated_rig(rig, sim_config());
  SessionOptions o = options(dir);
  o.stop = &stop;
  o.after_record = [&](std::size_t n) {
    if (n == 4) stop = 2;
  };
  const SessionResult r = run_session(plan, rig, dev, o);
  EXPECT_EQ(r.outcome, SessionOutcome::Interrupted);
  const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
  EXPECT_EQ(scan.records.size(), 4u);
  std::set<std::uint64_t> seen;
  for (const auto& rec : scan.records) EXPECT_TRUE(seen.insert(rec.index).second);
  fs::remove_all(dir);
}

TEST(Session, PackRefusesAFolderThatIsNoSession) {
  const fs::path dir = fresh_dir("nosession");
  fs::create_directories(dir);
  try {
    pack_session(dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.string()), std::string::npos);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
