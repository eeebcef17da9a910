// End-to-end checks of `gonio acquire` as a user runs it: both calibration methods give the same
// f_r on the simulator; bad options (reflectance, simulator URI values, the -o target, --resume of
// a missing folder) are refused before anything is measured or any session folder is created,
// with the exit status of the command-line contract; and Ctrl-C during calibration stops it.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "cli_fixture.hpp"
#include "gonio/core/csv.hpp"

namespace {

namespace fs = std::filesystem;
using gonio::test::slurp;

using Result = gonio::test::CliResult;

class CliAcquire : public gonio::test::CliTest {
 protected:
  // `gonio acquire` on the simulator with a small plan into folder `session`, plus `extra`.
  Result acquire(const std::string& device, const std::vector<std::string>& extra) const {
    std::vector<std::string> args = {"acquire",   "--device",  device,    "--plan",
                                     "random:10", "--session", "session", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return gonio(args);
  }
};

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST_F(CliAcquire, RelativeCalibrationGivesTheSameFrAsAbsolute) {
  const Result abs = gonio({"acquire", "--device", "sim:seed=3", "--plan", "random:10", "--session",
                            "abs", "-q", "--calibration", "absolute"});
  ASSERT_EQ(abs.status, 0) << abs.err;
  const Result rel = gonio({"acquire", "--device", "sim:seed=3", "--plan", "random:10", "--session",
                            "rel", "-q", "--calibration", "relative", "--reflectance", "0.9"});
  ASSERT_EQ(rel.status, 0) << rel.err;
  const gonio::SampleSet a = gonio::read_csv(path("abs/samples.csv"));
  const gonio::SampleSet r = gonio::read_csv(path("rel/samples.csv"));
  ASSERT_EQ(a.size(), r.size());
  ASSERT_GT(a.size(), 5u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double fa = a.value(0)[i], fr = r.value(0)[i];
    ASSERT_GT(fa, 0.0) << i;
    EXPECT_NEAR(fr / fa, 1.0, 0.03) << "sample " << i << ": absolute " << fa << ", relative " << fr;
  }
}

TEST_F(CliAcquire, AnAdaptivePlanIsMadeForTheDevicesRig) {
  const Result r = gonio(
      {"acquire", "--device", "sim:seed=4", "--plan", "adaptive:30", "--session", "ad", "-q"});
  ASSERT_EQ(r.status, 0) << r.err;
  const gonio::SampleSet s = gonio::read_csv(path("ad/samples.csv"));
  EXPECT_GT(s.size(), 10u);
  EXPECT_LE(s.size(), 30u);
}

TEST_F(CliAcquire, ReflectanceOutsideZeroToOneIsUsageErrorBeforeAnything) {
  for (const char* bad : {"-1", "0", "1.5", "nan", "inf"}) {
    SCOPED_TRACE(bad);
    const Result r = acquire("sim", {"--calibration", "relative", "--reflectance", bad});
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(contains(r.err, "--reflectance")) << r.err;
    EXPECT_TRUE(contains(r.err, "(0, 1]")) << r.err;
    EXPECT_FALSE(fs::exists(path("session")));
  }
  const Result ok = acquire("sim", {"--calibration", "relative", "--reflectance", "1"});
  EXPECT_EQ(ok.status, 0) << ok.err;
}

TEST_F(CliAcquire, SimulatorOptionsOutOfRangeAreUsageErrorsNamingTheOption) {
  struct Case {
    const char* device;
    const char* option;
    const char* range;
  };
  for (const Case& c :
       {Case{"sim:stray=-5", "stray", "0 to 1"}, Case{"sim:noise=-1", "noise", "0 to 1000"},
        Case{"sim:noise=1e308", "noise", "0 to 1000"},
        Case{"sim:drift=5", "drift", "-1e-6 to 1e-6"}, Case{"sim:seed=2.5", "seed", "whole number"},
        Case{"sim:faults=explode", "faults", "unknown fault"}}) {
    SCOPED_TRACE(c.device);
    const auto start = std::chrono::steady_clock::now();
    const Result r = acquire(c.device, {});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(contains(r.err, c.device)) << r.err;
    EXPECT_TRUE(contains(r.err, c.option)) << r.err;
    EXPECT_TRUE(contains(r.err, c.range)) << r.err;
    EXPECT_FALSE(fs::exists(path("session")));
    // Refused up front: no acquisition ran (one takes several seconds).
    EXPECT_LT(seconds, 20.0);
  }
}

TEST_F(CliAcquire, OutputOfAnUnknownKindIsUsageErrorBeforeAcquiring) {
  for (const char* out : {"x.txt", "no-extension"}) {
    SCOPED_TRACE(out);
    const Result r = acquire("sim", {"-o", out});
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_TRUE(contains(r.err, out)) << r.err;
    // The kinds pack can write, as the store's table of formats lists them.
    EXPECT_TRUE(contains(r.err, "(use .exr, .binary, .bsdf, .astm or .csv)")) << r.err;
    EXPECT_FALSE(fs::exists(path("session")));
    EXPECT_FALSE(fs::exists(path(out)));
  }
}

TEST_F(CliAcquire, UnusableOutputPathFailsBeforeAcquiring) {
  fs::create_directories(path("a-folder.csv"));
  fs::create_directories(path("plain-folder"));
  for (const char* out : {"a-folder.csv", "plain-folder", "no-such-folder/x.csv"}) {
    SCOPED_TRACE(out);
    const Result r = acquire("sim", {"-o", out});
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_TRUE(contains(r.err, out)) << r.err;
    EXPECT_FALSE(fs::exists(path("session")));
  }
  EXPECT_FALSE(fs::exists(path("no-such-folder")));
}

TEST_F(CliAcquire, OutputInsideTheNewSessionFolderIsAccepted) {
  const Result r = acquire("sim", {"-o", "session/packed.exr"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_GT(fs::file_size(path("session/packed.exr")), 0u);
}

TEST_F(CliAcquire, ResumeOfAMissingFolderSaysItDoesNotExist) {
  for (const bool with_plan : {false, true}) {
    SCOPED_TRACE(with_plan);
    std::vector<std::string> args = {"acquire", "--device", "sim", "--session",
                                     "missing", "--resume", "-q"};
    if (with_plan) args.insert(args.end(), {"--plan", "random:5"});
    const Result r = gonio(args);
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_TRUE(contains(r.err, "missing")) << r.err;
    EXPECT_TRUE(contains(r.err, "does not exist")) << r.err;
    EXPECT_FALSE(contains(r.err, "--plan is required")) << r.err;
    EXPECT_FALSE(fs::exists(path("missing")));
  }
}

// Starts `gonio acquire --realtime` in the background, waits until the axes are homed (the event
// log says so) and calibration has begun, sends `signals` SIGINTs, and returns the exit status
// and the time from the first signal to the exit (or fails after a generous bound).
struct Interrupted {
  int status = -1;
  double seconds_to_exit = 0;
  std::string err;
};

Interrupted interrupt_calibration(const fs::path& dir, int signals) {
  Interrupted out;
  const fs::path err = dir / ".err";
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::chdir(dir.c_str()) != 0) ::_exit(127);
    if (!std::freopen("/dev/null", "w", stdout) || !std::freopen(err.c_str(), "w", stderr))
      ::_exit(127);
    ::execl(GONIO_EXE, GONIO_EXE, "acquire", "--device", "sim", "--plan", "random:10", "--session",
            "session", "--realtime", "-q", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  EXPECT_GT(pid, 0);
  if (pid <= 0) return out;
  const fs::path events = dir / "session" / "events.jsonl";
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  int raw = 0;
  bool exited = false;
  while (std::chrono::steady_clock::now() < give_up &&
         !contains(slurp(events), "\"event\":\"devices\"")) {
    if (::waitpid(pid, &raw, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_FALSE(exited) << "gonio ended before calibrating: " << slurp(err);
  // Into the calibration (tens of seconds of readings in real time).
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto first = std::chrono::steady_clock::now();
  for (int i = 0; i < signals && !exited; ++i) {
    ::kill(pid, SIGINT);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!exited && std::chrono::steady_clock::now() < deadline) {
    if (::waitpid(pid, &raw, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!exited) {
    ADD_FAILURE() << "gonio did not stop within 20 s of the SIGINT";
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &raw, 0);
  }
  out.seconds_to_exit =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - first).count();
  out.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  out.err = slurp(err);
  return out;
}

TEST_F(CliAcquire, SigintDuringCalibrationStopsItAndExitsAsInterrupted) {
  const Interrupted r = interrupt_calibration(dir_, 1);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted during calibration")) << r.err;
  EXPECT_TRUE(contains(r.err, "--resume")) << r.err;
  // The calibration alone takes about 30 s in real time.
  EXPECT_LT(r.seconds_to_exit, 10.0);
  EXPECT_FALSE(fs::exists(path("session/calibration.json")));
  // The session continues from the start of the calibration.
  const Result resumed =
      gonio({"acquire", "--device", "sim", "--session", "session", "--resume", "-q"});
  EXPECT_EQ(resumed.status, 0) << resumed.err;
  EXPECT_TRUE(fs::exists(path("session/samples.csv")));
}

TEST_F(CliAcquire, SecondSigintDuringCalibrationAlsoEndsItAsInterrupted) {
  const Interrupted r = interrupt_calibration(dir_, 2);
  // The second signal may arrive after the first has ended the run: it must not kill the process
  // before the message saying how to continue.
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted during calibration")) << r.err;
  EXPECT_FALSE(fs::exists(path("session/calibration.json")));
  EXPECT_LT(r.seconds_to_exit, 10.0);
}

}  // namespace
