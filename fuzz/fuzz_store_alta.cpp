// libFuzzer target: the ALTA data file parser (text and binary variants).
#include <cstddef>
#include <cstdint>
#include <span>

#include "gonio/core/error.hpp"
#include "gonio/store/alta.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)gonio::store::parse_alta(std::span<const uint8_t>(data, size), "fuzz");
  } catch (const gonio::Error&) {
  }
  return 0;
}
