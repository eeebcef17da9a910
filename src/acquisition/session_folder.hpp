// The session folder's own files (private to the acquisition layer): writing them so that a crash
// leaves the old file or the new one, session.json, the stored plan, rig and channels a run
// measures, and the event log (events.jsonl). read_session and the paths are in session.hpp.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gonio/acquisition/rig.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/drivers/devices.hpp"

namespace gonio::acquisition {

// The time now, UTC, as "2026-01-31T12:00:00Z".
std::string utc_now();

// Writes `text` to a file of the session folder through a temporary file, synced to the disk
// before it replaces the file and the folder after.
void write_session_file(const std::filesystem::path& path, const std::string& text);

// What a run measures: the plan, rig and channels as stored in the folder (read back from it, so
// that a run and its resumptions use bit-identical values).
struct SessionSetup {
  Plan plan;
  Rig rig;
  std::vector<Channel> channels;
};

// A new session (no session.json in opts.dir): creates the folder and stores `plan`, `rig` and
// session.json. An existing one (opts.resume): reads them back. Throws SessionExists when the
// folder holds a session and opts.resume is false, PlanMismatch when `plan` has points that
// differ from the stored plan's, InvalidOption ("plan") for a new session without points.
SessionSetup prepare_session_folder(const Plan& plan, const Rig& rig, const SessionOptions& opts);

// The events and faults of a session, one JSON object per line, appended and flushed at once.
// Each line has the UTC time, the rig time (seconds since the session began, counted from
// `rig_base_ns`, the rig time a previous run reached), the event, its message and `extra`.
class EventLog {
 public:
  EventLog(const std::filesystem::path& path, const drivers::Clock& clock,
           std::int64_t rig_base_ns);
  ~EventLog();
  EventLog(const EventLog&) = delete;
  EventLog& operator=(const EventLog&) = delete;

  std::int64_t rig_ns() const;
  void write(const std::string& event, const std::string& message,
             nlohmann::json extra = nlohmann::json::object());

 private:
  std::FILE* file_ = nullptr;
  const drivers::Clock& clock_;
  drivers::Clock::Duration start_;
  std::int64_t rig_base_ns_;
};

}  // namespace gonio::acquisition
