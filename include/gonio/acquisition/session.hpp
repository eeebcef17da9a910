// Crash-safe, resumable acquisition sessions (docs/sessions.md). A session folder holds the plan,
// the rig, the calibration, a log of events and faults, and the append-only journal of raw
// readings; running a session again with resume measures only what the journal does not hold yet.
// A session handles faults itself: retries with back-off on timeouts, reopening a device by serial
// after a disconnect, range changes on saturation, and a clean stop naming the axis on a limit or
// stall. What went wrong is said in the library's words (SessionExists, PlanMismatch, the
// result's message); which flag mends it is for the command line to add.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gonio/acquisition/calibration.hpp"
#include "gonio/acquisition/journal.hpp"
#include "gonio/acquisition/progress.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/drivers/devices.hpp"

namespace gonio::acquisition {

// The opened devices of a rig, whatever drives them (simulation or USB hardware).
struct RigDevices {
  // One per Axis; null for an axis the rig does not have (phi on an isotropic-only rig).
  std::array<std::unique_ptr<drivers::MotionStage>, kAxisCount> stages;
  std::unique_ptr<drivers::Radiometer> meter;
  std::shared_ptr<drivers::Clock> clock;
  std::unique_ptr<CalibrationFixture> fixture;
  // Called before every meter reading with the sample index (kCalibrationSample during
  // calibration) and the reading's number within it, so a simulated meter can key its noise by
  // them rather than by call order. Empty for hardware.
  std::function<void(std::uint64_t sample, std::uint64_t reading)> before_reading;
  // The detector's shot-noise coefficient (W^2 per W) when known; see CalibrationOptions.
  std::optional<double> shot_noise_w;
  // Keeps whatever the devices need alive (the simulated bus, for instance).
  std::shared_ptr<void> keep_alive;
};

inline constexpr std::uint64_t kCalibrationSample = ~std::uint64_t{0};

enum class SessionOutcome { Complete, Interrupted, Stopped };

struct SessionOptions {
  std::filesystem::path dir;  // the session folder
  bool resume = false;
  std::string device_uri;  // recorded in session.json
  CalibrationOptions calibration;
  JournalSyncPolicy sync;
  int max_retries = 5;                          // per operation, for timeouts
  std::chrono::milliseconds first_backoff{20};  // doubled on each retry
  int max_reopens = 5;                          // per operation, for disconnects
  std::chrono::milliseconds move_timeout{120000};
  std::chrono::milliseconds home_timeout{300000};
  double initial_range_w = 1e-6;  // the first sample's meter range
  // Stop requests (signal handlers set it): 1 finishes the current sample, 2 abandons it. During
  // the set-up, 1 stops after the axis being homed, or at the next calibration reading (the
  // calibration is not kept and is measured again on resume); the outcome is Interrupted.
  const std::atomic<int>* stop = nullptr;
  ProgressReporter* progress = nullptr;
  // Called after each journal record is written (tests use it to stop at a given record).
  std::function<void(std::size_t records_this_run)> after_record;

  // Throws InvalidOption naming the first field out of its domain (calibration's fields through
  // CalibrationOptions::validate). run_session calls it.
  void validate() const;
};

struct SessionResult {
  SessionOutcome outcome = SessionOutcome::Complete;
  SessionSummary summary;
  // Interrupted: where, and how many samples the journal holds; Stopped: why, naming the axis or
  // device, and how many samples the journal holds. Either way the session can be resumed.
  std::string message;
};

// The folder already holds a session and the options do not ask to resume it.
class SessionExists : public Error {
 public:
  using Error::Error;
};

// Resuming with a plan whose points differ from those the session stored.
class PlanMismatch : public Error {
 public:
  using Error::Error;
};

// Runs (or, with opts.resume, continues) the session in opts.dir. A new session stores `plan`
// and `rig`; a resumed one uses the stored ones (`plan` may be empty; one with other points
// throws PlanMismatch). A folder holding a session without opts.resume throws SessionExists.
// Device errors that retries and reopens cannot mend end the session with outcome Stopped and the
// reason in `message`; the journal stays consistent in every case.
SessionResult run_session(const Plan& plan, const Rig& rig, RigDevices& devices,
                          const SessionOptions& opts);

// Files of a session folder.
struct SessionPaths {
  std::filesystem::path dir;
  std::filesystem::path session() const { return dir / "session.json"; }
  std::filesystem::path plan() const { return dir / "plan.json"; }
  std::filesystem::path rig() const { return dir / "rig.json"; }
  std::filesystem::path calibration() const { return dir / "calibration.json"; }
  std::filesystem::path journal() const { return dir / "journal.bin"; }
  std::filesystem::path events() const { return dir / "events.jsonl"; }
};

// What a session folder holds, for pack, info and resume.
struct SessionContents {
  Plan plan;
  Rig rig;
  std::vector<Channel> channels;
  std::string device_uri;
  std::optional<Calibration> calibration;
  JournalScan journal;
};
SessionContents read_session(const std::filesystem::path& dir);

struct PackReport {
  std::size_t samples = 0, planned = 0, skipped = 0;
  // Per channel: the relative 1-sigma of the calibration's reference, a scale error common to
  // every sample (not in the samples' sigma, which is the reading noise).
  std::vector<double> scale_rel_sigma;
  std::vector<std::string> warnings;
};

// The calibrated samples of a session in plan order (one per measured plan point, directions
// from the encoder positions, f_r and sigma in 1/sr).
SampleSet pack_session(const std::filesystem::path& dir, PackReport* report = nullptr);
// Writes them through write_samples (format from the extension).
PackReport pack_session(const std::filesystem::path& dir, const std::filesystem::path& out);

}  // namespace gonio::acquisition
