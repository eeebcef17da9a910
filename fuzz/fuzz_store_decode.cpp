// libFuzzer target: the store payload decoders (isotropic table, anisotropic table, samples).
// The first byte picks the decoder; the rest is the payload. Only gonio::Error may escape them.
#include <cstddef>
#include <cstdint>
#include <span>

#include "gonio/core/error.hpp"
#include "gonio/store/codec.hpp"

using namespace gonio::store;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::span<const uint8_t> payload(data + 1, size - 1);
  try {
    switch (data[0] % 3) {
      case 0:
        (void)gonio::store::decode_isotropic_table(payload, "fuzz");
        break;
      case 1:
        (void)gonio::store::decode_anisotropic_table(payload, "fuzz");
        break;
      default:
        (void)gonio::store::decode_samples(payload, "fuzz");
        break;
    }
  } catch (const gonio::Error&) {
  }
  return 0;
}
