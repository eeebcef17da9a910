// libFuzzer target: the RGL .bsdf reader (tensor container, field checks, building the warps) and
// one lookup through the parsed material.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "gonio/core/error.hpp"
#include "gonio/store/rgl.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto m = gonio::store::RglMaterial::parse(std::span<const uint8_t>(data, size), "fuzz");
    std::vector<double> fr(m.channels().size());
    m.eval(gonio::spherical_to_cartesian(0.7, 0.2), gonio::spherical_to_cartesian(0.4, 2.5), fr);
  } catch (const gonio::Error&) {
  }
  return 0;
}
