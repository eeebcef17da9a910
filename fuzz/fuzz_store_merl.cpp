// libFuzzer target: the MERL .binary parser (header, dimensions, size and value checks).
#include <cstddef>
#include <cstdint>
#include <span>

#include "gonio/core/error.hpp"
#include "gonio/store/merl.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)gonio::store::parse_merl(std::span<const uint8_t>(data, size), "fuzz");
  } catch (const gonio::Error&) {
  }
  return 0;
}
