// `gonio plan SPEC -o PLAN.json [--estimate] [--rig RIG.json]`: makes a scan plan for a rig
// (reachable targets in the order that takes the least rig time), reports unreachable targets
// and, with --estimate, prints the predicted acquisition time (and a sweep plan's coverage beside
// its isogrid's).
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "commands.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::store;
using namespace gonio::acquisition;

namespace gonio::cli {

namespace {

struct PlanArgs {
  std::string spec;
  std::string output;
  std::string rig_path;
  bool estimate = false;
  bool keep_order = false;
  bool exact = false;
  bool json = false;
  std::uint64_t seed = 0;
};

void run_plan(const PlanArgs& a) {
  const Rig rig = a.rig_path.empty() ? default_sim_rig() : read_rig(a.rig_path);
  PlanningOptions opts;
  opts.seed = a.seed;
  opts.optimise_order = !a.keep_order;
  if (a.exact) opts.isotropic = false;
  const RigPlan rp = make_rig_plan(a.spec, rig, opts);
  if (!rp.unreachable.empty()) std::cerr << format_unreachable(rp.unreachable);
  if (rp.plan.points.empty())
    throw Error("plan '" + a.spec + "': no target is reachable on rig '" + rig.name + "'");
  // A sweep plan that does not cover as its isogrid does (an axis= that cannot): said, not
  // refused.
  const auto coverage = rp.plan.extra.find("sweep_coverage");
  auto figures = [](const nlohmann::json& c) {
    char text[96];
    std::snprintf(text, sizeof text, "worst %.2f deg, 99.9%% %.2f deg", c.value("worst_deg", 0.0),
                  c.value("p999_deg", 0.0));
    return std::string(text);
  };
  const nlohmann::json grid = coverage != rp.plan.extra.end()
                                  ? coverage->value("isogrid", nlohmann::json::object())
                                  : nlohmann::json::object();
  if (coverage != rp.plan.extra.end() && !coverage->value("covers", true))
    std::cerr << "warning: plan '" << a.spec << "' does not cover the directions of "
              << grid.value("spec", std::string()) << ": " << figures(*coverage) << " against its "
              << figures(grid) << "\n";
  write_plan(a.output, rp.plan);
  std::cerr << "wrote " << a.output << ": " << rp.plan.points.size() << " points ("
            << rp.unreachable.size()
            << " unreachable), order: " << rp.plan.extra.value("order", std::string()) << "\n";
  if (a.estimate || a.json) {  // --json asks for the estimate as JSON
    if (a.json) {
      nlohmann::json j = to_json(rp.estimate);
      j["rig"] = rig.name;
      j["generated_order_total_s"] = rp.generated_estimate.total_s();
      j["unreachable"] = rp.unreachable.size();
      if (coverage != rp.plan.extra.end()) j["sweep_coverage"] = *coverage;
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << format_estimate(rp.estimate, rig);
      std::cout << "  (in the order generated: " << format_duration(rp.generated_estimate.total_s())
                << ")\n";
      // A sweep plan whose moving axis the planner chose: the candidates it compared.
      if (const auto c = rp.plan.extra.find("sweep_axis_estimates_s"); c != rp.plan.extra.end()) {
        std::cout << "  sweeps of " << rp.plan.extra.value("sweep_axis", std::string())
                  << ", the fastest that covers of:";
        for (const auto& [axis, total] : c->items()) {
          std::cout << " " << axis << " " << format_duration(total.get<double>());
          if (coverage != rp.plan.extra.end()) {
            const nlohmann::json f = coverage->value("families", nlohmann::json::object())
                                         .value(axis, nlohmann::json::object());
            if (!f.value("checked", true))
              std::cout << " (slower as designed: not checked)";
            else if (f.contains("stopped"))
              std::cout << " (does not cover; slower than that when tightened)";
            else if (!f.value("covers", false))
              std::cout << " (does not cover)";
          }
        }
        std::cout << "\n";
      }
      if (coverage != rp.plan.extra.end())
        std::cout << "  coverage: " << figures(*coverage) << " ("
                  << (coverage->value("covers", false) ? "covers" : "does NOT cover")
                  << ") against " << grid.value("spec", std::string()) << "'s " << figures(grid)
                  << "\n";
    }
  }
}

}  // namespace

void register_plan_command(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  CLI::App* cmd =
      app.add_subcommand("plan", "Make a scan plan for a rig: " + plan_kind_grammars() +
                                     " (options after commas); a plan file is re-planned");
  cmd->footer("Plan kinds:\n" + plan_kinds_help());
  cmd->add_option("SPEC", args->spec, "plan SPEC or plan file")->required();
  cmd->add_option("-o,--output", args->output, "plan file to write (JSON)")->required();
  cmd->add_option("--rig", args->rig_path, "rig file (default: the simulated rig)");
  cmd->add_flag("--estimate", args->estimate,
                "print the predicted acquisition time (motion, settle, integration)");
  cmd->add_flag("--keep-order", args->keep_order, "keep the order the plan is generated in");
  cmd->add_flag("--exact", args->exact,
                "keep the requested 4D geometries of an isogrid plan (default: rotate about the "
                "normal and hold phi, which an isotropic material allows)");
  cmd->add_option("--seed", args->seed, "seed for random and adaptive plans")
      ->check(whole_number());
  cmd->add_flag("--json", args->json,
                "print the estimate as one JSON document (implies --estimate)");
  cmd->callback([args] { run_plan(*args); });
}

}  // namespace gonio::cli
