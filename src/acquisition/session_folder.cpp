// The session folder: its files written durably through core's output file, session.json and the
// channels it lists, the stored plan and rig a run measures, read_session for pack, info and
// resume, and the event log.
#include "session_folder.hpp"

#include <unistd.h>

#include <cmath>
#include <ctime>
#include <set>
#include <system_error>

#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio::acquisition {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// The keys session.json may hold, and those of each of its channels.
const std::set<std::string> kSessionKeys = {"format",      "version",  "device",
                                            "created_utc", "channels", "plan_points"};
const std::set<std::string> kChannelKeys = {"name", "wavelength_nm"};

// A key the reader does not know is refused: a misspelt key would otherwise read as its default.
void refuse_unknown_keys(const json& j, const std::set<std::string>& known,
                         const std::string& source, const std::string& where) {
  for (const auto& item : j.items())
    if (!known.count(item.key()))
      throw Error(source + ": unknown key \"" + item.key() + "\" in " + where);
}

std::vector<Channel> channels_from_json(const json& a, const std::string& source) {
  if (!a.is_array() || a.empty()) throw Error(source + ": 'channels' is missing or empty");
  std::vector<Channel> out;
  for (const auto& jc : a) {
    if (!jc.is_object() || !jc.contains("name") || !jc["name"].is_string())
      throw Error(source + ": a channel has no name");
    refuse_unknown_keys(jc, kChannelKeys, source, "a channel");
    Channel c{jc["name"].get<std::string>(), std::nullopt};
    if (jc.contains("wavelength_nm") && jc["wavelength_nm"].is_number())
      c.wavelength_nm = jc["wavelength_nm"].get<double>();
    out.push_back(c);
  }
  return out;
}

bool same_points(const Plan& a, const Plan& b) {
  if (a.points.size() != b.points.size()) return false;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const auto& p = a.points[i];
    const auto& q = b.points[i];
    if (std::abs(p.theta_i - q.theta_i) > 1e-9 || std::abs(p.phi_i - q.phi_i) > 1e-9 ||
        std::abs(p.theta_o - q.theta_o) > 1e-9 || std::abs(p.phi_o - q.phi_o) > 1e-9)
      return false;
  }
  return true;
}

}  // namespace

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void write_session_file(const fs::path& path, const std::string& text) {
  write_output_file(path, text, OutputSync::Durable);
}

SessionContents read_session(const fs::path& dir) {
  const SessionPaths p{dir};
  if (!fs::exists(p.session()))
    throw Error(dir.string() + ": not a gonio session folder (no session.json)");
  SessionContents s;
  const json meta = read_json_file(p.session(), "session description");
  if (!meta.is_object() || meta.value("format", "") != "gonio-session")
    throw Error(p.session().string() + ": not a gonio session description");
  refuse_unknown_keys(meta, kSessionKeys, p.session().string(), "the session description");
  s.channels = channels_from_json(meta.value("channels", json()), p.session().string());
  s.device_uri = meta.value("device", "");
  s.plan = read_plan(p.plan());
  s.rig = read_rig(p.rig());
  if (fs::exists(p.calibration())) s.calibration = read_calibration(p.calibration());
  s.journal = scan_journal(p.journal(), s.channels.size());
  return s;
}

SessionSetup prepare_session_folder(const Plan& plan, const Rig& rig, const SessionOptions& opts) {
  const SessionPaths paths{opts.dir};
  std::error_code ec;
  const bool exists = fs::exists(paths.session(), ec);
  if (exists && !opts.resume) throw SessionExists(opts.dir.string() + ": already holds a session");
  fs::create_directories(opts.dir, ec);
  if (ec) throw Error(opts.dir.string() + ": cannot create the session folder: " + ec.message());
  SessionSetup setup;
  if (exists) {
    SessionContents stored = read_session(opts.dir);
    if (!plan.points.empty() && !same_points(plan, stored.plan))
      throw PlanMismatch(opts.dir.string() + ": the plan given differs from the session's plan");
    setup.plan = std::move(stored.plan);
    setup.rig = std::move(stored.rig);
    setup.channels = std::move(stored.channels);
    return setup;
  }
  if (plan.points.empty()) throw InvalidOption("plan", "has no points");
  write_session_file(paths.plan(), to_json(plan).dump(1) + "\n");
  write_session_file(paths.rig(), to_json(rig).dump(1) + "\n");
  setup.plan = read_plan(paths.plan());
  setup.rig = read_rig(paths.rig());
  setup.channels = setup.rig.radiometer.channels;
  const json meta = {{"format", "gonio-session"},
                     {"version", 1},
                     {"device", opts.device_uri},
                     {"created_utc", utc_now()},
                     {"channels", channels_json(setup.channels)},
                     {"plan_points", setup.plan.points.size()}};
  write_session_file(paths.session(), meta.dump(1) + "\n");
  return setup;
}

EventLog::EventLog(const fs::path& path, const drivers::Clock& clock, std::int64_t rig_base_ns)
    : clock_(clock), start_(clock.now()), rig_base_ns_(rig_base_ns) {
  file_ = std::fopen(path.c_str(), "ae");
  if (!file_) throw Error(path.string() + ": cannot open the event log");
}

EventLog::~EventLog() {
  if (file_) {
    std::fflush(file_);
    ::fsync(::fileno(file_));
    std::fclose(file_);
  }
}

std::int64_t EventLog::rig_ns() const {
  return rig_base_ns_ +
         std::chrono::duration_cast<std::chrono::nanoseconds>(clock_.now() - start_).count();
}

void EventLog::write(const std::string& event, const std::string& message, json extra) {
  extra["utc"] = utc_now();
  extra["rig_s"] = static_cast<double>(rig_ns()) * 1e-9;
  extra["event"] = event;
  extra["message"] = message;
  const std::string line = extra.dump() + "\n";
  std::fputs(line.c_str(), file_);
  std::fflush(file_);
}

}  // namespace gonio::acquisition
