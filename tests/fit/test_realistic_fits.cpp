// The model fits on realistic measured materials (data_realistic/nbrdf/: neural fits of MERL
// measurements), not only on data the models themselves generated: the fitted colour keeps the
// measured hue and stays where the renderers take it as it is, and the fit layer's E (unweighted)
// is the one an independent sum over the same pairs gives.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "../support/nbrdf.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/model_fit.hpp"

using namespace gonio;
using namespace gonio::fit;

namespace {

const std::filesystem::path kNbrdf =
    std::filesystem::path(GONIO_SOURCE_DIR) / "data_realistic" / "nbrdf";

// Direction pairs uniform in solid angle on each hemisphere, both polar angles within 80 degrees
// (the fidelity measure's domain), with the material's values.
SampleSet sample_material(const Brdf& material, std::size_t pairs, std::uint64_t seed) {
  SampleSet s(rgb_channels(), false);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double z_min = std::cos(deg_to_rad(80));
  auto direction = [&] {
    const double z = z_min + (1 - z_min) * u(rng), phi = 2 * kPi * u(rng);
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    return Vec3(r * std::cos(phi), r * std::sin(phi), z);
  };
  std::vector<double> fr(3);
  for (std::size_t i = 0; i < pairs; ++i) {
    const Vec3 wi = direction(), wo = direction();
    material.eval(wi, wo, fr);
    s.push_back(DirectionPair::from_vectors(wi, wo), fr);
  }
  return s;
}

// E of docs/models.md summed directly: uniform pairs need no weights.
double direct_e(const SampleSet& data, const ModelValues& model) {
  double num = 0, den = 0;
  std::vector<double> fr(3);
  for (std::size_t i = 0; i < data.size(); ++i) {
    const DirectionPair d = data.direction(i);
    model.eval(d.wi(), d.wo(), fr);
    const double ci = std::cos(d.theta_i);
    for (std::size_t c = 0; c < 3; ++c) {
      const double m = std::cbrt(ci * std::max(fr[c], 0.0));
      const double y = std::cbrt(ci * std::max(data.value(c)[i], 0.0));
      num += (m - y) * (m - y);
      den += y * y;
    }
  }
  return std::sqrt(num / den);
}

// Channel indices from the largest value to the smallest.
std::vector<int> order_of(const std::vector<double>& v) {
  std::vector<int> idx{0, 1, 2};
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return v[a] > v[b]; });
  return idx;
}

struct Case {
  const char* material;
  const char* model;
  const char* colour;  // the model's diffuse / base colour parameter
  double max_e;        // E measured: gltf 0.069, mtl 0.085, phong (ka = 0) 0.102
};

class RealisticFit : public ::testing::TestWithParam<Case> {};

TEST_P(RealisticFit, KeepsTheMeasuredHueInRangeWithTheMeasuresE) {
  const Case& k = GetParam();
  const test::NeuralBrdf material(kNbrdf / (std::string(k.material) + ".json"));
  const SampleSet data = sample_material(material, 20000, 11);
  // The measured diffuse colour: the mean over pairs well away from the mirror direction.
  std::vector<double> diffuse(3, 0.0);
  for (std::size_t i = 0; i < data.size(); ++i) {
    const DirectionPair d = data.direction(i);
    const Vec3 wi = d.wi(), wo = d.wo();
    const Vec3 mirror(-wi.x(), -wi.y(), wi.z());
    if (wo.dot(mirror) > std::cos(deg_to_rad(40))) continue;
    for (int c = 0; c < 3; ++c) diffuse[c] += data.value(c)[i];
  }
  ModelFitOptions o;
  o.model = k.model;
  if (std::string(k.model) == "phong") o.fixed = {parse_fixed("ka=0")};
  o.threads = 2;
  const ModelFitResult r = fit_model(data, o);
  const std::vector<double> colour = r.model.per_channel(k.colour);
  ASSERT_EQ(colour.size(), 3u);
  EXPECT_EQ(order_of(colour), order_of(diffuse))
      << k.colour << " " << colour[0] << " " << colour[1] << " " << colour[2];
  for (double v : colour) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
  // Unweighted, the fit layer's E is the measure summed directly over the same pairs (uniform
  // in solid angle, so equal weights are the measure's own).
  const double direct = direct_e(data, r.model);
  EXPECT_NEAR(fidelity(data, r.model, 80, false), direct, 1e-3 * direct);
  EXPECT_LT(direct, k.max_e);
}

INSTANTIATE_TEST_SUITE_P(RedPlastic, RealisticFit,
                         ::testing::Values(Case{"red-specular-plastic", "gltf", "base_color", 0.08},
                                           Case{"red-specular-plastic", "mtl", "kd", 0.10},
                                           Case{"red-specular-plastic", "phong", "kd", 0.12}),
                         [](const auto& info) { return std::string(info.param.model); });

}  // namespace
