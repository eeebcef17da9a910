// gonio.acquire: runs (or with resume=True continues) an acquisition session as `gonio acquire`
// does (src/cli/cmd_acquire.cpp), with the GIL released while it measures. Called from the main
// thread it handles SIGINT / SIGTERM as the CLI does while the session runs (StopSignals: the first
// stops after the current sample, also during homing and calibration) and then raises
// KeyboardInterrupt. After each recorded sample the module takes the GIL back briefly to call
// progress(done, total); an exception from the callback stops the session the same way and
// propagates. Either way the session is left resumable.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <set>

#include "common.hpp"
#include "gonio/acquisition/device_uri.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/rig_devices.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/stop_signals.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/drivers/devices.hpp"
#include "gonio/store/io.hpp"

namespace gonio::python {

namespace {

namespace fs = std::filesystem;

py::dict summary_dict(const SessionSummary& s) {
  py::dict d;
  d["outcome"] = s.outcome;
  d["planned"] = s.planned;
  d["measured"] = s.measured;
  d["unreachable"] = s.unreachable;
  d["measured_this_run"] = s.measured_this_run;
  d["faults"] = s.faults;
  d["retries"] = s.retries;
  d["reopens"] = s.reopens;
  d["range_changes"] = s.range_changes;
  d["wall_seconds"] = s.wall_seconds;
  d["rig_seconds"] = s.rig_seconds;
  d["setup_rig_seconds"] = s.setup_rig_seconds;
  d["theta_i_max_deg"] = s.theta_i_max_deg;
  d["theta_o_max_deg"] = s.theta_o_max_deg;
  return d;
}

py::dict acquire(const std::string& device, const std::optional<std::string>& plan_spec,
                 const fs::path& session, bool resume, const py::object& progress,
                 const std::optional<fs::path>& output, bool pack, std::uint64_t plan_seed,
                 bool realtime, const std::string& calibration, double reflectance) {
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw BadArgument("progress must be a callable progress(done, total) or None");
  if (!(std::isfinite(reflectance) && reflectance > 0 && reflectance <= 1))
    throw BadArgument("reflectance must be a number in (0, 1], got " + std::to_string(reflectance));
  if (output) {
    const SampleFormatInfo* format = format_for_extension(lower_extension(*output));
    if (!format || !format->write)
      throw BadArgument("output " + output->string() + ": cannot write that kind of file (use " +
                        writable_extensions() + ")");
  }
  const DeviceUri uri = parse_device_uri(device);
  const SessionPaths paths{session};
  std::error_code ec;
  if (resume && !fs::exists(paths.dir, ec)) throw MissingFile(paths.dir);
  const bool existing = fs::exists(paths.session());
  if (existing && !resume)
    throw BadArgument(
        session.string() +
        ": already holds a session; continue it with resume=True or pick a new folder");
  const std::string spec = plan_spec.value_or("");
  const bool adaptive = !spec.empty() && plan_needs_rig(spec);
  Plan plan;
  if (!spec.empty() && !adaptive)
    plan = load_plan(spec, plan_seed);
  else if (spec.empty() && !existing)
    throw BadArgument(resume ? session.string() +
                                   ": holds no session to resume (no session.json); give a plan"
                             : std::string("plan is required for a new session"));
  const Rig rig = existing ? read_rig(paths.rig()) : rig_for_uri(uri);
  if (adaptive) {
    PlanningOptions popts;
    popts.seed = plan_seed;
    plan = make_rig_plan(spec, rig, popts).plan;
  }
  // What the journal already holds (a resumed session) and what the plan asks for.
  std::size_t done_before = 0, total = plan.points.size();
  if (existing) {
    const SessionContents stored = read_session(session);
    std::set<std::uint64_t> indices;
    for (const auto& r : stored.journal.records) indices.insert(r.index);
    done_before = indices.size();
    total = stored.plan.points.size();
  }

  RigDevices devices = open_rig_devices(uri, rig, realtime);
  // From the main thread SIGINT and SIGTERM are handled as the CLI handles them (StopSignals),
  // from the homing and calibration on; another thread leaves the process's handlers alone and
  // stops on the callback's exceptions only.
  const py::module_ threading = py::module_::import("threading");
  const bool main_thread = threading.attr("current_thread")().is(threading.attr("main_thread")());
  std::atomic<int> stop{0};
  std::optional<py::error_already_set> raised;
  SessionOptions opts;
  opts.dir = session;
  opts.resume = resume;
  opts.device_uri = device;
  opts.calibration.method = parse_calibration_method(calibration);
  opts.calibration.reference_reflectance = reflectance;
  opts.stop = main_thread ? &StopSignals::requests() : &stop;
  if (uri.scheme == "sim" && !realtime) {
    opts.sync.every_records = 200;
    opts.sync.interval = std::chrono::milliseconds(500);
  }
  opts.after_record = [&](std::size_t records_this_run) {
    if (raised) return;
    py::gil_scoped_acquire locked;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (!progress.is_none()) progress(done_before + records_this_run, total);
    } catch (py::error_already_set& e) {
      raised.emplace(std::move(e));
      // Finish the current sample (already recorded) and stop, as a first SIGINT does.
      if (main_thread)
        std::raise(SIGINT);
      else
        stop.store(1);
    }
  };
  SessionResult result;
  int signals_received = 0;
  {
    py::gil_scoped_release unlocked;
    std::optional<StopSignals> signals;
    if (main_thread) signals.emplace();
    result = run_session(plan, rig, devices, opts);
    if (main_thread) signals_received = StopSignals::requests().load();
  }
  if (raised) {
    py::error_already_set error = std::move(*raised);
    raised.reset();
    throw error;
  }
  if (signals_received > 0) {
    // Ctrl-C (or SIGTERM): the session stopped and can be resumed.
    const std::string why = result.message.empty() ? std::string("stopped") : result.message;
    PyErr_SetString(PyExc_KeyboardInterrupt, (why + "; continue with resume=True").c_str());
    throw py::error_already_set();
  }
  py::dict out = summary_dict(result.summary);
  if (result.outcome == SessionOutcome::Stopped)
    throw DeviceError(DeviceError::Kind::Other, result.message + " (continue with resume=True)");
  if (result.outcome == SessionOutcome::Interrupted)
    throw gonio::Error(result.message + "; continue with resume=True");
  if (!progress.is_none()) progress(result.summary.measured, total - result.summary.unreachable);
  if (pack) {
    const fs::path target = output ? *output : session / "samples.csv";
    PackReport rep;
    {
      py::gil_scoped_release unlocked;
      rep = pack_session(session, target);
    }
    out["packed"] = rep.samples;
    out["output"] = target.string();
    out["warnings"] = rep.warnings;
    out["scale_rel_sigma"] = rep.scale_rel_sigma;
  }
  return out;
}

}  // namespace

void bind_acquisition(py::module_& m) {
  m.def("acquire", &acquire, py::arg("device"), py::arg("plan"), py::arg("session"),
        py::arg("resume") = false, py::arg("progress") = py::none(), py::arg("output") = py::none(),
        py::arg("pack") = true, py::arg("plan_seed") = 0, py::arg("realtime") = false,
        py::arg("calibration") = "absolute", py::arg("reflectance") = 0.99,
        "Runs an acquisition session in the folder `session` as gonio acquire does and returns "
        "its summary (a dict; with pack=True also 'packed' and 'output', the samples written to "
        "output or SESSION/samples.csv). device: 'sim[:material=M,noise=X,seed=N,faults=F,...]' "
        "or 'usb:rig=RIG.json'; plan: a SPEC or plan file (None to resume). progress(done, "
        "total) is called as samples land. Ctrl-C (KeyboardInterrupt), or an exception raised "
        "by progress, stops the session after the current sample and propagates; "
        "resume=True continues it. A device failure raises gonio.DeviceError. Releases the GIL "
        "while it measures.");
}

}  // namespace gonio::python
