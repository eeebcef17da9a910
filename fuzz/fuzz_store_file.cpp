// libFuzzer target: the OpenEXR store container (headers, versions, parts, payload sizes and
// checksums) read from memory, then the payload decoders behind it.
#include <cstddef>
#include <cstdint>
#include <span>

#include "gonio/core/error.hpp"
#include "gonio/store/store.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)gonio::store::parse_store(std::span<const uint8_t>(data, size), "fuzz");
  } catch (const gonio::Error&) {
  }
  return 0;
}
