// Realistic measured materials for tests and benches: the small neural networks Sztrajman et al.
// fitted to 40 MERL measurements (data_realistic/nbrdf/, README.md there), evaluated as a Brdf.
// Inputs are the Rusinkiewicz half vector (phi_h set to 0) and difference vector, phi_d folded
// into [0, pi) as a MERL table holds it; output f_r in 1/sr for R, G, B.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio::test {

class NeuralBrdf final : public Brdf {
 public:
  explicit NeuralBrdf(const std::filesystem::path& json_file) {
    std::ifstream in(json_file);
    if (!in) throw Error(json_file.string() + ": cannot open file");
    const nlohmann::json doc = nlohmann::json::parse(in);
    name_ = doc.value("material", json_file.stem().string());
    for (const auto& layer : doc.at("layers")) {
      Layer l;
      const auto& w = layer.at("weights");
      l.inputs = w.size();
      l.outputs = w.at(0).size();
      for (const auto& row : w)
        for (const auto& v : row) l.weights.push_back(v.get<double>());
      for (const auto& v : layer.at("bias")) l.bias.push_back(v.get<double>());
      layers_.push_back(std::move(l));
    }
    if (layers_.size() != 3 || layers_[0].inputs != 6 || layers_[2].outputs != 3)
      throw Error(json_file.string() + ": not a 6-...-3 network of three layers");
  }

  const std::vector<Channel>& channels() const override { return channels_; }
  std::string name() const override { return name_; }

  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    std::fill(fr.begin(), fr.end(), 0.0);
    if (!(wi.z() > 0) || !(wo.z() > 0)) return;
    const HalfDiff hd = to_half_diff(wi, wo);
    double phi_d = std::fmod(hd.phi_d, kPi);
    if (phi_d < 0) phi_d += kPi;
    eval_angles(hd.theta_h, hd.theta_d, phi_d, fr);
  }

  void eval_angles(double theta_h, double theta_d, double phi_d, std::span<double> fr) const {
    std::array<double, 32> a{}, b{};
    const double x[6] = {std::sin(theta_h),
                         0.0,
                         std::cos(theta_h),
                         std::sin(theta_d) * std::cos(phi_d),
                         std::sin(theta_d) * std::sin(phi_d),
                         std::cos(theta_d)};
    std::copy(x, x + 6, a.begin());
    for (std::size_t k = 0; k < layers_.size(); ++k) {
      const Layer& l = layers_[k];
      for (std::size_t o = 0; o < l.outputs; ++o) {
        double s = l.bias[o];
        for (std::size_t i = 0; i < l.inputs; ++i) s += a[i] * l.weights[i * l.outputs + o];
        b[o] = k + 1 < layers_.size() ? std::max(0.0, s) : std::max(0.0, std::exp(s) - 1.0);
      }
      a = b;
    }
    for (std::size_t c = 0; c < 3 && c < fr.size(); ++c) fr[c] = a[c];
  }

 private:
  struct Layer {
    std::size_t inputs = 0, outputs = 0;
    std::vector<double> weights, bias;  // weights[i * outputs + o]
  };
  std::vector<Layer> layers_;
  std::string name_;
  std::vector<Channel> channels_ = rgb_channels();
};

}  // namespace gonio::test
