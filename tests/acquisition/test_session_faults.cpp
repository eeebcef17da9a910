// Every injected fault kind on the simulated rig, through the full protocol stack: the session
// either completes or stops with a clear error naming the device or axis, the journal stays
// consistent and resumable, and every fault is in the event log. Also: a torn or corrupted
// journal resumes correctly, and resume re-applies the stored calibration.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/csv.hpp"
#include "gonio/core/plan.hpp"
#include "session_test_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

fs::path fresh_dir(const std::string& name) {
  return test::scratch_dir("faults", name);
}
using test::slurp;
using test::spill;

Plan plan() {
  return make_plan("random:40", 11);
}

struct Rigging {
  SimFaults faults;
  double noise = 1.0;
  std::function<void(SessionOptions&)> tweak;
  std::function<void(std::uint64_t, std::uint64_t)> on_reading;
};

SessionResult run(const fs::path& dir, bool resume, const Rigging& setup = {}) {
  const Rig rig = default_sim_rig();
  RigDevices dev = test::sim_devices(rig, 7, setup.faults, setup.noise);
  if (setup.on_reading) {
    auto inner = dev.before_reading;
    dev.before_reading = [inner, f = setup.on_reading](std::uint64_t s, std::uint64_t r) {
      f(s, r);
      if (inner) inner(s, r);
    };
  }
  SessionOptions o = test::short_session_options(dir, "sim:seed=7");
  o.resume = resume;
  if (setup.tweak) setup.tweak(o);
  return run_session(plan(), rig, dev, o);
}

std::vector<json> events(const fs::path& dir) {
  std::ifstream in(SessionPaths{dir}.events());
  std::vector<json> out;
  for (std::string line; std::getline(in, line);) {
    EXPECT_TRUE(json::accept(line)) << line;
    if (json::accept(line)) out.push_back(json::parse(line));
  }
  return out;
}

std::size_t count(const std::vector<json>& ev, const std::string& event,
                  const std::string& kind = "") {
  std::size_t n = 0;
  for (const auto& e : ev)
    if (e.value("event", "") == event && (kind.empty() || e.value("kind", "") == kind)) ++n;
  return n;
}

// The journal holds intact, distinct samples, the packed set matches them, and every fault the
// summary counts is an entry of the event log.
void expect_consistent(const fs::path& dir, const SessionResult& r) {
  const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
  EXPECT_TRUE(scan.problems.empty());
  std::set<std::uint64_t> seen;
  for (const auto& rec : scan.records) EXPECT_TRUE(seen.insert(rec.index).second) << rec.index;
  EXPECT_EQ(scan.records.size(), r.summary.measured);
  const auto ev = events(dir);
  EXPECT_EQ(count(ev, "fault") + count(ev, "journal"), r.summary.faults);
  if (fs::exists(SessionPaths{dir}.calibration())) {
    EXPECT_EQ(pack_session(dir).size(), r.summary.measured);
  }
}

// The packed CSV of an uninterrupted run without faults.
std::string reference_csv() {
  const fs::path dir = fresh_dir("reference");
  const SessionResult r = run(dir, false);
  EXPECT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  const std::string csv = format_csv(pack_session(dir));
  fs::remove_all(dir);
  return csv;
}

