// Progress reporting of an acquisition: a one-line bar with rate and ETA redrawn in place on a
// terminal, plain periodic lines otherwise, and the end-of-session summary.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>

namespace gonio::acquisition {

struct ProgressState {
  std::size_t done = 0;      // samples measured (this run and earlier ones)
  std::size_t total = 0;     // reachable samples of the plan
  std::size_t this_run = 0;  // samples measured by this run
  std::size_t faults = 0;
  double rig_seconds = 0;  // session rig time so far
};

struct SessionSummary {
  std::size_t planned = 0, measured = 0, unreachable = 0, measured_this_run = 0;
  std::size_t faults = 0, retries = 0, reopens = 0, range_changes = 0;
  double wall_seconds = 0;  // this run
  double rig_seconds = 0;   // the whole session, as a real rig would have needed
  // Of that, what this run spent before its first sample: homing, calibration, meter set-up.
  double setup_rig_seconds = 0;
  double theta_i_max_deg = 0, theta_o_max_deg = 0;
  std::string outcome;  // "complete", "interrupted", "stopped: ..."
};

std::string format_summary(const SessionSummary& s);

class ProgressReporter {
 public:
  enum class Style { Auto, Bar, Lines, Quiet };
  // Auto picks Bar when `out` is a terminal and Lines otherwise.
  explicit ProgressReporter(std::FILE* out = stderr, Style style = Style::Auto,
                            std::chrono::milliseconds line_interval = std::chrono::seconds(5));
  // Redraws at most every 100 ms (bar) or every line_interval (lines).
  void update(const ProgressState& s);
  // Ends the bar line and prints the summary.
  void finish(const ProgressState& s, const SessionSummary& summary);
  Style style() const { return style_; }
  // The text of one update, for tests: "[#####.....] 512/1000 51% 830/s ETA 0.6s rig 1h02m".
  static std::string render(const ProgressState& s, double wall_seconds, bool bar);

 private:
  std::FILE* out_;
  Style style_;
  std::chrono::milliseconds line_interval_;
  std::chrono::steady_clock::time_point start_, last_;
  bool drawn_ = false;
};

}  // namespace gonio::acquisition
