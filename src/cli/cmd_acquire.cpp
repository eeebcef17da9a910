// `gonio acquire --device URI --plan PLAN --session DIR [--resume] [--realtime]` runs or continues
// an acquisition session and packs it; `gonio pack SESSION -o OUT` writes a session's calibrated
// samples. SIGINT / SIGTERM end the session after the current sample (a second one abandons it;
// during homing or calibration the first stops at once) with the journal flushed, so --resume
// continues where it stopped.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "commands.hpp"
#include "gonio/acquisition/device_uri.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/progress.hpp"
#include "gonio/acquisition/rig_devices.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/stop_signals.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/store/io.hpp"

using namespace gonio::drivers;
using namespace gonio::store;
using namespace gonio::acquisition;

namespace gonio::cli {

namespace {

namespace fs = std::filesystem;

struct AcquireArgs {
  std::string device = "sim";
  std::string plan;
  std::string session;
  std::string output;
  bool resume = false;
  bool realtime = false;
  bool quiet = false;
  bool no_pack = false;
  std::uint64_t plan_seed = 0;
  std::string calibration = "absolute";
  double reflectance = 0.99;
};

// The calibration's scale uncertainty, common to all samples and not in their sigma.
void print_scale(const PackReport& rep) {
  for (std::size_t c = 0; c < rep.scale_rel_sigma.size(); ++c)
    std::cerr << "calibration scale uncertainty of channel " << c + 1 << ": "
              << 100.0 * rep.scale_rel_sigma[c] << "% (common to all samples; not in sigma)\n";
}

// The diffuse reference's reflectance: a fraction of the light, so in (0, 1].
void check_reflectance(double reflectance) {
  if (!(std::isfinite(reflectance) && reflectance > 0 && reflectance <= 1)) {
    std::ostringstream given;
    given << reflectance;
    throw UsageError("--reflectance " + given.str() +
                     ": the reference's reflectance must be a number in (0, 1]");
  }
}

// The -o target, before anything is measured: not a folder (Error), a kind pack can write
// (UsageError), in a folder that exists and is writable (Error). The session folder itself may not
// exist yet: the session creates it.
void check_output(const fs::path& out, const fs::path& session) {
  std::error_code ec;
  if (fs::is_directory(out, ec))
    throw Error(out.string() + ": is a folder, not a file to pack the samples into");
  const std::string ext = lower_extension(out);
  const SampleFormatInfo* format = format_for_extension(ext);
  if (!format || !format->write)
    throw UsageError(
        "-o " + out.string() + ": " +
        (ext.empty() ? std::string("has no extension") : "cannot write '" + ext + "' files") +
        " (use " + writable_extensions() + ")");
  const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  if (fs::exists(parent, ec)) {
    if (!fs::is_directory(parent, ec))
      throw Error(out.string() + ": '" + parent.string() + "' is not a folder");
    if (::access(parent.c_str(), W_OK) != 0)
      throw Error(out.string() + ": the folder '" + parent.string() + "' is not writable");
    return;
  }
  const bool in_new_session =
      fs::absolute(parent, ec).lexically_normal() == fs::absolute(session, ec).lexically_normal();
  if (!in_new_session)
    throw Error(out.string() + ": the folder '" + parent.string() + "' does not exist");
}

void run_acquire(const AcquireArgs& a) {
  // Everything the command line can get wrong is checked before a device is opened or the
  // session folder is created.
  check_reflectance(a.reflectance);
  if (!a.output.empty()) check_output(a.output, a.session);
  const DeviceUri uri = parse_device_uri(a.device);
  const SessionPaths paths{a.session};
  std::error_code ec;
  if (a.resume && !fs::exists(paths.dir, ec))
    throw Error(a.session + ": the session folder does not exist (nothing to resume)");
  const bool existing = fs::exists(paths.session());
  if (existing && !a.resume)
    throw UsageError(a.session +
                     ": already holds a session; continue it with --resume or pick a new folder");
  // A plan of a kind made for a rig (adaptive:N, sweep:STEP) is made once the rig is known.
  const bool adaptive = plan_needs_rig(a.plan);
  Plan plan;
  if (!a.plan.empty() && !adaptive)
    plan = load_plan(a.plan, a.plan_seed);
  else if (a.plan.empty() && a.resume && !existing)
    throw UsageError(a.session +
                     ": holds no session to resume (no session.json); give --plan to start one");
  else if (a.plan.empty() && !existing)
    throw UsageError("acquire: --plan is required for a new session");
  // A resumed session keeps its own rig; a new one takes it from the device URI.
  const Rig rig = existing ? read_rig(paths.rig()) : rig_for_uri(uri);
  if (adaptive) {
    PlanningOptions popts;
    popts.seed = a.plan_seed;
    plan = make_rig_plan(a.plan, rig, popts).plan;
  }
  if (existing) {
    const SessionContents stored = read_session(a.session);
    if (!stored.device_uri.empty() && stored.device_uri != a.device)
      std::cerr << "gonio: note: the session was started on '" << stored.device_uri
                << "', continuing on '" << a.device << "'\n";
  }

  RigDevices devices = open_rig_devices(uri, rig, a.realtime);
  ProgressReporter progress(
      stderr, a.quiet ? ProgressReporter::Style::Quiet : ProgressReporter::Style::Auto);
  SessionOptions opts;
  opts.dir = a.session;
  opts.resume = a.resume;
  opts.device_uri = a.device;
  opts.calibration.method = parse_calibration_method(a.calibration);
  opts.calibration.reference_reflectance = a.reflectance;
  opts.progress = &progress;
  opts.stop = &StopSignals::requests();
  // Hardware: fsync every record (a reading takes far longer than the sync). The simulation
  // runs thousands of samples a second: group them, at most 200 records or 0.5 s wall apart.
  if (uri.scheme == "sim" && !a.realtime) {
    opts.sync.every_records = 200;
    opts.sync.interval = std::chrono::milliseconds(500);
  }
  // Held until the process has exited, never restored: a second signal that arrives after the
  // session has stopped counts as a request instead of killing the process before it has said
  // how to continue.
  StopSignals::install_for_process();
  SessionResult result;
  try {
    result = run_session(plan, rig, devices, opts);
  } catch (const SessionExists& e) {
    throw UsageError(std::string(e.what()) + "; continue it with --resume or pick a new folder");
  } catch (const PlanMismatch& e) {
    throw UsageError(std::string(e.what()) + "; resume without --plan or with the same plan");
  }
  // Both leave a session that --resume continues.
  if (result.outcome == SessionOutcome::Stopped)
    throw Error(result.message + " (continue with --resume)");
  if (result.outcome == SessionOutcome::Interrupted)
    throw Error(result.message + "; continue with --resume");
  if (a.no_pack) return;
  const fs::path out = a.output.empty() ? fs::path(a.session) / "samples.csv" : fs::path(a.output);
  const PackReport rep = pack_session(a.session, out);
  for (const auto& w : rep.warnings) std::cerr << "gonio: warning: " << w << "\n";
  std::cerr << "packed " << rep.samples << " samples into " << out.string() << "\n";
  print_scale(rep);
}

struct PackArgs {
  std::string session;
  std::string output;
};

void run_pack(const PackArgs& a) {
  const PackReport rep = pack_session(a.session, a.output);
  for (const auto& w : rep.warnings) std::cerr << "gonio: warning: " << w << "\n";
  std::cerr << "packed " << rep.samples << " of " << rep.planned << " planned samples into "
            << a.output << "\n";
  print_scale(rep);
}

}  // namespace

void register_acquisition_commands(CLI::App& app) {
  auto args = std::make_shared<AcquireArgs>();
  CLI::App* acq = app.add_subcommand(
      "acquire", "Run an acquisition session (or continue one with --resume) and pack its samples");
  acq->add_option("--device", args->device,
                  "sim[:material=M,noise=X,seed=N,faults=F,rig=R.json] or usb[:rig=RIG.json]")
      ->required();
  acq->add_option("--plan", args->plan,
                  "plan file or SPEC (see gonio plan); stored in the session");
  acq->add_option("--session", args->session, "session folder")->required();
  acq->add_flag("--resume", args->resume, "continue the session in the folder");
  acq->add_flag("--realtime", args->realtime,
                "pace the simulated rig like hardware instead of on its virtual clock");
  acq->add_option("-o,--output", args->output,
                  "where to pack the samples (default SESSION/samples.csv)");
  acq->add_flag("--no-pack", args->no_pack, "do not pack at the end");
  acq->add_flag("-q,--quiet", args->quiet, "no progress output");
  acq->add_option("--plan-seed", args->plan_seed, "seed for a random plan SPEC");
  acq->add_option("--calibration", args->calibration, "absolute (incident beam) or relative")
      ->check(CLI::IsMember({"absolute", "relative"}));
  acq->add_option("--reflectance", args->reflectance,
                  "reflectance of the diffuse reference (relative calibration), in (0, 1]");
  acq->callback([args] { run_acquire(*args); });

  auto pargs = std::make_shared<PackArgs>();
  CLI::App* pack = app.add_subcommand("pack", "Write the calibrated samples of a session");
  pack->add_option("SESSION", pargs->session, "session folder")->required();
  pack->add_option("-o,--output", pargs->output, "output file (.csv; .exr with the store)")
      ->required();
  pack->callback([pargs] { run_pack(*pargs); });
}

}  // namespace gonio::cli
