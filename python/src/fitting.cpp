// gonio.fit, gonio.FitResult, gonio.Material and gonio.synth: the fit with the options and
// defaults of `gonio fit` (checked as src/cli/cmd_fit.cpp checks them, then by
// FitOptions::validate), its FIT.json document, materials evaluated on NumPy directions, and
// samples synthesised from a material as `gonio synth` makes them.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <type_traits>

#include "common.hpp"
#include "gonio/acquisition/planning.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/models.hpp"
#include "gonio/core/plan.hpp"
#include "gonio/core/synth.hpp"
#include "gonio/fit/model_fit.hpp"
#include "gonio/store/material_file.hpp"

using namespace gonio::store;
using namespace gonio::fit;
using namespace gonio::acquisition;

namespace gonio::python {

namespace {

namespace fs = std::filesystem;

bool is_path(const py::handle& h) {
  return py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__");
}

// Whether the model family's fitter takes the request, as `gonio fit` decides (cmd_fit.cpp): any
// model but phong, and phong with held parameters.
bool uses_model_fitter(const std::string& model, const py::object& fix) {
  return model != "phong" || (!fix.is_none() && py::len(fix) > 0);
}

// The options of `gonio fit` for the Phong fitter from the keyword arguments, refused in the
// library's words.
FitOptions fit_options(const std::string& variant, const std::optional<std::string>& loss,
                       const std::optional<std::string>& robust, std::optional<double> max_theta,
                       const std::string& ns,
                       const std::optional<std::pair<double, double>>& ns_range, int threads) {
  FitOptions o;
  try {
    o.variant = parse_phong_variant(variant);
  } catch (const gonio::InvalidOption&) {
    throw;
  } catch (const gonio::Error& e) {
    throw BadArgument(e.what());
  }
  if (loss) o.loss = *loss;
  if (robust && !robust->empty()) o.robust = parse_robust_loss(*robust);
  if (max_theta) o.max_theta_deg = *max_theta;
  if (ns != "shared" && ns != "per-channel")
    throw BadArgument("ns must be shared or per-channel, got '" + ns + "'");
  o.shared_ns = ns == "shared";
  if (ns_range) {
    const auto [lo, hi] = *ns_range;
    if (!(lo > 0 && lo <= hi && std::isfinite(hi)))
      throw BadArgument("ns_range needs 0 < MIN <= MAX");
    o.ns_min = lo;
    o.ns_max = hi;
  }
  if (threads < 0 || threads > 1024) throw BadArgument("threads must be in [0, 1024]");
  o.threads = threads;
  o.print_warnings = false;
  o.validate();
  return o;
}

// The options of `gonio fit --model NAME [--fix NAME=VALUE]` (cmd_fit.cpp's model_options_from):
// the model's own defaults unless loss or max_theta is given.
ModelFitOptions model_fit_options(const std::string& model, const std::string& variant,
                                  const std::optional<std::string>& loss,
                                  const std::optional<std::string>& robust,
                                  std::optional<double> max_theta, const std::string& ns,
                                  const py::object& fix,
                                  const std::optional<std::pair<double, double>>& ns_range,
                                  int threads) {
  ModelFitOptions o;
  o.model = model;
  if (model == "phong") {
    try {
      o.model =
          parse_phong_variant(variant) == PhongVariant::Classic ? "phong" : "phong-normalized";
    } catch (const gonio::Error& e) {
      throw BadArgument(e.what());
    }
  }
  if (loss) o.loss = *loss;
  if (max_theta) o.max_theta_deg = *max_theta;
  if ((robust && !robust->empty()) || ns_range || ns != "shared")
    throw BadArgument("robust, ns_range and ns apply to the phong fitter without fix only");
  if (!fix.is_none()) {
    if (!py::isinstance<py::dict>(fix)) throw BadArgument("fix must be a dict name -> value");
    for (const auto& [name, value] : py::reinterpret_borrow<py::dict>(fix)) {
      if (!py::isinstance<py::str>(name)) throw BadArgument("fix: names must be strings");
      o.fixed.push_back({name.cast<std::string>(), value.cast<double>()});
    }
  }
  if (threads < 0 || threads > 1024) throw BadArgument("threads must be in [0, 1024]");
  o.threads = threads;
  o.validate();
  return o;
}

// FitResult (the Phong fitter) or ModelFitResult (the model family): both have these fields.
template <class Result>
std::shared_ptr<FitOutcome> make_outcome(const Result& result) {
  auto out = std::make_shared<FitOutcome>();
  out->parameter_names = result.parameter_names;
  out->stddev = result.stddev;
  out->correlation = result.correlation;
  out->info = result.info;
  out->doc = to_material(result);
  out->json = to_json(out->doc);
  if constexpr (std::is_same_v<Result, ModelFitResult>)
    out->brdf = std::make_shared<ModelBrdf>(result.model, result.channels);
  return out;
}

std::shared_ptr<Material> material_of_doc(MaterialDoc doc, std::string source);

// The fitted material: the fitted model itself (its ModelBrdf) when the fit came from the family,
// else the document through make_brdf as Material.load reads it.
std::shared_ptr<Material> material_of_outcome(const FitOutcome& f) {
  if (!f.brdf) return material_of_doc(f.doc, "fit result");
  auto m = std::make_shared<Material>();
  m->doc = f.doc;
  m->brdf = f.brdf;
  m->source = "fit result";
  return m;
}

// A params or stddev block of FIT.json as name -> float64 array (a scalar array for shared ns).
py::dict parameter_arrays(const nlohmann::json& block) {
  py::dict out;
  if (!block.is_object()) return out;
  for (const auto& [key, value] : block.items()) {
    if (value.is_array()) {
      py::array_t<double> a(static_cast<py::ssize_t>(value.size()));
      for (std::size_t i = 0; i < value.size(); ++i)
        a.mutable_at(static_cast<py::ssize_t>(i)) =
            value[i].is_null() ? std::numeric_limits<double>::infinity() : value[i].get<double>();
      out[py::str(key)] = a;
    } else if (value.is_number() || value.is_null()) {
      py::array_t<double> a(std::vector<py::ssize_t>{});
      *a.mutable_data() =
          value.is_null() ? std::numeric_limits<double>::infinity() : value.get<double>();
      out[py::str(key)] = a;
    }
  }
  return out;
}

std::shared_ptr<Material> material_of_doc(MaterialDoc doc, std::string source) {
  auto m = std::make_shared<Material>();
  m->brdf = make_brdf(doc);
  m->doc = std::move(doc);
  m->source = std::move(source);
  return m;
}

std::shared_ptr<Material> load_material(const fs::path& path) {
  return read_file(path, [&] {
    if (path.extension() == ".json") return material_of_doc(read_material(path), path.string());
    auto m = std::make_shared<Material>();
    m->brdf = open_material(path);
    m->source = path.string();
    return m;
  });
}

// f_r for each pair of rows of wi and wo, (n, channels).
py::array_t<double> evaluate(const Material& m, const py::object& wi_arg,
                             const py::object& wo_arg) {
  const auto wi = float64_argument(wi_arg, "wi", {-1, 3}, "(n, 3)");
  const py::ssize_t n = wi.shape(0);
  const std::string shape = "(" + std::to_string(n) + ", 3)";
  const auto wo = float64_argument(wo_arg, "wo", {n, 3}, shape.c_str());
  const auto channels = static_cast<py::ssize_t>(m.brdf->channels().size());
  py::array_t<double> out({n, channels});
  const auto a = wi.unchecked<2>(), b = wo.unchecked<2>();
  auto o = out.mutable_unchecked<2>();
  {
    py::gil_scoped_release unlocked;
    std::vector<double> fr(static_cast<std::size_t>(channels));
    for (py::ssize_t i = 0; i < n; ++i) {
      m.brdf->eval(Vec3(a(i, 0), a(i, 1), a(i, 2)), Vec3(b(i, 0), b(i, 1), b(i, 2)), fr);
      for (py::ssize_t c = 0; c < channels; ++c) o(i, c) = fr[static_cast<std::size_t>(c)];
    }
  }
  return out;
}

}  // namespace

std::shared_ptr<const Material> material_argument(const py::handle& source, const char* name) {
  if (py::isinstance<Material>(source)) return source.cast<std::shared_ptr<Material>>();
  if (py::isinstance<FitOutcome>(source)) {
    const auto& f = source.cast<FitOutcome&>();
    return material_of_outcome(f);
  }
  if (is_path(source)) {
    const auto path = source.cast<fs::path>();
    py::gil_scoped_release unlocked;
    return load_material(path);
  }
  throw BadArgument(std::string(name) +
                    " must be gonio.Material, gonio.FitResult or a path to a material file, got " +
                    std::string(py::str(py::type::of(source))));
}

void bind_material(py::module_& m) {
  py::class_<Material, std::shared_ptr<Material>> cls(
      m, "Material",
      R"(A material: an analytic model from a material or fit JSON, or a measured (tabulated) one.

Material.load(path) reads a material or fit JSON (or a MERL .binary / store file as a tabulated
material); Material.from_json(text) parses JSON text. m.eval(wi, wo) gives f_r in 1/sr.)");
  cls.def_static("load", &load_material, py::arg("path"),
                 "Reads a material or fit JSON (or a MERL .binary or store file, tabulated).");
  cls.def_static(
      "from_json",
      [](const std::string& text) {
        nlohmann::json j;
        try {
          j = nlohmann::json::parse(text);
        } catch (const nlohmann::json::exception& e) {
          throw FormatFailure(std::string("material JSON: ") + e.what());
        }
        try {
          return material_of_doc(parse_material(j, "material JSON"), "material JSON");
        } catch (const gonio::InvalidOption&) {
          throw;
        } catch (const gonio::Error& e) {
          throw FormatFailure(e.what());
        }
      },
      py::arg("text"), "Parses a material or fit JSON document given as text.");
  cls.def("eval", &evaluate, py::arg("wi"), py::arg("wo"),
          "f_r in 1/sr, float64 (n, channels), for unit directions wi and wo given as float64 "
          "arrays of shape (n, 3) in the local frame (normal +z); below the horizon gives 0.");
  cls.def_property_readonly(
      "model", [](const Material& mat) { return mat.doc ? mat.doc->model : mat.brdf->name(); },
      "The model name ('phong', 'ggx', 'tabulated', ...).");
  cls.def_property_readonly(
      "channels",
      [](const Material& mat) {
        std::vector<std::string> names;
        for (const auto& c : mat.brdf->channels()) names.push_back(c.name);
        return names;
      },
      "The channel names.");
  cls.def_property_readonly(
      "params",
      [](const Material& mat) -> py::object {
        if (!mat.doc) return py::none();
        return parameter_arrays(mat.doc->params);
      },
      "The parameters (name -> float64 array), None for a tabulated material.");
  cls.def(
      "to_json",
      [](const Material& mat) {
        if (!mat.doc) throw BadArgument(mat.source + ": a tabulated material has no JSON form");
        return to_json(*mat.doc).dump(2) + "\n";
      },
      "The material JSON document (as gonio writes it).");
  cls.def(
      "save",
      [](const Material& mat, const fs::path& path) {
        if (!mat.doc) throw BadArgument(mat.source + ": a tabulated material has no JSON form");
        write_file([&] { write_material(path, *mat.doc); });
      },
      py::arg("path"), "Writes the material JSON.");
  cls.def("__repr__", [](const Material& mat) {
    return "<gonio.Material " + (mat.doc ? mat.doc->model : mat.brdf->name()) + " from " +
           mat.source + ">";
  });

  m.def(
      "synth",
      [](const py::object& material, const std::string& plan, double noise, std::uint64_t seed) {
        const auto mat = material_argument(material, "material");
        auto w = std::make_shared<Samples>();
        py::gil_scoped_release unlocked;
        PlanningOptions popts;
        popts.seed = seed;
        const Plan p = load_plan_for_rig(plan, default_sim_rig(), popts);
        if (p.points.empty()) throw BadArgument("plan '" + plan + "' has no points");
        SynthOptions opts;
        opts.noise = noise;
        opts.seed = seed;
        w->set = std::make_shared<const SampleSet>(synthesize(*mat->brdf, p.points, opts));
        return w;
      },
      py::arg("material"), py::arg("plan") = "random:5000", py::arg("noise") = 0.0,
      py::arg("seed") = 1,
      "Samples of a material (Material, FitResult or a material file) at the points of a plan "
      "(a SPEC such as 'random:5000' or a plan file), with relative Gaussian noise `noise` "
      "(sigma = sqrt((noise f_r)^2 + floor^2)), as gonio synth makes them.");
}

void bind_fit(py::module_& m) {
  py::class_<FitOutcome, std::shared_ptr<FitOutcome>> cls(
      m, "FitResult",
      R"(The result of gonio.fit: parameters, uncertainties, goodness and the FIT.json document.)");
  cls.def_property_readonly(
      "params", [](const FitOutcome& f) { return parameter_arrays(f.json["params"]); },
      "Parameter name -> float64 array, one value per channel (a 0-d array for a shared ns).");
  cls.def_property_readonly(
      "stddev", [](const FitOutcome& f) { return parameter_arrays(f.json["stddev"]); },
      "1-sigma of each parameter, as params (inf where the data does not determine it).");
  cls.def_property_readonly(
      "parameter_names", [](const FitOutcome& f) { return f.parameter_names; },
      "The k parameter names in the covariance's order ('ka[R]', ..., 'ns').");
  cls.def_property_readonly(
      "covariance",
      [](const FitOutcome& f) {
        const auto k = static_cast<py::ssize_t>(f.stddev.size());
        py::array_t<double> c({k, k});
        auto o = c.mutable_unchecked<2>();
        for (py::ssize_t i = 0; i < k; ++i)
          for (py::ssize_t j = 0; j < k; ++j) {
            const auto a = static_cast<std::size_t>(i), b = static_cast<std::size_t>(j);
            const double corr = a < f.correlation.size() && b < f.correlation[a].size()
                                    ? f.correlation[a][b]
                                    : (a == b ? 1.0 : 0.0);
            o(i, j) = corr * f.stddev[a] * f.stddev[b];
          }
        return c;
      },
      "The (k, k) covariance of the parameters (from stddev and the correlation).");
  cls.def_property_readonly(
      "cost", [](const FitOutcome& f) { return f.info.cost; }, "The final cost.");
  cls.def_property_readonly(
      "converged", [](const FitOutcome& f) { return f.info.converged; },
      "Whether the solver converged.");
  cls.def_property_readonly(
      "iterations", [](const FitOutcome& f) { return f.info.iterations; }, "Solver iterations.");
  cls.def_property_readonly(
      "warnings", [](const FitOutcome& f) { return f.info.warnings; },
      "What the fitter found doubtful, one sentence each.");
  cls.def_property_readonly(
      "goodness",
      [](const FitOutcome& f) -> py::object {
        const auto& fit = f.json["fit"];
        if (fit.contains("goodness")) return json_to_python(fit["goodness"]);
        return py::dict();
      },
      "Goodness of fit as in FIT.json ('channels' by name and 'overall').");
  cls.def_property_readonly(
      "material", [](const FitOutcome& f) { return material_of_outcome(f); },
      "The fitted material (a gonio.Material).");
  cls.def(
      "to_json", [](const FitOutcome& f) { return f.json.dump(2) + "\n"; },
      "The FIT.json document, as gonio fit prints it.");
  cls.def(
      "save",
      [](const FitOutcome& f, const fs::path& path) {
        py::gil_scoped_release unlocked;
        write_file([&] { write_material(path, f.doc); });
      },
      py::arg("path"), "Writes FIT.json, as gonio fit -o does.");
  cls.def("__repr__", [](const FitOutcome& f) {
    return "<gonio.FitResult cost=" + std::to_string(f.info.cost) +
           (f.info.converged ? " converged>" : " not converged>");
  });

  // For python/bench/bench_python.py: the same fit timed inside C++, without Python around it.
  m.def(
      "_fit_seconds_in_cpp",
      [](const py::object& samples, int repeat) {
        const auto data = samples_argument(samples, "samples");
        FitOptions opts;
        opts.print_warnings = false;
        std::vector<double> seconds;
        py::gil_scoped_release unlocked;
        for (int r = 0; r < repeat; ++r) {
          const auto start = std::chrono::steady_clock::now();
          const FitResult result = fit_phong(*data, opts);
          seconds.push_back(
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        }
        return seconds;
      },
      py::arg("samples"), py::arg("repeat") = 1,
      "Seconds of each of `repeat` fits with the default options timed in C++ (for the bench).");

  m.def(
      "fit",
      [](const py::object& source, const std::string& model, const std::string& variant,
         const std::optional<std::string>& loss, const std::optional<std::string>& robust,
         std::optional<double> max_theta, const std::string& ns, const py::object& fix,
         const std::optional<std::pair<double, double>>& ns_range,
         int threads) -> std::shared_ptr<FitOutcome> {
        if (model != "phong" && !find_reflectance_model(model))
          throw BadArgument("unknown model '" + model + "' (known: " + reflectance_model_names() +
                            ")");
        if (uses_model_fitter(model, fix)) {
          const ModelFitOptions opts = model_fit_options(model, variant, loss, robust, max_theta,
                                                         ns, fix, ns_range, threads);
          const auto data = samples_argument(source, "samples_or_path");
          py::gil_scoped_release unlocked;
          return make_outcome(fit_model(*data, opts));
        }
        const FitOptions opts =
            fit_options(variant, loss, robust, max_theta, ns, ns_range, threads);
        const auto data = samples_argument(source, "samples_or_path");
        py::gil_scoped_release unlocked;
        return make_outcome(fit_phong(*data, opts));
      },
      py::arg("samples_or_path"), py::arg("model") = "phong", py::arg("variant") = "classic",
      py::arg("loss") = py::none(), py::arg("robust") = py::none(),
      py::arg("max_theta") = py::none(), py::arg("ns") = "shared", py::arg("fix") = py::none(),
      py::arg("ns_range") = py::none(), py::arg("threads") = 0,
      "Fits a model to Samples or a sample file, with the options and defaults of gonio fit: "
      "model (phong, or any name of the model family: phong-normalized, blinn-phong, ggx, gltf, "
      "mitsuba3, pbrt, mtl), variant of phong ('classic' or 'normalized'), fix (a dict name -> "
      "value of parameters held; phong with fix, and the other models, use the model family's "
      "fitter as gonio fit --model/--fix does), loss (None: gonio fit's default, linear for "
      "phong and cbrt for the others; 'linear', 'log', 'cbrt'), robust ('huber:S' or "
      "'cauchy:S'), max_theta (degrees; None: 90 for phong, 80 for the others), ns ('shared' or "
      "'per-channel'), ns_range ((min, max)); robust, ns and ns_range apply to the phong fitter "
      "only; threads (0: all cores). Releases the GIL while it runs. Bad options raise "
      "ValueError.");
}

}  // namespace gonio::python
