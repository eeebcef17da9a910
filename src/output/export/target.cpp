// The target of every renderer export: the renderer's own model (core/models.hpp) fitted by the
// fit layer to the measured data, or to a source material sampled uniformly in solid angle (a
// conversion, whose fidelity E against the source says what it cost).
#include <algorithm>
#include <cmath>
#include <optional>

#include "common.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"
#include "gonio/fit/model_fit.hpp"

namespace gonio::output::exporters {

namespace {

// Direction pairs uniform in solid angle with both polar angles at most 80 degrees (the domain
// of the fidelity measure), deterministic, with the source's f_r.
SampleSet sample_material(const Brdf& src, std::size_t n) {
  SampleSet s(src.channels(), false);
  s.set_allow_negative(true);
  s.reserve(n);
  const CounterRng rng(0x5eed, stream_id("export.conversion"));
  const double c80 = std::cos(deg_to_rad(80.0));
  std::vector<double> fr(src.channels().size());
  for (std::size_t k = 0; k < n; ++k) {
    const double ci = c80 + (1 - c80) * rng.uniform(k, 0), co = c80 + (1 - c80) * rng.uniform(k, 2);
    const DirectionPair d{std::acos(ci), 2 * kPi * rng.uniform(k, 1), std::acos(co),
                          2 * kPi * rng.uniform(k, 3)};
    src.eval(d.wi(), d.wo(), fr);
    s.push_back(d, fr);
  }
  return s;
}

constexpr std::size_t kConversionSamples = 40000;

bool all_zero(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return x == 0; });
}

// The fidelity E against its measured data that a FIT.json records (its "fidelity" block), into
// the report; nothing when the document records none.
void recorded_fidelity(const MaterialDoc& doc, ConversionReport& report) {
  if (!doc.fit) return;
  const nlohmann::json& extra = doc.fit->extra;
  const auto f = extra.find("fidelity");
  if (f == extra.end() || !f->is_object() || !f->contains("E") || !(*f)["E"].is_number()) return;
  report.fidelity = (*f)["E"].get<double>();
  report.from_data = true;
  if (f->contains("pairs") && (*f)["pairs"].is_number_unsigned())
    report.fidelity_pairs = (*f)["pairs"].get<std::size_t>();
  if (f->contains("max_theta_deg") && (*f)["max_theta_deg"].is_number())
    report.fidelity_max_theta_deg = (*f)["max_theta_deg"].get<double>();
}

}  // namespace

std::array<double, 3> Target::rgb(std::string_view param) const {
  return to_rgb(values.per_channel(param), channels);
}

Target fit_target(const ExportSource& src, std::string_view model, const ExportOptions& opts,
                  std::vector<std::string>& notes) {
  const ReflectanceModel* m = find_reflectance_model(model);
  if (!m) throw Error("export: no fit model '" + std::string(model) + "'");
  Target t;
  t.channels = src.channels();
  t.conversion.target = std::string(m->name) + " (" + std::string(m->description) + ")";
  fit::ModelFitOptions fo;
  fo.model = std::string(model);
  fo.threads = opts.threads;
  const bool has_ka = model == "phong" || model == "phong-normalized";
  if (has_ka) fo.fixed.push_back({"ka", 0.0});  // renderers have no ambient term
  SampleSet sampled;
  const SampleSet* data = src.data;
  if (src.data) {
    t.conversion.source = "measured data" + (src.name.empty() ? std::string() : " " + src.name);
    t.conversion.from_data = true;
  } else {
    const MaterialDoc& doc = *src.material;
    t.conversion.source = describe_source(doc);
    const BrdfPtr b = make_brdf(doc);
    const PhongBrdf* ph = as_phong(b);
    // The target's own model, fitted: its values are written as they are, with the fidelity E
    // the fit recorded against its data (renderers have no ambient term: a Phong source with
    // ka > 0 is converted instead).
    if (const std::optional<ModelValues> own = model_values(doc);
        own && own->model == m && !(has_ka && !all_zero(own->per_channel("ka")))) {
      t.values = *own;
      t.conversion.exact = true;
      recorded_fidelity(doc, t.conversion);
      return t;
    }
    if (ph &&
        std::any_of(ph->model().ka.begin(), ph->model().ka.end(), [](double v) { return v > 0; }))
      notes.push_back(
          "the source's ambient term ka went into the fit of the target (which has none): it is "
          "light the source reflects");
    if (ph && !ph->model().shared_ns()) notes.push_back("per-channel ns fitted as one exponent");
    sampled = sample_material(*b, kConversionSamples);
    fo.solid_angle = false;  // uniform in solid angle by construction
    data = &sampled;
  }
  const fit::ModelFitResult r = fit::fit_model(*data, fo);
  t.values = r.model;
  t.conversion.exact = false;
  t.conversion.fidelity = r.fidelity;
  t.conversion.fidelity_pairs = r.fidelity_pairs;
  t.conversion.fidelity_max_theta_deg = fo.max_theta_deg;
  t.conversion.samples = r.info.samples;
  t.conversion.iterations = r.info.iterations;
  t.conversion.converged = r.info.converged;
  t.conversion.seconds = r.info.seconds;
  if (!src.data) {
    const ModelBrdf fitted(t.values, t.channels);
    t.conversion.rms_relative =
        relative_rms(*make_brdf(*src.material), fitted, hemisphere_sampling());
    t.conversion.note =
        "a conversion from " + describe_source(*src.material) +
        ": the target's model fitted to the source model, whose own fit already lost what it "
        "cannot express; exporting from the measured data does better";
  }
  for (const auto& w : r.info.warnings) notes.push_back("fit: " + w);
  return t;
}

}  // namespace gonio::output::exporters
