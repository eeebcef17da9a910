// Crash safety: a session killed with SIGKILL at random points (after a record, in the middle of
// a sample, during calibration), with the journal's unsynced tail torn or a record corrupted as a
// power cut or a bad disk would leave it, and resumed each time, packs exactly the same bytes as
// an uninterrupted run with the same seed, and never measures a sample twice.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/plan.hpp"
#include "session_test_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  return test::scratch_dir("kill", name);
}
using test::slurp;
using test::spill;

// Where the child kills itself in this run.
struct KillPoint {
  enum class Where { None, AfterRecord, InSample, InCalibration } where = Where::None;
  std::size_t count = 0;  // records of this run, or readings of this run
};

SessionOptions options(const fs::path& dir) {
  SessionOptions o = test::short_session_options(dir, "sim:seed=5");
  o.resume = true;  // a folder without session.json is started afresh
  // Group syncs as a simulated run does: a kill must still lose nothing.
  o.sync.every_records = 50;
  return o;
}

RigDevices devices(const Rig& rig) {
  return test::sim_devices(rig, 5);
}

// Runs the session in a child process that SIGKILLs itself at `kill`; returns the wait status.
int run_child(const Plan& plan, const fs::path& dir, const KillPoint& kill) {
  const pid_t pid = ::fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    int code = 4;
    try {
      const Rig rig = default_sim_rig();
      RigDevices dev = devices(rig);
      std::size_t sample_readings = 0, calibration_readings = 0;
      auto inner = dev.before_reading;
      dev.before_reading = [&](std::uint64_t sample, std::uint64_t reading) {
        const bool calibrating = sample == kCalibrationSample;
        const std::size_t n = calibrating ? ++calibration_readings : ++sample_readings;
        if (n >= kill.count && kill.where == (calibrating ? KillPoint::Where::InCalibration
                                                          : KillPoint::Where::InSample))
          ::raise(SIGKILL);
        if (inner) inner(sample, reading);
      };
      SessionOptions o = options(dir);
      o.after_record = [&](std::size_t n) {
        if (kill.where == KillPoint::Where::AfterRecord && n >= kill.count) ::raise(SIGKILL);
      };
      const SessionResult r = run_session(plan, rig, dev, o);
      code = r.outcome == SessionOutcome::Complete ? 0 : 3;
    } catch (...) {
      code = 5;
    }
    ::_exit(code);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return status;
}

TEST(SessionKill, KilledAtRandomPointsAndResumedPacksTheSameBytes) {
  const Plan plan = make_plan("random:90", 21);
  const Rig rig = default_sim_rig();

  // The uninterrupted reference.
  const fs::path ref = fresh_dir("ref");
  {
    RigDevices dev = devices(rig);
    SessionOptions o = options(ref);
    o.resume = false;
    const SessionResult r = run_session(plan, rig, dev, o);
    ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
    ASSERT_GT(r.summary.measured, 50u);
  }
  const fs::path ref_csv = ref / "packed.csv";
  pack_session(ref, ref_csv);
  const std::string want = slurp(ref_csv);
  const JournalScan ref_scan = scan_journal(SessionPaths{ref}.journal(), 1);
  const std::size_t record_size =
      (fs::file_size(SessionPaths{ref}.journal()) - kJournalHeaderSize) / ref_scan.records.size();

  const fs::path dir = fresh_dir("killed");
  std::mt19937_64 rng(20261216);
  int kills = 0, torn = 0, corrupted = 0, runs = 0;
  bool complete = false;
  const fs::path journal = SessionPaths{dir}.journal();
  while (!complete && runs < 200) {
    ++runs;
    KillPoint k;
    if (kills >= 24) {
      k.where = KillPoint::Where::None;
    } else if (runs == 1) {
      k.where = KillPoint::Where::InCalibration;  // before any calibration is stored
      k.count = 1 + rng() % 30;
    } else if (rng() % 2) {
      k.where = KillPoint::Where::AfterRecord;
      k.count = 1 + rng() % 3;
    } else {
      k.where = KillPoint::Where::InSample;
      k.count = 1 + rng() % 3;
    }
    const int status = run_child(plan, dir, k);
    ASSERT_NE(status, -1) << "fork or wait failed";
    if (WIFSIGNALED(status)) {
      ASSERT_EQ(WTERMSIG(status), SIGKILL);
      ++kills;
      // Now and then damage the journal as a power cut (a torn unsynced tail) or a bad sector
      // (a flipped bit in a record) would; resume must measure those samples again.
      // Records sit at fixed offsets: the writer cuts a torn tail away before appending, and a
      // corrupted record stays where it is.
      const std::string bytes = fs::exists(journal) ? slurp(journal) : std::string();
      const std::size_t frames =
          bytes.size() > kJournalHeaderSize ? (bytes.size() - kJournalHeaderSize) / record_size : 0;
      if (frames >= 2 && kills % 5 == 0) {
        spill(journal, bytes.substr(0, bytes.size() - 1 - rng() % (record_size - 1)));
        ++torn;
      } else if (frames >= 3 && kills % 7 == 0) {
        std::string bad = bytes;
        const std::size_t frame = rng() % (frames - 1);  // not the last one
        bad[kJournalHeaderSize + record_size * frame + kRecordHeaderSize +
            rng() % (record_size - kRecordHeaderSize)] ^= 0x04;
        spill(journal, bad);
        ++corrupted;
      }
      continue;
    }
    ASSERT_TRUE(WIFEXITED(status));
    ASSERT_EQ(WEXITSTATUS(status), 0) << "run " << runs << " did not complete";
    complete = true;
  }
  ASSERT_TRUE(complete);
  EXPECT_GE(kills, 20);
  EXPECT_GT(torn, 0);
  EXPECT_GT(corrupted, 0);

  const fs::path got_csv = dir / "packed.csv";
  pack_session(dir, got_csv);
  EXPECT_EQ(slurp(got_csv), want) << "after " << kills << " kills";
  // Every intact record is a different sample: nothing was measured twice.
  const JournalScan scan = scan_journal(journal, 1);
  std::set<std::uint64_t> seen;
  for (const auto& r : scan.records) EXPECT_TRUE(seen.insert(r.index).second) << r.index;
  EXPECT_EQ(scan.torn, 0);
  // Damage stays in place as skipped regions (two damaged neighbours make one region).
  EXPECT_GT(scan.corrupted, 0);
  EXPECT_LE(scan.corrupted, corrupted);
  fs::remove_all(ref);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
