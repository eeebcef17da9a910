// `gonio demo`: the main job end to end on the simulated gonioreflectometer with a built-in
// material: plan, acquire (with progress), pack into the store, fit, export to every renderer
// format, render, plot and report, then a summary of fitted against true parameters.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "commands.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/fit.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/render.hpp"
#include "gonio/output/report.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/material_file.hpp"
#include "gonio/store/rgl.hpp"

using namespace gonio::drivers;
using namespace gonio::store;
using namespace gonio::fit;
using namespace gonio::acquisition;
using namespace gonio::output;

namespace fs = std::filesystem;

namespace gonio::cli {
namespace {

// The measured data itself as RGL .bsdf files beside the other exports (RGB, and spectral for
// pbrt-v4), at a resolution that keeps the demo quick; their fidelity E against the data.
std::vector<fs::path> export_measured_rgl(const fs::path& data_path, const fs::path& dir) {
  const Dataset data = read_dataset(data_path);
  std::vector<fs::path> files;
  for (const bool spectral : {false, true}) {
    store::RglExportOptions o;
    o.resolution = 48;
    o.incident_elevations = 10;
    o.spectral = spectral;
    const fs::path target = dir / (spectral ? "material_spec.bsdf" : "material_rgb.bsdf");
    const store::RglExportReport rep = store::export_rgl(data, target, o);
    std::cerr << "  " << std::left << std::setw(14) << (spectral ? "rgl-spectral" : "rgl")
              << std::right << " " << target.string() << "  [the measured data; fidelity E "
              << rep.error << "]\n";
    files.push_back(target);
  }
  return files;
}

struct DemoArgs {
  std::string out = "demo-out";
  std::string material = "plastic";
  std::string plan = "isogrid:5";
  std::uint64_t seed = 1;
  bool quiet = false;
};

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void step(const std::string& what) {
  std::cerr << "\n== " << what << "\n";
}

// One row of the fitted-against-true table.
std::string compare_row(const std::string& name, double truth, double fitted, double sigma) {
  std::ostringstream os;
  os << "  " << std::left << std::setw(8) << name << std::right << std::setw(12)
     << std::setprecision(5) << truth << std::setw(12) << fitted << "  +/- " << std::setw(10)
     << std::setprecision(3) << sigma;
  const double scale = std::max(std::abs(truth), 1e-3);
  os << std::setw(10) << std::fixed << std::setprecision(2) << 100.0 * (fitted - truth) / scale
     << " %" << std::defaultfloat;
  return os.str();
}

// The file that marks a folder as a demo's output: a later demo may replace what is in such a
// folder, and only there.
constexpr const char* kDemoMarker = ".gonio-demo";

// Whether the session folder `dir` (if any) was acquired by a demo: its device is the demo's
// built-in simulation, "sim:material=...".
bool demo_session(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return true;
  try {
    const nlohmann::json j = read_json_file(dir / "session.json", "session file");
    return j.value("device", std::string()).rfind("sim:material=", 0) == 0;
  } catch (const Error&) {
    return false;
  }
}

// What a demo run writes into its folder: a folder holding nothing else, with a demo's session,
// is a demo's too (one written before the marker existed).
bool only_demo_outputs(const fs::path& out) {
  static const char* const kNames[] = {
      kDemoMarker,   "box-flat.png", "export",      "fit.json",   "measured-vs-fit.png",
      "plan.json",   "plot.png",     "plot.svg",    "render.exr", "render.png",
      "report.html", "samples.csv",  "samples.exr", "session",    "truth.json"};
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(out, ec)) {
    const std::string name = e.path().filename().string();
    if (std::find(std::begin(kNames), std::end(kNames), name) == std::end(kNames)) return false;
  }
  return !ec && demo_session(out / "session");
}

// Makes `out` ready for a run: created when missing; emptied of a previous demo's session when it
// holds one; refused when it holds anything the demo did not write.
void prepare_output_folder(const fs::path& out) {
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw Error("demo: '" + out.string() + "' exists and is not a folder");
  if (fs::is_directory(out, ec) && !fs::exists(out / kDemoMarker, ec) && !only_demo_outputs(out))
    throw Error("demo: '" + out.string() +
                "' holds files that gonio demo did not write; choose another --out or empty it");
  fs::create_directories(out, ec);
  if (ec) throw Error("demo: cannot create the folder '" + out.string() + "': " + ec.message());
  write_output_file(out / kDemoMarker,
                    "Written by gonio demo, which replaces this folder's contents when run again "
                    "with the same --out.\n");
  const fs::path session_dir = out / "session";
  fs::remove_all(session_dir, ec);
  if (ec) throw Error("demo: cannot remove the previous session '" + session_dir.string() + "'");
}

void run_demo(const DemoArgs& a) {
  const auto t_start = Clock::now();
  const fs::path out = a.out;
  prepare_output_folder(out);
  const fs::path session_dir = out / "session";

  // Ground truth: a built-in Phong material seen by the simulated meter.
  const BrdfPtr truth_brdf = load_sim_material(a.material);
  const auto* truth_phong = dynamic_cast<const PhongBrdf*>(truth_brdf.get());
  const MaterialDoc truth_doc =
      truth_phong ? material_from_phong(truth_phong->model(), truth_phong->channels())
                  : MaterialDoc{};
  if (truth_phong) write_material(out / "truth.json", truth_doc);

  step("plan " + a.plan + " on the simulated rig");
  // The default rig with an R, G, B meter, so the colour path runs end to end: the coloured
  // material is measured, fitted and exported per channel.
  Rig rig = default_sim_rig();
  rig.radiometer.channels = rgb_channels();
  PlanningOptions popts;
  popts.seed = a.seed;
  const RigPlan rig_plan = make_rig_plan(a.plan, rig, popts);
  write_plan(out / "plan.json", rig_plan.plan);
  std::cerr << rig_plan.plan.points.size() << " reachable targets, " << rig_plan.unreachable.size()
            << " unreachable\n";

  step("acquire (simulated rig on its virtual clock)");
  SimulationConfig sim;
  sim.material = truth_brdf;
  sim.material_name = a.material;
  sim.seed = a.seed;
  RigDevices devices = make_simulated_rig(rig, sim);
  ProgressReporter progress(
      stderr, a.quiet ? ProgressReporter::Style::Quiet : ProgressReporter::Style::Auto,
      std::chrono::seconds(2));
  SessionOptions sopts;
  sopts.dir = session_dir;
  sopts.device_uri = "sim:material=" + a.material + ",seed=" + std::to_string(a.seed);
  sopts.progress = &progress;
  sopts.sync.every_records = 500;
  sopts.sync.interval = std::chrono::milliseconds(500);
  const SessionResult session = run_session(rig_plan.plan, rig, devices, sopts);
  if (session.outcome != SessionOutcome::Complete)
    throw Error("demo: the acquisition did not complete: " + session.message);

  step("pack into the compact store");
  const fs::path store_path = out / "samples.exr";
  const PackReport packed = pack_session(session_dir, store_path);
  const SampleSet samples = read_samples(store_path);
  write_samples(out / "samples.csv", samples);
  std::cerr << packed.samples << " samples -> " << store_path.string() << " ("
            << fs::file_size(store_path) << " bytes; CSV " << fs::file_size(out / "samples.csv")
            << " bytes)\n";

  step("fit the Phong model with Ceres");
  FitOptions fopts;
  fopts.max_theta_deg = 80;
  const FitResult fit = fit_phong(samples, fopts);
  const MaterialDoc fit_doc = to_material(fit);
  write_material(out / "fit.json", fit_doc);
  std::cerr << format_fit_table(fit);

  step("export to renderers: each renderer's model fitted to the measured samples");
  const fs::path export_dir = out / "export";
  fs::create_directories(export_dir);
  for (const output::ExportFormat f : output::kAllExportFormats) {
    output::ExportOptions eo;
    const fs::path target = export_dir / output::default_file_name(f);
    if (f == output::ExportFormat::Mtl) eo.obj = export_dir / "sphere.obj";
    // Every renderer's own model fitted to the measured samples (their colour, E recorded); the
    // MERL table tabulates the fit.
    const output::ExportReport rep =
        f == output::ExportFormat::Merl
            ? output::export_material(fit_doc, f, target, eo)
            : output::export_data(samples, store_path.filename().string(), f, target, eo);
    std::cerr << "  " << std::left << std::setw(14) << output::to_string(f) << std::right;
    for (const auto& file : rep.files) std::cerr << " " << file.string();
    if (rep.conversion) std::cerr << "  [" << rep.conversion->summary() << "]";
    std::cerr << "\n";
  }
  const std::vector<fs::path> rgl_files = export_measured_rgl(store_path, export_dir);

  step("render, plot and report");
  const BrdfPtr fitted = make_brdf(fit_doc);
  const BrdfPtr measured = open_material(store_path);
  output::RenderOptions ropts;
  ropts.width = ropts.height = 384;
  const output::Mesh sphere = output::make_uv_sphere();
  output::write_image(out / "render.png", output::render_image(sphere, *fitted, ropts));
  output::write_image(out / "render.exr", output::render_image(sphere, *fitted, ropts));
  output::write_image(out / "measured-vs-fit.png",
                      output::render_side_by_side(sphere, {measured, fitted}, ropts));
  ropts.shading = output::Shading::Flat;
  output::write_image(out / "box-flat.png",
                      output::render_image(output::make_box(), *fitted, ropts));
  output::write_plot(out / "plot.svg", samples, fitted.get());
  bool have_png_plot = true;
  try {
    output::write_plot(out / "plot.png", samples, fitted.get());
  } catch (const Error& e) {
    have_png_plot = false;
    std::cerr << "gonio: note: no PNG plot (" << e.what() << "); the SVG is there\n";
  }
  output::ReportInputs rin;
  rin.title = "gonio demo: " + a.material;
  rin.data_name = store_path.string();
  rin.data = samples;
  rin.fit = fit_doc;
  rin.measured = measured;
  rin.session = output::session_facts(session_dir);
  for (const fs::path& f : rgl_files)
    rin.session["export " + f.filename().string()] = (fs::path("export") / f.filename()).string();
  output::write_report(out / "report.html", rin);

  step("fitted against true parameters");
  if (truth_phong) {
    const PhongModel& t = truth_phong->model();
    const PhongModel& m = fit.model;
    std::cout << "material '" << a.material << "' (" << to_string(t.variant) << " Phong), "
              << fit.info.samples << " samples used of " << samples.size() << "\n";
    std::cout << "  param          true      fitted      stddev        error\n";
    const auto& truth_channels = truth_phong->channels();
    for (std::size_t c = 0; c < m.channels(); ++c) {
      std::string ch = c < fit.channels.size() ? fit.channels[c].name : std::to_string(c);
      // The meter's channel sees the truth channel nearest in wavelength (532 nm: G).
      std::size_t tc = std::min(c, truth_channels.size() - 1);
      if (c < fit.channels.size() && fit.channels[c].wavelength_nm) {
        double best = -1;
        for (std::size_t k = 0; k < truth_channels.size(); ++k) {
          if (!truth_channels[k].wavelength_nm) continue;
          const double d =
              std::abs(*truth_channels[k].wavelength_nm - *fit.channels[c].wavelength_nm);
          if (best < 0 || d < best) {
            best = d;
            tc = k;
          }
        }
      }
      if (truth_channels[tc].name != ch) ch += " vs " + truth_channels[tc].name;
      std::cout << compare_row("ka[" + ch + "]", t.ka[tc], m.ka[c], fit.stddev_ka(c)) << "\n";
      std::cout << compare_row("kd[" + ch + "]", t.kd[tc], m.kd[c], fit.stddev_kd(c)) << "\n";
      std::cout << compare_row("ks[" + ch + "]", t.ks[tc], m.ks[c], fit.stddev_ks(c)) << "\n";
    }
    std::cout << compare_row("ns", t.ns_of(0), m.ns_of(0), fit.stddev_ns(0)) << "\n";
  }
  std::cout << "acquisition: " << session.summary.measured << " samples, " << session.summary.faults
            << " faults, rig time " << std::fixed << std::setprecision(1)
            << session.summary.rig_seconds / 3600.0 << " h (simulated in "
            << session.summary.wall_seconds << " s)\n"
            << std::defaultfloat;
  std::cout << "files in " << out.string() << ":\n"
            << "  session/        the acquisition session (plan, rig, calibration, journal, log)\n"
            << "  samples.exr     the compact store;  samples.csv  the same samples as CSV\n"
            << "  fit.json        the fitted Phong material;  truth.json  the ground truth\n"
            << "  export/         mtl+obj, mitsuba, mitsuba3, pbrt, gltf, brdf-explorer, merl;\n"
            << "                  material_rgb.bsdf, material_spec.bsdf (RGL: the measured data)\n"
            << "  render.png/.exr, measured-vs-fit.png, box-flat.png   preview renders\n"
            << "  plot.svg" << (have_png_plot ? ", plot.png" : "")
            << "   polar slices, measured against fitted\n"
            << "  report.html     everything on one page (opens offline)\n";
  std::cout << "demo finished in " << std::fixed << std::setprecision(1) << seconds_since(t_start)
            << " s\n";
}

}  // namespace

void register_demo(CLI::App& app) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand(
      "demo",
      "The main job on the simulated gonioreflectometer: plan, acquire, pack, fit, export, "
      "render, plot, report");
  demo->add_option("--out", args->out, "output folder (default demo-out)");
  demo->add_option("--material", args->material, "built-in material: plastic, glossy or matte");
  demo->add_option("--plan", args->plan, "plan SPEC (default isogrid:5)");
  demo->add_option("--seed", args->seed, "simulation seed")->check(whole_number());
  demo->add_flag("-q,--quiet", args->quiet, "no progress bar");
  demo->callback([args] { run_demo(*args); });
}

}  // namespace gonio::cli
