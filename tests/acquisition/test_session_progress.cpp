// Progress output: a bar redrawn in place on a terminal (a pseudo-terminal here), plain lines
// when the output is a file or a pipe, and the summary at the end of a session (samples, faults,
// time, coverage).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "gonio/acquisition/progress.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/plan.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

std::string contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string s;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s.append(buf, n);
  return s;
}

ProgressState state(std::size_t done, std::size_t total) {
  ProgressState s;
  s.done = done;
  s.total = total;
  s.this_run = done;
  s.faults = 2;
  s.rig_seconds = 3600;
  return s;
}

TEST(SessionProgress, PlainLinesWhenNotATerminal) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  ProgressReporter p(f, ProgressReporter::Style::Auto, std::chrono::milliseconds(0));
  EXPECT_EQ(p.style(), ProgressReporter::Style::Lines);
  p.update(state(10, 100));
  p.update(state(20, 100));
  SessionSummary sum;
  sum.planned = 100;
  sum.measured = 20;
  sum.measured_this_run = 20;
  sum.faults = 2;
  sum.outcome = "interrupted";
  p.finish(state(20, 100), sum);
  const std::string out = contents(f);
  std::fclose(f);
  EXPECT_EQ(out.find('\r'), std::string::npos) << out;
  EXPECT_EQ(out.find('\x1b'), std::string::npos) << out;
  EXPECT_NE(out.find("acquire: 10/100 10%"), std::string::npos) << out;
  EXPECT_NE(out.find("acquire: 20/100 20%"), std::string::npos) << out;
  EXPECT_NE(out.find("2 faults"), std::string::npos) << out;
  EXPECT_NE(out.find("session interrupted: 20 of 100 samples"), std::string::npos) << out;
}

TEST(SessionProgress, BarOnATerminal) {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(master, 0);
  ASSERT_EQ(::grantpt(master), 0);
  ASSERT_EQ(::unlockpt(master), 0);
  const char* name = ::ptsname(master);
  ASSERT_NE(name, nullptr);
  std::FILE* tty = std::fopen(name, "w");
  ASSERT_NE(tty, nullptr);
  {
    ProgressReporter p(tty, ProgressReporter::Style::Auto);
    EXPECT_EQ(p.style(), ProgressReporter::Style::Bar);
    p.update(state(50, 100));
    SessionSummary sum;
    sum.planned = sum.measured = sum.measured_this_run = 100;
    sum.outcome = "complete";
    p.finish(state(100, 100), sum);
  }
  std::fclose(tty);
  std::string out;
  char buf[4096];
  ::fcntl(master, F_SETFL, O_NONBLOCK);
  for (ssize_t n; (n = ::read(master, buf, sizeof buf)) > 0;) out.append(buf, n);
  ::close(master);
  EXPECT_NE(out.find("\r[############............] 50/100 50%"), std::string::npos) << out;
  EXPECT_NE(out.find("[########################] 100/100 100%"), std::string::npos) << out;
  EXPECT_NE(out.find("ETA"), std::string::npos) << out;
  EXPECT_NE(out.find("session complete: 100 of 100 samples"), std::string::npos) << out;
}

TEST(SessionProgress, RenderShowsRateAndEta) {
  // 40 samples in 4 s of wall time: 10/s, 60 to go: 6 s; rig time 3600 s for 40: 90 s each.
  const std::string line = ProgressReporter::render(state(40, 100), 4.0, false);
  EXPECT_NE(line.find("40/100 40% 10/s"), std::string::npos) << line;
  EXPECT_NE(line.find("ETA"), std::string::npos) << line;
  EXPECT_NE(line.find("2 faults"), std::string::npos) << line;
}

TEST(SessionProgress, SessionEndsWithASummary) {
  const fs::path dir = fs::temp_directory_path() / ("gonio_progress_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  ProgressReporter p(f, ProgressReporter::Style::Lines, std::chrono::milliseconds(0));
  const Rig rig = default_sim_rig();
  SimulationConfig sim;
  sim.material = load_sim_material("plastic");
  sim.faults.timeout_every = 9;
  RigDevices dev = make_simulated_rig(rig, sim);
  SessionOptions o;
  o.dir = dir;
  o.device_uri = "sim";
  o.calibration.dark_readings = 4;
  o.calibration.reference_readings = 4;
  o.progress = &p;
  const SessionResult r = run_session(make_plan("random:20", 3), rig, dev, o);
  ASSERT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  const std::string out = contents(f);
  std::fclose(f);
  const std::string head = "session complete: " + std::to_string(r.summary.measured) + " of 20";
  EXPECT_NE(out.find(head), std::string::npos) << out;
  EXPECT_NE(out.find("coverage"), std::string::npos) << out;
  EXPECT_NE(out.find("faults " + std::to_string(r.summary.faults)), std::string::npos) << out;
  EXPECT_GT(r.summary.faults, 0u);
  EXPECT_NE(out.find("time: wall"), std::string::npos) << out;
  EXPECT_NE(out.find("rig"), std::string::npos) << out;
  // The calibration's share of the rig time, which the plan's estimate does not hold.
  EXPECT_GT(r.summary.setup_rig_seconds, 0.0);
  EXPECT_LT(r.summary.setup_rig_seconds, r.summary.rig_seconds);
  EXPECT_NE(out.find("set-up: homing and calibration"), std::string::npos) << out;
  EXPECT_NE(out.find("acquire: "), std::string::npos) << out;  // the periodic lines
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
