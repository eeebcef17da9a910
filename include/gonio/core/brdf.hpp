// The material interface: anything that evaluates f_r(wi, wo) per channel. Phong, GGX and
// tabulated (measured) materials all implement it, so the simulator, renderer and exporters can
// take any of them.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/geometry.hpp"
#include "gonio/core/samples.hpp"

namespace gonio {

class Brdf {
 public:
  virtual ~Brdf() = default;
  virtual const std::vector<Channel>& channels() const = 0;
  // f_r in 1/sr for unit wi, wo in the local frame; fr has one entry per channel. Directions
  // below the horizon give 0.
  virtual void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const = 0;
  // A short model name ("phong", "ggx", "tabulated", ...).
  virtual std::string name() const = 0;
};

using BrdfPtr = std::shared_ptr<const Brdf>;

}  // namespace gonio
