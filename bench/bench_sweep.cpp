// Sweep acquisition against stop-and-go on the default simulated rig (virtual clock, the full
// protocol stack): the rig time of sweep:STEP (the planner's family) and of the arm's sweeps
// against that of isogrid:STEP (goal: at most a third), and the Phong parameters fitted from the
// data of each, for the plastic (ns 60) and glossy (ns 300) materials (goal: within 0.5% of the
// stop-and-go fit). The estimates of every family and the coverage of both plans against the
// isogrid's are printed too.
//
//   bench_sweep [STEP]     (default: 5)
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "gonio/acquisition/coverage.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/fit/fit.hpp"

using namespace gonio::drivers;
using namespace gonio::fit;
using namespace gonio::acquisition;

namespace {

namespace fs = std::filesystem;
using namespace gonio;

struct Run {
  double rig_s = 0, setup_s = 0, wall_s = 0;
  std::size_t samples = 0;
  PhongModel model;
};

Run acquire_and_fit(const Plan& plan, const Rig& rig, const std::string& material,
                    const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("gonio_bench_sweep_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  SimulationConfig sim;
  sim.material = load_sim_material(material);
  sim.material_name = material;
  sim.seed = 1;
  RigDevices dev = make_simulated_rig(rig, sim);
  SessionOptions opts;
  opts.dir = dir;
  opts.device_uri = "sim";
  opts.sync.every_records = 1000;
  opts.sync.interval = std::chrono::milliseconds(500);
  const auto t0 = std::chrono::steady_clock::now();
  const SessionResult r = run_session(plan, rig, dev, opts);
  Run out;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (r.outcome != SessionOutcome::Complete)
    throw Error("session " + name + " did not complete: " + r.message);
  out.rig_s = r.summary.rig_seconds;
  out.setup_s = r.summary.setup_rig_seconds;
  const SampleSet data = pack_session(dir);
  out.samples = data.size();
  FitOptions fo;
  fo.print_warnings = false;
  out.model = fit_phong(data, fo).model;
  fs::remove_all(dir);
  return out;
}

double rel(double a, double b) {
  return b != 0 ? (a - b) / b : a - b;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const double step = argc > 1 ? std::atof(argv[1]) : 5.0;
    if (!(step > 0)) {
      std::fprintf(stderr, "usage: bench_sweep [STEP]\n");
      return 2;
    }
    char spec[64];
    const Rig rig = default_sim_rig();
    std::snprintf(spec, sizeof spec, "isogrid:%g", step);
    const RigPlan grid = make_rig_plan(spec, rig);
    // The planner's choice (the family with the shortest estimate) and the arm's sweeps.
    std::snprintf(spec, sizeof spec, "sweep:%g", step);
    const RigPlan sweep = make_rig_plan(spec, rig);
    std::snprintf(spec, sizeof spec, "sweep:%g,axis=delta", step);
    const RigPlan arm = make_rig_plan(spec, rig);
    const std::string chosen = sweep.plan.extra.at("sweep_axis").get<std::string>();
    std::printf("sweep acquisition against stop-and-go, default simulated rig, virtual clock\n");
    std::printf(
        "  plans                   isogrid:%g %zu points; sweep:%g (%s) %zu readings in %zu "
        "sweeps; sweep:%g,axis=delta %zu readings in %zu sweeps\n",
        step, grid.plan.points.size(), step, chosen.c_str(), sweep.plan.points.size(),
        sweep.plan.extra.at("sweeps").size(), step, arm.plan.points.size(),
        arm.plan.extra.at("sweeps").size());
    std::printf("  estimates               stop-and-go %s\n",
                format_duration(grid.estimate.total_s()).c_str());
    const auto& families = sweep.plan.extra.at("sweep_coverage").at("families");
    for (const auto& [axis, total] : sweep.plan.extra.at("sweep_axis_estimates_s").items())
      std::printf("                          sweeps of %-5s %s (ratio %.3f)%s\n", axis.c_str(),
                  format_duration(total.get<double>()).c_str(),
                  total.get<double>() / grid.estimate.total_s(),
                  axis == chosen ? "  <- the planner's choice"
                  : !families.at(axis).value("checked", true)
                      ? "  (as designed: slower, not checked)"
                      : "");
    // The coverage each sweep plan records against the isogrid's (docs/sessions.md, "Sweeps").
    for (const RigPlan* p : {&sweep, &arm}) {
      const auto& c = p->plan.extra.at("sweep_coverage");
      std::printf(
          "  coverage  %-13s worst %.2f deg, 99.9%% %.2f deg (tightened %d times; %s) against "
          "%s's %.2f, %.2f\n",
          p->plan.extra.at("sweep_axis").get<std::string>().c_str(),
          c.at("worst_deg").get<double>(), c.at("p999_deg").get<double>(),
          c.at("tightening").get<int>(), c.at("covers").get<bool>() ? "covers" : "does NOT cover",
          c.at("isogrid").at("spec").get<std::string>().c_str(),
          c.at("isogrid").at("worst_deg").get<double>(),
          c.at("isogrid").at("p999_deg").get<double>());
    }
    // What the planner's coverage check costs on one thread (docs/sessions.md, "Sweeps"):
    // drawing the random geometries, measuring a plan (k-d tree and searches) and checking it
    // against the isogrid's figures, for the plan chosen at STEP and at STEP / 2.
    for (const double s : {step, step / 2}) {
      std::snprintf(spec, sizeof spec, "sweep:%g", s);
      const RigPlan p = s == step ? sweep : make_rig_plan(spec, rig);
      const auto& c = p.plan.extra.at("sweep_coverage");
      CoverageOptions co;
      co.max_theta_deg = c.at("max_theta_deg").get<double>();
      auto seconds = [](auto&& f) {
        const auto t0 = std::chrono::steady_clock::now();
        f();
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      };
      std::vector<DirectionPair> samples;
      const double t_samples = seconds([&] { samples = coverage_samples(rig, co); });
      Coverage m;
      const double t_measure = seconds([&] { m = measure_coverage(p.plan.points, samples); });
      bool ok = false;
      const double t_check = seconds([&] {
        ok = covers_within(p.plan.points, samples, c.at("isogrid").at("worst_deg").get<double>(),
                           c.at("isogrid").at("p999_deg").get<double>());
      });
      std::printf(
          "  coverage check of %-9s %zu readings, one thread: geometries %.3f s, measure %.3f s, "
          "check %.3f s (%s)\n",
          spec, p.plan.points.size(), t_samples, t_measure, t_check, ok ? "covers" : "NOT");
    }
    bool time_met = true, fit_met = true;
    double worst = 0;
    for (const std::string material : {"plastic", "glossy"}) {
      const Run sg = acquire_and_fit(grid.plan, rig, material, "grid_" + material);
      const double t_sg = sg.rig_s - sg.setup_s;
      std::printf("%s\n", material.c_str());
      std::printf("  stop-and-go rig time    %s for %zu samples (wall %.1f s)\n",
                  format_duration(t_sg).c_str(), sg.samples, sg.wall_s);
      const PhongModel& a = sg.model;
      for (std::size_t c = 0; c < a.channels(); ++c)
        std::printf("  stop-and-go fit         kd %.5f  ks %.5f  ns %.2f\n", a.kd[c], a.ks[c],
                    a.ns_of(c));
      for (const RigPlan* p : {&sweep, &arm}) {
        const std::string axis = p->plan.extra.at("sweep_axis").get<std::string>();
        const bool goal = p == &sweep;  // the goals are the planner's sweep:STEP's
        const Run sw = acquire_and_fit(p->plan, rig, material, "sweep_" + axis + "_" + material);
        const double t_sw = sw.rig_s - sw.setup_s;
        std::printf("  %-22s  %s for %zu samples (wall %.1f s)\n", ("sweeps of " + axis).c_str(),
                    format_duration(t_sw).c_str(), sw.samples, sw.wall_s);
        const double ratio = t_sw / t_sg;
        std::printf(
            "  ratio                   %.3f%s\n", ratio,
            goal ? (ratio <= 1.0 / 3.0 ? " (goal <= 0.333: met)" : " (goal <= 0.333: NOT met)")
                 : "");
        if (goal) time_met = time_met && ratio <= 1.0 / 3.0;
        const PhongModel& b = sw.model;
        for (std::size_t c = 0; c < a.channels(); ++c) {
          const double dkd = rel(b.kd[c], a.kd[c]), dks = rel(b.ks[c], a.ks[c]);
          const double dns = rel(b.ns_of(c), a.ns_of(c));
          std::printf("  fit                     kd %.5f  ks %.5f  ns %.2f\n", b.kd[c], b.ks[c],
                      b.ns_of(c));
          std::printf("  difference              kd %+.3f%%  ks %+.3f%%  ns %+.3f%%\n", 100 * dkd,
                      100 * dks, 100 * dns);
          const double m = std::max({std::abs(dkd), std::abs(dks), std::abs(dns)});
          std::printf("  within 0.5%%             %s\n", m <= 0.005 ? "yes" : "NO");
          if (goal) {
            worst = std::max(worst, m);
            fit_met = fit_met && m <= 0.005;
          }
        }
      }
    }
    std::printf(
        "sweep:%g: rig time goal (<= 1/3 of stop-and-go) %s; fit goal (<= 0.5%%, worst "
        "%.3f%%) %s\n",
        step, time_met ? "met" : "NOT met", 100 * worst, fit_met ? "met" : "NOT met");
    return 0;
  } catch (const gonio::Error& e) {
    std::fprintf(stderr, "bench_sweep: %s\n", e.what());
    return 1;
  }
}
