// libFuzzer target: the ASTM E1392-style text file parser.
#include <cstddef>
#include <cstdint>
#include <span>

#include "gonio/core/error.hpp"
#include "gonio/store/astm.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)gonio::store::parse_astm(std::span<const uint8_t>(data, size), "fuzz");
  } catch (const gonio::Error&) {
  }
  return 0;
}
