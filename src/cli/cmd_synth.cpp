// `gonio synth`: samples from an analytic or tabulated material (no device simulation), written to
// a sample file whose format follows the output extension.
#include <iostream>

#include "commands.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/core/synth.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/material_file.hpp"

using namespace gonio::store;
using namespace gonio::acquisition;

namespace gonio::cli {

namespace {

struct SynthArgs {
  std::string material, plan, output;
  double noise = 0;
  double floor = -1;  // < 0: the default floor
  std::uint64_t seed = 0;
};

void run_synth(const SynthArgs& a) {
  const BrdfPtr brdf = open_material(a.material);
  // Adaptive plans are designed for a rig: the simulated one's, whose geometry synth imitates.
  PlanningOptions popts;
  popts.seed = a.seed;
  const Plan plan = load_plan_for_rig(a.plan, default_sim_rig(), popts);
  if (plan.points.empty()) throw Error("plan '" + a.plan + "' has no points");
  SynthOptions opts;
  opts.noise = a.noise;
  if (a.floor >= 0) opts.floor = a.floor;
  opts.seed = a.seed;
  const SampleSet samples = synthesize(*brdf, plan.points, opts);
  WriteOptions wopts;
  std::vector<std::string> notes;
  wopts.notes = &notes;
  write_samples(a.output, samples, wopts);
  for (const auto& n : notes) std::cerr << "gonio synth: note: " << n << "\n";
  std::cerr << "gonio synth: wrote " << samples.size() << " samples of " << brdf->name() << " ("
            << samples.channel_count() << " channel(s)) to " << a.output << "\n";
}

}  // namespace

void register_synth(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  CLI::App* cmd = app.add_subcommand("synth", "samples from a model, without device simulation");
  cmd->add_option("--material", args->material,
                  "material JSON (" + material_model_names() + "), MERL .binary or store file")
      ->required();
  cmd->add_option("--plan", args->plan, "plan file or SPEC (" + plan_kind_grammars() + ")")
      ->required();
  cmd->add_option("-o,--output", args->output, "output sample file (.csv, ...)")->required();
  cmd->add_option("--noise", args->noise,
                  "relative Gaussian noise REL; sigma = sqrt((REL f_r)^2 + floor^2)")
      ->check(finite_in(0, 1e6, "a finite number >= 0"));
  cmd->add_option("--floor", args->floor, "additive noise floor in 1/sr (default 0.01 * REL)")
      ->check(finite_in(0, 1e30, "a finite number >= 0"));
  cmd->add_option("--seed", args->seed, "seed of the noise and of random plans (default 0)")
      ->check(whole_number());
  cmd->callback([args] { run_synth(*args); });
}

}  // namespace gonio::cli
