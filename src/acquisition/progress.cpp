// Progress bar, periodic lines and the session summary.
#include "gonio/acquisition/progress.hpp"

#include <unistd.h>

#include <cmath>
#include <sstream>

#include "gonio/acquisition/estimate.hpp"

namespace gonio::acquisition {

namespace {

// Durations as the plan estimate prints them; "?" when unknown (no rate yet).
std::string duration(double seconds) {
  return std::isfinite(seconds) && seconds >= 0 ? format_duration(seconds) : "?";
}

}  // namespace

std::string format_summary(const SessionSummary& s) {
  std::ostringstream o;
  const double coverage =
      s.planned > 0 ? 100.0 * static_cast<double>(s.measured) / static_cast<double>(s.planned) : 0;
  o << "session " << s.outcome << ": " << s.measured << " of " << s.planned << " samples ("
    << s.measured_this_run << " this run";
  if (s.unreachable) o << ", " << s.unreachable << " unreachable";
  o << ")\n";
  char cov[160];
  std::snprintf(cov, sizeof cov,
                "  coverage %.1f%% of the plan, theta_i up to %.1f deg, theta_o up to %.1f deg\n",
                coverage, s.theta_i_max_deg, s.theta_o_max_deg);
  o << cov;
  o << "  faults " << s.faults << " (retries " << s.retries << ", reopens " << s.reopens
    << ", range changes " << s.range_changes << ")\n";
  o << "  time: wall " << duration(s.wall_seconds) << " this run, rig " << duration(s.rig_seconds)
    << " in total";
  if (s.setup_rig_seconds > 0)
    o << " (of which set-up: homing and calibration " << duration(s.setup_rig_seconds) << ")";
  o << "\n";
  return o.str();
}

ProgressReporter::ProgressReporter(std::FILE* out, Style style,
                                   std::chrono::milliseconds line_interval)
    : out_(out), style_(style), line_interval_(line_interval) {
  if (style_ == Style::Auto)
    style_ = (out_ && ::isatty(::fileno(out_))) ? Style::Bar : Style::Lines;
  start_ = last_ = std::chrono::steady_clock::now();
}

std::string ProgressReporter::render(const ProgressState& s, double wall_seconds, bool bar) {
  const double frac = s.total ? static_cast<double>(s.done) / static_cast<double>(s.total) : 1.0;
  const double rate = wall_seconds > 0 ? static_cast<double>(s.this_run) / wall_seconds : 0.0;
  const double remaining = static_cast<double>(s.total > s.done ? s.total - s.done : 0);
  const double eta = rate > 0 ? remaining / rate : -1;
  // Rig ETA from the rig time spent per sample so far.
  const double rig_eta = s.done > 0 ? s.rig_seconds / static_cast<double>(s.done) * remaining : -1;
  std::ostringstream o;
  if (bar) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(std::floor(frac * kWidth));
    o << '[' << std::string(static_cast<std::size_t>(filled), '#')
      << std::string(static_cast<std::size_t>(kWidth - filled), '.') << "] ";
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "%zu/%zu %.0f%% %.0f/s ETA %s, rig %s (ETA %s), %zu faults",
                s.done, s.total, 100.0 * frac, rate, duration(eta).c_str(),
                duration(s.rig_seconds).c_str(), duration(rig_eta).c_str(), s.faults);
  o << buf;
  return o.str();
}

void ProgressReporter::update(const ProgressState& s) {
  if (style_ == Style::Quiet || !out_) return;
  const auto now = std::chrono::steady_clock::now();
  const auto interval = style_ == Style::Bar ? std::chrono::milliseconds(100) : line_interval_;
  // A bar appears at once; plain lines wait one interval, so that the first line's rate and ETA
  // are not those of the set-up (homing, calibration) alone.
  const bool at_once = style_ == Style::Bar && !drawn_;
  if (!at_once && now - last_ < interval) return;
  last_ = now;
  drawn_ = true;
  const double wall = std::chrono::duration<double>(now - start_).count();
  if (style_ == Style::Bar) {
    std::fprintf(out_, "\r%s\x1b[K", render(s, wall, true).c_str());
  } else {
    std::fprintf(out_, "acquire: %s\n", render(s, wall, false).c_str());
  }
  std::fflush(out_);
}

void ProgressReporter::finish(const ProgressState& s, const SessionSummary& summary) {
  if (!out_ || style_ == Style::Quiet) return;
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (style_ == Style::Bar) std::fprintf(out_, "\r%s\x1b[K\n", render(s, wall, true).c_str());
  std::fputs(format_summary(summary).c_str(), out_);
  std::fflush(out_);
}

}  // namespace gonio::acquisition