TEST(SessionFaults, TimeoutsAreRetriedWithDoublingBackoff) {
  const fs::path dir = fresh_dir("timeout");
  Rigging s;
  s.faults.timeout_every = 7;
  const SessionResult r = run(dir, false, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_GT(r.summary.retries, 0u);
  const auto ev = events(dir);
  EXPECT_GT(count(ev, "fault", "timeout"), 0u);
  bool meter = false, stage = false, first = false;
  for (const auto& e : ev) {
    if (e.value("kind", "") != "timeout") continue;
    const std::string device = e.value("device", "");
    meter = meter || device.find("radiometer") != std::string::npos;
    stage = stage || device.find("axis") != std::string::npos;
    first = first || e.value("message", "").find("retry 1 after 20 ms") != std::string::npos;
  }
  EXPECT_TRUE(meter);
  EXPECT_TRUE(stage);
  EXPECT_TRUE(first);
  expect_consistent(dir, r);
  fs::remove_all(dir);
}

TEST(SessionFaults, TimeoutsBeyondTheRetryLimitStopNamingTheDevice) {
  const fs::path dir = fresh_dir("timeout_stop");
  Rigging s;
  s.faults.timeout_every = 5;
  s.tweak = [](SessionOptions& o) { o.max_retries = 0; };
  const SessionResult r = run(dir, false, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Stopped);
  EXPECT_NE(r.message.find("timed out"), std::string::npos) << r.message;
  EXPECT_TRUE(r.message.find("radiometer P5000001") != std::string::npos ||
              r.message.find("(stage 5500000") != std::string::npos)
      << r.message;
  EXPECT_NE(r.message.find("samples are in the journal"), std::string::npos) << r.message;
  EXPECT_EQ(count(events(dir), "stopped"), 1u);
  expect_consistent(dir, r);
  fs::remove_all(dir);
}

TEST(SessionFaults, CorruptedAndTruncatedFramesAreRetried) {
  for (const bool truncate : {false, true}) {
    const fs::path dir = fresh_dir(truncate ? "truncate" : "corrupt");
    Rigging s;
    (truncate ? s.faults.truncate_every : s.faults.corrupt_every) = 11;
    const SessionResult r = run(dir, false, s);
    ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
    const auto ev = events(dir);
    EXPECT_GT(count(ev, "fault", "protocol"), 0u) << (truncate ? "truncate" : "corrupt");
    EXPECT_GT(r.summary.retries, 0u);
    expect_consistent(dir, r);
    fs::remove_all(dir);
  }
}

TEST(SessionFaults, DisconnectReopensBySerialAndCarriesOn) {
  const fs::path dir = fresh_dir("disconnect");
  Rigging s;
  s.faults.disconnect_after = 120;
  const SessionResult r = run(dir, false, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_GE(r.summary.reopens, 2u);  // the meter and the omega stage
  const auto ev = events(dir);
  EXPECT_GE(count(ev, "reopen"), 2u);
  EXPECT_GT(count(ev, "fault", "disconnect"), 0u);
  expect_consistent(dir, r);
  fs::remove_all(dir);
}

TEST(SessionFaults, SaturationRangesUpAndTheValuesStayCalibrated) {
  const fs::path dir = fresh_dir("autorange");
  Rigging s;
  s.noise = 0;
  s.tweak = [](SessionOptions& o) { o.initial_range_w = 1e-9; };  // far below the signal
  const SessionResult r = run(dir, false, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_GT(r.summary.range_changes, 0u);
  EXPECT_GT(count(events(dir), "fault", "saturation"), 0u);
  expect_consistent(dir, r);
  // The readings taken after ranging up are calibrated with their own range's dark.
  const SampleSet got = pack_session(dir);
  const BrdfPtr truth = load_sim_material("plastic");
  std::vector<double> fr(3);
  for (std::size_t i = 0; i < got.size(); ++i) {
    const DirectionPair d = got.direction(i);
    truth->eval(d.wi(), d.wo(), fr);
    EXPECT_NEAR(got.value(0)[i], fr[1], 1e-5 * fr[1] + 1e-9) << i;  // G: the meter's 532 nm
  }
  fs::remove_all(dir);
}

TEST(SessionFaults, SaturationOnTheLargestRangeStopsCleanly) {
  const fs::path dir = fresh_dir("saturate");
  Rigging s;
  s.faults.saturate = true;
  const SessionResult r = run(dir, false, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Stopped);
  EXPECT_NE(r.message.find("P5000001"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("saturat"), std::string::npos) << r.message;
  EXPECT_EQ(r.summary.measured, 0u);
  EXPECT_EQ(count(events(dir), "stopped"), 1u);
  expect_consistent(dir, r);
  fs::remove_all(dir);
}

// A limit switch or a stall: all axes stop, the session ends naming the axis, and a resume on the
// mended rig finishes with exactly the samples of an uninterrupted run.
TEST(SessionFaults, LimitAndStallStopNamingTheAxisAndResumeCleanly) {
  const std::string want = reference_csv();
  for (const bool stall : {false, true}) {
    const fs::path dir = fresh_dir(stall ? "stall" : "limit");
    Rigging s;
    if (stall) {
      s.faults.stall_axis = "omega";
      s.faults.stall_from_sample = 6;
    } else {
      s.faults.limit_axis = "tau";
      s.faults.limit_deg = 12;
    }
    const SessionResult r = run(dir, false, s);
    ASSERT_EQ(r.outcome, SessionOutcome::Stopped) << (stall ? "stall" : "limit");
    const std::string axis = stall ? "axis omega (stage 55000001)" : "axis tau (stage 55000002)";
    EXPECT_NE(r.message.find(axis), std::string::npos) << r.message;
    EXPECT_NE(r.message.find(stall ? "stall" : "limit"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("all axes stopped"), std::string::npos) << r.message;
    EXPECT_GT(r.summary.measured, 0u);
    EXPECT_LT(r.summary.measured, r.summary.planned - r.summary.unreachable);
    EXPECT_EQ(count(events(dir), "fault", stall ? "stall" : "limit"), 1u);
    expect_consistent(dir, r);

    const SessionResult again = run(dir, true);
    ASSERT_EQ(again.outcome, SessionOutcome::Complete) << again.message;
    EXPECT_EQ(again.summary.measured_this_run, again.summary.measured - r.summary.measured);
    EXPECT_EQ(format_csv(pack_session(dir)), want);
    fs::remove_all(dir);
  }
}

TEST(SessionFaults, TornAndCorruptedJournalRecordsAreMeasuredAgainOnResume) {
  const std::string want = reference_csv();
  const fs::path dir = fresh_dir("journal");
  std::atomic<int> stop{0};
  Rigging s;
  s.tweak = [&](SessionOptions& o) {
    o.stop = &stop;
    o.after_record = [&](std::size_t n) {
      if (n == 12) stop = 1;
    };
  };
  ASSERT_EQ(run(dir, false, s).outcome, SessionOutcome::Interrupted);
  const fs::path journal = SessionPaths{dir}.journal();
  std::string bytes = slurp(journal);
  const std::size_t record = (bytes.size() - kJournalHeaderSize) / 12;
  bytes[kJournalHeaderSize + 3 * record + kRecordHeaderSize + 30] ^= 0x01;  // record 3's data
  bytes.resize(bytes.size() - 5);                                           // torn last record
  spill(journal, bytes);
  const JournalScan damaged = scan_journal(journal, 1);
  ASSERT_EQ(damaged.records.size(), 10u);
  ASSERT_EQ(damaged.torn, 1);
  ASSERT_EQ(damaged.corrupted, 1);

  const SessionResult r = run(dir, true);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_EQ(r.summary.measured_this_run, r.summary.measured - 10);
  const auto ev = events(dir);
  EXPECT_EQ(count(ev, "journal"), 2u);
  EXPECT_EQ(format_csv(pack_session(dir)), want);
  // The torn bytes were cut away; the corrupted record stays, skipped, before the new ones.
  const JournalScan after = scan_journal(journal, 1);
  EXPECT_EQ(after.torn, 0);
  EXPECT_EQ(after.corrupted, 1);
  std::set<std::uint64_t> seen;
  for (const auto& rec : after.records) EXPECT_TRUE(seen.insert(rec.index).second) << rec.index;
  fs::remove_all(dir);
}

TEST(SessionFaults, ResumeReappliesTheStoredCalibration) {
  const fs::path dir = fresh_dir("calibration");
  std::atomic<int> stop{0};
  Rigging s;
  std::size_t calibration_readings = 0;
  s.on_reading = [&](std::uint64_t sample, std::uint64_t) {
    if (sample == kCalibrationSample) ++calibration_readings;
  };
  s.tweak = [&](SessionOptions& o) {
    o.stop = &stop;
    o.after_record = [&](std::size_t n) {
      if (n == 5) stop = 1;
    };
  };
  ASSERT_EQ(run(dir, false, s).outcome, SessionOutcome::Interrupted);
  EXPECT_GT(calibration_readings, 8u);
  const fs::path cal = SessionPaths{dir}.calibration();
  const std::string stored = slurp(cal);

  // Resume: no calibration reading is taken, the file is untouched, the log says so.
  calibration_readings = 0;
  s.tweak = {};
  const SessionResult r = run(dir, true, s);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  EXPECT_EQ(calibration_readings, 0u);
  EXPECT_EQ(slurp(cal), stored);
  bool reapplied = false;
  for (const auto& e : events(dir))
    reapplied = reapplied || (e.value("event", "") == "calibration" &&
                              e.value("message", "").find("re-applied") != std::string::npos);
  EXPECT_TRUE(reapplied);

  // Packing applies the stored calibration: a reference reading twice as large halves f_r.
  const SampleSet before = pack_session(dir);
  json j = json::parse(stored);
  j["channels"][0]["reference_w"] = 2.0 * j["channels"][0]["reference_w"].get<double>();
  spill(cal, j.dump(1));
  const SampleSet after = pack_session(dir);
  ASSERT_EQ(after.size(), before.size());
  for (std::size_t i = 0; i < after.size(); ++i)
    EXPECT_NEAR(after.value(0)[i], 0.5 * before.value(0)[i], 1e-12 + 1e-9 * before.value(0)[i]);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
