// `gonio fit`: fits the Phong model (the dedicated fitter) or any model of the fit layer's family
// (--model; --fix holds parameters) to one or several sample files (several Phong fits run in
// parallel, one per core) and writes FIT.json documents; a table goes to stderr.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>

#include "commands.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/fit/fit.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/store/io.hpp"

using namespace gonio::store;
using namespace gonio::fit;

namespace gonio::cli {
namespace {

struct FitArgs {
  std::vector<std::string> data;
  std::string model = "phong";
  std::string variant = "classic";
  std::string loss = "linear";
  std::string robust;
  double max_theta = 90;
  std::string ns_mode = "shared";
  std::string ns_range;
  std::string output;
  std::string out_dir;
  bool json = false;
  int threads = 0;
  std::vector<std::string> fix;
  bool loss_given = false, max_theta_given = false;
};

// The ka-takes-diffuse hint, under the flag that holds ka.
void warn_ambient(const std::string& path, const std::vector<double>& ka,
                  const std::vector<double>& kd) {
  if (fit::ambient_takes_diffuse(ka, kd))
    std::cerr << "gonio fit: warning: " << path
              << ": the ambient term ka takes what is diffuse reflection (real materials rise "
                 "towards grazing angles and a constant ka mimics that); fit with --fix ka=0 for "
                 "a physically meaningful diffuse colour\n";
}

// Whether the model family's fitter (fit/model_fit.hpp) fits this request: any model but phong,
// and phong with held parameters.
bool uses_model_fitter(const FitArgs& a) {
  return a.model != "phong" || !a.fix.empty();
}

fit::ModelFitOptions model_options_from(const FitArgs& a) {
  fit::ModelFitOptions o;
  o.model = a.model;
  if (a.model == "phong") {
    try {
      o.model =
          parse_phong_variant(a.variant) == PhongVariant::Classic ? "phong" : "phong-normalized";
    } catch (const Error& e) {
      throw UsageError(e.what());
    }
  }
  if (a.loss_given) o.loss = a.loss;
  if (a.max_theta_given) o.max_theta_deg = a.max_theta;
  if (!a.robust.empty() || !a.ns_range.empty() || a.ns_mode != "shared")
    throw UsageError("--robust, --ns-range and --ns apply to the phong fitter without --fix only");
  for (const auto& f : a.fix) o.fixed.push_back(fit::parse_fixed(f));
  o.threads = a.threads;
  o.validate();  // before any file is read
  return o;
}

void run_model_fit(const FitArgs& a) {
  const fit::ModelFitOptions opts = model_options_from(a);
  if (a.data.size() > 1 && a.output.empty() && a.out_dir.empty())
    throw UsageError("several DATA files need -o DIR (or --out-dir DIR)");
  const std::filesystem::path dir = !a.out_dir.empty() ? a.out_dir : a.output;
  nlohmann::json all = nlohmann::json::object();
  for (const auto& path : a.data) {
    const fit::ModelFitResult r = fit::fit_model(read_samples_noting(path), opts);
    std::cerr << path << ":\n" << fit::format_fit_table(r);
    if (r.model.model->name == "phong" || r.model.model->name == "phong-normalized")
      if (std::find_if(opts.fixed.begin(), opts.fixed.end(),
                       [](const fit::FixedParam& f) { return f.name == "ka"; }) == opts.fixed.end())
        warn_ambient(path, r.model.per_channel("ka"), r.model.per_channel("kd"));
    const MaterialDoc doc = fit::to_material(r);
    if (a.data.size() == 1 && a.out_dir.empty()) {
      if (!a.output.empty()) write_material(a.output, doc);
      if (a.output.empty() || a.json) std::cout << to_json(doc).dump(2) << "\n";
      return;
    }
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error(dir.string() + ": cannot create directory: " + ec.message());
    const auto out = dir / (std::filesystem::path(path).stem().string() + ".fit.json");
    write_material(out, doc);
    std::cerr << "  -> " << out.string() << "\n";
    if (a.json) all[path] = to_json(doc);
  }
  if (a.json) std::cout << all.dump(2) << "\n";
}

std::pair<double, double> parse_range(const std::string& text) {
  const auto comma = text.find(',');
  auto number = [&](const std::string& s) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != s.size())
      throw UsageError("--ns-range expects MIN,MAX (two numbers), got '" + text + "'");
    return v;
  };
  if (comma == std::string::npos)
    throw UsageError("--ns-range expects MIN,MAX (two numbers), got '" + text + "'");
  return {number(text.substr(0, comma)), number(text.substr(comma + 1))};
}

