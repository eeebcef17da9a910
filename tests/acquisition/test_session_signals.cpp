// Ctrl-C: a session in a child process with the stop handlers installed gets real SIGINT /
// SIGTERM signals. The first finishes the current sample and stops, the second abandons the
// sample in progress; either way the journal is flushed and consistent, and a resume finishes
// with exactly the samples of an uninterrupted run.
#include <gtest/gtest.h>

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <set>
#include <thread>

#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/acquisition/stop_signals.hpp"
#include "gonio/core/csv.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("gonio_signals_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

Plan plan() {
  return make_plan("random:30", 13);
}

SessionResult run(const fs::path& dir, bool resume, const std::function<void(RigDevices&)>& hook,
                  const std::function<void(SessionOptions&)>& tweak) {
  const Rig rig = default_sim_rig();
  SimulationConfig sim;
  sim.material = load_sim_material("plastic");
  sim.seed = 9;
  RigDevices dev = make_simulated_rig(rig, sim);
  if (hook) hook(dev);
  SessionOptions o;
  o.dir = dir;
  o.resume = resume;
  o.device_uri = "sim:seed=9";
  o.calibration.dark_readings = 4;
  o.calibration.reference_readings = 4;
  if (tweak) tweak(o);
  return run_session(plan(), rig, dev, o);
}

// Waits in the child until the stop count reaches `level` (at most 20 s).
void wait_for_requests(int level) {
  for (int i = 0; i < 20000 && StopSignals::requests().load() < level; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void tell(int fd, char c) {
  while (::write(fd, &c, 1) < 0 && errno == EINTR) {
  }
}

// Reads one byte from the child (at most 30 s); 0 when nothing came.
char hear(int fd) {
  pollfd p{fd, POLLIN, 0};
  for (int i = 0; i < 300; ++i) {
    if (::poll(&p, 1, 100) > 0) {
      char c = 0;
      if (::read(fd, &c, 1) == 1) return c;
      return 0;
    }
  }
  return 0;
}

// Exit codes of the child.
constexpr int kInterrupted = 10, kOther = 11;

int wait_child(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(SessionSignals, SigintFinishesTheSampleSigtermTwiceAbandonsIt) {
  const fs::path ref = fresh_dir("ref");
  ASSERT_EQ(run(ref, false, {}, {}).outcome, SessionOutcome::Complete);
  const std::string want = format_csv(pack_session(ref));

  for (const bool twice : {false, true}) {
    const fs::path dir = fresh_dir(twice ? "sigterm" : "sigint");
    int pipefd[2];
    ASSERT_EQ(::pipe(pipefd), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(pipefd[0]);
      int code = kOther;
      try {
        StopSignals signals;
        std::size_t records = 0;
        bool asked = false;
        const SessionResult r = run(
            dir, false,
            [&](RigDevices& dev) {
              if (!twice) return;
              // In the middle of the 7th sample (at its first reading): two stop requests.
              dev.before_reading = [&](std::uint64_t sample, std::uint64_t) {
                if (sample == kCalibrationSample || records != 6 || asked) return;
                asked = true;
                tell(pipefd[1], 'a');
                wait_for_requests(1);
                tell(pipefd[1], 'b');
                wait_for_requests(2);
              };
            },
            [&](SessionOptions& o) {
              o.stop = &StopSignals::requests();
              o.after_record = [&](std::size_t n) {
                records = n;
                // After the 5th record: one stop request.
                if (twice || n != 5) return;
                tell(pipefd[1], 'a');
                wait_for_requests(1);
              };
            });
        if (r.outcome == SessionOutcome::Interrupted &&
            r.message.find("interrupted after ") != std::string::npos)
          code = kInterrupted;
      } catch (...) {
      }
      ::_exit(code);
    }
    ::close(pipefd[1]);
    ASSERT_EQ(hear(pipefd[0]), 'a');
    ::kill(pid, twice ? SIGTERM : SIGINT);
    if (twice) {
      // The second signal only once the first was counted (pending signals merge).
      ASSERT_EQ(hear(pipefd[0]), 'b');
      ::kill(pid, SIGTERM);
    }
    ::close(pipefd[0]);
    ASSERT_EQ(wait_child(pid), kInterrupted);

    // SIGINT: the sample in progress was finished (5 records); SIGTERM twice: the 7th sample was
    // abandoned (6 records). Either way the journal is intact and the log says so.
    const JournalScan scan = scan_journal(SessionPaths{dir}.journal(), 1);
    EXPECT_TRUE(scan.problems.empty());
    EXPECT_EQ(scan.records.size(), twice ? 6u : 5u);
    std::set<std::uint64_t> seen;
    for (const auto& rec : scan.records) EXPECT_TRUE(seen.insert(rec.index).second);

    const SessionResult r = run(dir, true, {}, {});
    ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
    EXPECT_EQ(r.summary.measured_this_run, r.summary.measured - scan.records.size());
    EXPECT_EQ(format_csv(pack_session(dir)), want);
    fs::remove_all(dir);
  }
  fs::remove_all(ref);
}

TEST(SessionSignals, HandlersAreRestoredAfterTheSession) {
  struct sigaction before {};
  ::sigaction(SIGINT, nullptr, &before);
  {
    StopSignals s;
    EXPECT_EQ(StopSignals::requests().load(), 0);
    ::raise(SIGINT);  // counted, not fatal
    EXPECT_EQ(StopSignals::requests().load(), 1);
  }
  struct sigaction after {};
  ::sigaction(SIGINT, nullptr, &after);
  EXPECT_EQ(after.sa_handler, before.sa_handler);
}

}  // namespace
}  // namespace gonio
