// The reflectance models (core/models.hpp) and their fitting (fit/model_fit.hpp): each model's
// gradient against finite differences, its value against hand-computed ones, recovery of known
// parameters from its own synthetic data within their sigma, the fitted optimum against a dense
// scan of the shape parameters, E, --fix and the options' errors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fit_test_data.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/models.hpp"
#include "gonio/fit/model_fit.hpp"

namespace gonio {
namespace {

const ReflectanceModel& model(std::string_view name) {
  const ReflectanceModel* m = find_reflectance_model(name);
  if (!m) throw std::runtime_error("no model " + std::string(name));
  return *m;
}

// A local vector inside the bounds, deterministic in seed.
std::vector<double> random_local(const ReflectanceModel& m, std::mt19937& rng) {
  std::vector<double> p;
  for (const auto& q : m.params) {
    const double hi = std::min(q.upper, q.lower + (q.name == "ns" ? 200.0 : 1.0));
    std::uniform_real_distribution<double> u(q.lower + 0.1 * (hi - q.lower),
                                             q.lower + 0.9 * (hi - q.lower));
    p.push_back(u(rng));
  }
  return p;
}

PairGeometry geometry(double ti_deg, double to_deg, double dphi_deg) {
  const DirectionPair d{deg_to_rad(ti_deg), 0, deg_to_rad(to_deg), deg_to_rad(dphi_deg)};
  return PairGeometry::from(d.wi(), d.wo());
}

TEST(FitModels, TableListsEveryModelOnce) {
  EXPECT_EQ(reflectance_model_names(),
            "phong, phong-normalized, blinn-phong, ggx, gltf, mitsuba3, pbrt, mtl");
  for (const ReflectanceModel* m : reflectance_models()) {
    EXPECT_EQ(find_reflectance_model(m->name), m);
    EXPECT_FALSE(m->starts().empty()) << m->name;
    for (const auto& s : m->starts()) EXPECT_EQ(s.size(), m->params.size()) << m->name;
  }
  EXPECT_EQ(find_reflectance_model("nope"), nullptr);
}

TEST(FitModels, GradientsMatchFiniteDifferences) {
  std::mt19937 rng(7);
  const PairGeometry geos[] = {geometry(30, 35, 175), geometry(10, 50, 120), geometry(60, 60, 180),
                               geometry(75, 20, 90), geometry(45, 45, 170)};
  for (const ReflectanceModel* m : reflectance_models()) {
    for (int trial = 0; trial < 4; ++trial) {
      const std::vector<double> p = random_local(*m, rng);
      for (const PairGeometry& g : geos) {
        std::vector<double> grad(p.size());
        const double y = m->gradient(p.data(), g, grad.data());
        EXPECT_NEAR(y, m->value(p.data(), g), 1e-12 * std::max(1.0, std::abs(y))) << m->name;
        for (std::size_t k = 0; k < p.size(); ++k) {
          const double h = 1e-6 * std::max(1.0, std::abs(p[k]));
          auto q = p;
          q[k] = p[k] + h;
          const double yp = m->value(q.data(), g);
          q[k] = p[k] - h;
          const double ym = m->value(q.data(), g);
          const double fd = (yp - ym) / (2 * h);
          EXPECT_NEAR(grad[k], fd, 1e-5 * std::max(1.0, std::abs(fd)))
              << m->name << " d/d" << m->params[k].name;
        }
      }
    }
  }
}

TEST(FitModels, ValuesAtNormalIncidenceMatchHandComputedFormulas) {
  const PairGeometry g = geometry(0, 0, 0);  // every cosine 1
  auto y = [&](std::string_view name, std::vector<double> p) {
    return model(name).value(p.data(), g);
  };
  // Phong classic: ka + kd + ks.
  EXPECT_NEAR(y("phong", {0.01, 0.3, 0.2, 40}), 0.51, 1e-12);
  // Normalized Phong: ka + kd + ks (ns + 2) / 2.
  EXPECT_NEAR(y("phong-normalized", {0.0, 0.3, 0.2, 40}), 0.3 + 0.2 * 21, 1e-12);
  // Blinn-Phong: kd + ks (ns + 8) / 8.
  EXPECT_NEAR(y("blinn-phong", {0.3, 0.2, 40}), 0.3 + 0.2 * 6, 1e-12);
  // GGX: kd + pi D V F = kd + f0 / (4 alpha^2) (D = 1 / (pi alpha^2), V = 1/4, F = f0).
  EXPECT_NEAR(y("ggx", {0.2, 0.05, 0.5}), 0.25, 1e-12);
  // glTF: alpha = 0.5, D V = 1 / pi, f0(1.5) = 0.04: pi ((1 - 0.04) 0.5 / pi + 0.04 / pi) = 0.52.
  EXPECT_NEAR(y("gltf", {0.5, 0.0, std::sqrt(0.5), 1.0, 1.5}), 0.52, 1e-12);
  // glTF metal: pi base D V = 0.5.
  EXPECT_NEAR(y("gltf", {0.5, 1.0, std::sqrt(0.5), 1.0, 1.5}), 0.5, 1e-12);
  // Mitsuba 3: diffuse + specular F / (4 alpha^2), F = ((eta - 1) / (eta + 1))^2.
  EXPECT_NEAR(y("mitsuba3", {0.4, 0.5, 1.5, 0.5}), 0.4 + 0.5 * 0.04, 1e-12);
  // pbrt: (1 - a) R + a r / (4 alpha^2) (FrComplex(1; 1, k(r)) = r).
  EXPECT_NEAR(y("pbrt", {0.4, 0.6, 0.3, 0.5}), 0.7 * 0.4 + 0.3 * 0.6, 1e-12);
  // three.js MTL: Kd + Ks (Ns / 2 + 1) / 4.
  EXPECT_NEAR(y("mtl", {0.3, 0.2, 40}), 0.3 + 0.2 * 21 / 4, 1e-12);
}

TEST(FitModels, GgxRowIsCoresGgxModel) {
  GgxModel core;
  core.kd = {0.3};
  core.ks = {1.0};
  core.alpha = {0.27};
  core.f0 = {0.07};
  const std::vector<double> p = {0.3, 0.07, 0.27};
  for (const auto& d : test::random_plan(200, 3)) {
    const Vec3 wi = d.wi(), wo = d.wo();
    double fr = 0;
    core.eval(wi, wo, std::span<double>(&fr, 1));
    const double y = model("ggx").value(p.data(), PairGeometry::from(wi, wo));
    EXPECT_NEAR(y, kPi * fr * wi.z(), 1e-12 * std::max(1.0, y));
  }
}

// Samples of a model with known values on a plan uniform in solid angle, relative noise `rel`.
SampleSet samples_of(const ModelValues& v, std::size_t n, double rel, std::uint64_t seed) {
  SampleSet s(rgb_channels(), false);
  s.set_allow_negative(true);
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> fr(3);
  for (const auto& d : test::random_plan(n, seed)) {
    v.eval(d.wi(), d.wo(), fr);
    for (double& f : fr) f *= 1 + rel * noise(rng);
    s.push_back(d, fr);
  }
  return s;
}

ModelValues truth_of(const ReflectanceModel& m) {
  ModelValues v(m, 3);
  const auto set = [&](std::string_view name, std::vector<double> rgb) {
    for (std::size_t c = 0; c < 3; ++c) v.values[v.index(name, c)] = rgb[c < rgb.size() ? c : 0];
  };
  const std::string name(m.name);
  if (name == "phong") {
    set("ka", {0.0}), set("kd", {0.4, 0.2, 0.1}), set("ks", {0.3, 0.3, 0.35}), set("ns", {60});
  } else if (name == "phong-normalized") {
    set("ka", {0.0}), set("kd", {0.4, 0.2, 0.1}), set("ks", {0.05, 0.05, 0.06}), set("ns", {60});
  } else if (name == "blinn-phong" || name == "mtl") {
    set("kd", {0.4, 0.2, 0.1}), set("ks", {0.05, 0.05, 0.06}), set("ns", {120});
  } else if (name == "ggx") {
    set("kd", {0.4, 0.2, 0.1}), set("f0", {0.04, 0.05, 0.06}), set("alpha", {0.15});
  } else if (name == "gltf") {
    set("base_color", {0.6, 0.3, 0.1}), set("metallic", {0.3}), set("roughness", {0.4}),
        set("specular", {0.8}), set("ior", {1.6});
  } else if (name == "mitsuba3") {
    set("diffuse", {0.5, 0.3, 0.1}), set("specular", {0.3, 0.4, 0.5}), set("eta", {1.8}),
        set("alpha", {0.2});
  } else if (name == "pbrt") {
    set("diffuse", {0.5, 0.3, 0.1}), set("reflectance", {0.8, 0.6, 0.4}), set("amount", {0.4}),
        set("roughness", {0.2});
  }
  return v;
}

TEST(FitModels, RecoversKnownParametersFromItsOwnDataWithinSigma) {
  for (const ReflectanceModel* m : reflectance_models()) {
    const ModelValues truth = truth_of(*m);
    const SampleSet data = samples_of(truth, test::scaled(20000), 0.02, 11);
    fit::ModelFitOptions o;
    o.model = std::string(m->name);
    o.solid_angle = false;
    if (m->name == "phong" || m->name == "phong-normalized") o.fixed = {{"ka", 0.0}};
    const fit::ModelFitResult r = fit::fit_model(data, o);
    EXPECT_LT(r.fidelity, 0.02) << m->name;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      if (r.fixed[i]) continue;
      const double sd = r.stddev[i];
      ASSERT_TRUE(std::isfinite(sd)) << m->name << " " << r.parameter_names[i];
      EXPECT_NEAR(r.model.values[i], truth.values[i], 5 * sd + 1e-9)
          << m->name << " " << r.parameter_names[i] << " sigma " << sd;
    }
  }
}

// A material none of the models is: a GGX lobe with the exact dielectric Fresnel plus a broad
// Phong-like sheen, coloured.
SampleSet foreign_data(std::size_t n) {
  GgxModel g;
  g.kd = {0.35, 0.15, 0.05};
  g.ks = {1, 1, 1};
  g.alpha = {0.12};
  g.fresnel = FresnelKind::Dielectric;
  g.eta = 1.6;
  SampleSet s(rgb_channels(), false);
  std::vector<double> fr(3);
  for (const auto& d : test::random_plan(n, 5)) {
    const Vec3 wi = d.wi(), wo = d.wo();
    g.eval(wi, wo, fr);
    const double sheen = 0.02 * std::pow(1 - wo.z(), 2) / kPi;
    for (double& f : fr) f += sheen;
    s.push_back(d, fr);
  }
  return s;
}

TEST(FitModels, OptimumIsNoWorseThanADenseScanOfTheShapeParameters) {
  const SampleSet data = foreign_data(test::scaled(3000));
  for (const ReflectanceModel* m : reflectance_models()) {
    fit::ModelFitOptions o;
    o.model = std::string(m->name);
    const double fitted = fit::fit_model(data, o).fidelity;
    // The scan: the first shared parameter on a dense grid, held; the rest fitted.
    const ModelParam* shape = nullptr;
    for (const auto& p : m->params)
      if (!p.per_channel) {
        shape = &p;
        break;
      }
    ASSERT_NE(shape, nullptr);
    double best = 1e300;
    const int steps = 16;
    for (int i = 0; i <= steps; ++i) {
      const double u = static_cast<double>(i) / steps;
      const double v = shape->name == "ns"
                           ? shape->lower * std::pow(std::min(shape->upper, 3e3) / shape->lower, u)
                           : shape->lower + (shape->upper - shape->lower) * u;
      fit::ModelFitOptions held = o;
      held.fixed.push_back({std::string(shape->name), v});
      best = std::min(best, fit::fit_model(data, held).fidelity);
    }
    EXPECT_LE(fitted, best * 1.01 + 1e-9) << m->name << " fitted " << fitted << " scan " << best;
  }
}

TEST(FitModels, FidelityIsZeroForTheModelItselfAndPositiveOtherwise) {
  const ModelValues truth = truth_of(model("ggx"));
  const SampleSet data = samples_of(truth, 3000, 0.0, 3);
  EXPECT_NEAR(fit::fidelity(data, truth), 0.0, 1e-12);
  ModelValues other = truth;
  other.values[other.index("alpha")] = 0.3;
  EXPECT_GT(fit::fidelity(data, other), 0.05);
}

TEST(FitModels, SolidAngleWeightsOfAMerlGridAreTheCellMeasures) {
  // Two samples in cells of very different measure: near theta_h = 0 and at theta_h = 45 deg.
  SampleSet s(rgb_channels(), false);
  std::vector<double> fr = {1, 1, 1};
  for (int i = 0; i < 1000; ++i) {
    Vec3 wi, wo;
    from_half_diff({deg_to_rad(i % 2 ? 0.3 : 45.0), 0, deg_to_rad(30), deg_to_rad(90)}, wi, wo);
    s.push_back(DirectionPair::from_vectors(wi, wo), fr);
  }
  const auto w = fit::solid_angle_weights(s);
  EXPECT_GT(w[0], 10 * w[1]);  // sample 0 is at 45 deg, sample 1 near the normal
}

TEST(FitModels, FixHoldsAParameterAndBadOptionsNameTheirField) {
  const SampleSet data = samples_of(truth_of(model("phong")), 4000, 0.0, 9);
  fit::ModelFitOptions o;
  o.model = "phong";
  o.fixed = {fit::parse_fixed("ka=0")};
  const auto r = fit::fit_model(data, o);
  for (double ka : r.model.per_channel("ka")) EXPECT_EQ(ka, 0.0);
  EXPECT_EQ(r.stddev[r.model.index("ka", 1)], 0.0);
  auto field_of = [](const fit::ModelFitOptions& opts) {
    try {
      opts.validate();
    } catch (const InvalidOption& e) {
      return e.field();
    }
    return std::string();
  };
  fit::ModelFitOptions bad = o;
  bad.model = "nope";
  EXPECT_EQ(field_of(bad), "model");
  bad = o;
  bad.fixed = {{"nope", 1}};
  EXPECT_EQ(field_of(bad), "fixed");
  bad = o;
  bad.fixed = {{"ns", 0.5}};  // below its bound 1
  EXPECT_EQ(field_of(bad), "fixed");
  EXPECT_THROW(fit::parse_fixed("ka"), InvalidOption);
  EXPECT_THROW(fit::parse_fixed("ka=x"), InvalidOption);
  SampleSet empty(rgb_channels(), false);
  EXPECT_THROW(fit::fit_model(empty, o), Error);
}

TEST(FitModels, AmbientTakingDiffuseIsWarnedAbout) {
  EXPECT_TRUE(fit::ambient_takes_diffuse({0.18, 0.03, 0.01}, {0, 0, 0}));
  EXPECT_FALSE(fit::ambient_takes_diffuse({0.0, 0.0, 0.0}, {0.4, 0.2, 0.1}));
}

}  // namespace
}  // namespace gonio