FitOptions options_from(const FitArgs& a) {
  FitOptions o;
  try {
    o.variant = parse_phong_variant(a.variant);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  o.loss = a.loss;
  if (!a.robust.empty()) o.robust = parse_robust_loss(a.robust);
  o.max_theta_deg = a.max_theta;
  if (a.ns_mode != "shared" && a.ns_mode != "per-channel")
    throw UsageError("--ns must be shared or per-channel, got '" + a.ns_mode + "'");
  o.shared_ns = a.ns_mode == "shared";
  if (!a.ns_range.empty()) {
    const auto [lo, hi] = parse_range(a.ns_range);
    if (!(lo > 0 && lo <= hi && std::isfinite(hi)))
      throw UsageError("--ns-range needs 0 < MIN <= MAX, got '" + a.ns_range + "'");
    o.ns_min = lo;
    o.ns_max = hi;
  }
  o.threads = a.threads;
  o.print_warnings = false;
  o.validate();  // before any file is read, so a bad option is a usage error whatever the files
  return o;
}

void report(const std::string& path, const FitResult& r) {
  std::cerr << path << ":\n" << format_fit_table(r);
}

void run_fit(const FitArgs& a) {
  if (uses_model_fitter(a)) return run_model_fit(a);
  const FitOptions opts = options_from(a);
  if (a.data.size() == 1 && a.out_dir.empty()) {
    const FitResult r = fit_phong(read_samples_noting(a.data[0]), opts);
    report(a.data[0], r);  // the table ends with the warnings
    warn_ambient(a.data[0], r.model.ka, r.model.kd);
    const MaterialDoc doc = to_material(r);
    if (!a.output.empty()) write_material(a.output, doc);
    if (a.output.empty() || a.json) std::cout << to_json(doc).dump(2) << "\n";
    return;
  }
  // Several files: -o names the output directory.
  const std::filesystem::path dir = !a.out_dir.empty() ? a.out_dir : a.output;
  if (dir.empty()) throw UsageError("several DATA files need -o DIR (or --out-dir DIR)");
  if (!a.out_dir.empty() && !a.output.empty() && a.out_dir != a.output)
    throw UsageError("give either -o or --out-dir for several DATA files, not both");
  std::vector<std::filesystem::path> outputs;
  std::set<std::string> seen;
  for (const auto& d : a.data) {
    const std::string name = std::filesystem::path(d).stem().string() + ".fit.json";
    if (!seen.insert(name).second)
      throw UsageError("two DATA files would both write " + (dir / name).string());
    outputs.push_back(dir / name);
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir.string() + ": cannot create directory: " + ec.message());
  std::vector<std::unique_ptr<FitResult>> results(a.data.size());
  std::vector<std::string> errors(a.data.size());
  std::mutex mu;
  fit_phong_batch(
      a.data.size(), [&](std::size_t i) { return read_samples_noting(a.data[i]); }, opts,
      [&](std::size_t i, FitResult* r, const std::string& err) {
        std::string write_error;
        if (r) {
          try {
            write_material(outputs[i], to_material(*r));
          } catch (const std::exception& e) {
            write_error = e.what();
          }
        }
        std::lock_guard lock(mu);
        if (r) results[i] = std::make_unique<FitResult>(std::move(*r));
        errors[i] = err.empty() ? write_error : err;
      },
      a.threads);
  nlohmann::json all = nlohmann::json::object();
  std::size_t failed = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) {
    if (!errors[i].empty()) {
      ++failed;
      std::cerr << "gonio fit: " << a.data[i] << ": " << errors[i] << "\n";
      continue;
    }
    report(a.data[i], *results[i]);
    warn_ambient(a.data[i], results[i]->model.ka, results[i]->model.kd);
    std::cerr << "  -> " << outputs[i].string() << "\n";
    if (a.json) all[a.data[i]] = to_json(to_material(*results[i]));
  }
  if (a.json) std::cout << all.dump(2) << "\n";
  if (failed > 0)
    throw Error(std::to_string(failed) + " of " + std::to_string(a.data.size()) +
                " file(s) could not be fitted");
}

}  // namespace

void register_fit(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* cmd = app.add_subcommand(
      "fit", "Fit the Phong model, or any model of the family (--model), to sample files");
  cmd->add_option("DATA", args->data, "Sample files (store, CSV, MERL, ALTA)")->required();
  // Models, variants and losses come from their tables (core/models.hpp, fit/fit.hpp).
  std::string variants, losses;
  for (std::string_view v : material_variants("phong"))
    variants += (variants.empty() ? "" : ", ") + std::string(v);
  for (const FitLoss& l : fit_losses())
    losses +=
        (losses.empty() ? "" : "; ") + std::string(l.name) + ": " + std::string(l.description);
  cmd->add_option("--model", args->model,
                  "Model to fit (" + reflectance_model_names() +
                      "; phong without --fix: the dedicated Phong fitter)")
      ->capture_default_str()
      ->check([](const std::string& name) {
        return find_reflectance_model(name)
                   ? std::string()
                   : "unknown model '" + name + "' (known: " + reflectance_model_names() + ")";
      });
  cmd->add_option("--fix", args->fix,
                  "Hold a parameter at a value, NAME=VALUE (repeatable; e.g. ka=0)");
  cmd->add_option("--variant", args->variant, "Variant of the model (" + variants + ")")
      ->capture_default_str();
  cmd->add_option("--loss", args->loss,
                  "Loss, one of " + losses + " (other models: cbrt, the default, or linear)")
      ->capture_default_str();
  cmd->add_option("--robust", args->robust,
                  "Robust loss huber:S or cauchy:S (S in residual units)");
  cmd->add_option("--max-theta", args->max_theta,
                  "Ignore samples with theta_i or theta_o above DEG")
      ->capture_default_str();
  cmd->add_option("--ns", args->ns_mode, "shared or per-channel exponent")->capture_default_str();
  cmd->add_option("--ns-range", args->ns_range, "Bounds of ns as MIN,MAX (default 1,100000)");
  cmd->add_option("-o,--output", args->output,
                  "FIT.json to write (with several DATA files: the output directory)");
  cmd->add_option("--out-dir", args->out_dir, "Output directory, one <stem>.fit.json per DATA");
  cmd->add_flag("--json", args->json, "Also print the result as JSON on stdout");
  cmd->add_option("--threads", args->threads, "Threads (0: all cores)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  cmd->callback([args, cmd] {
    args->loss_given = cmd->count("--loss") > 0;
    args->max_theta_given = cmd->count("--max-theta") > 0;
    run_fit(*args);
  });
}

}  // namespace gonio::cli
