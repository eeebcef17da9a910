// libFuzzer target: the CSV sample reader (header, directives, rows and their checks).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "gonio/core/csv.hpp"
#include "gonio/core/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)gonio::parse_csv(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  } catch (const gonio::Error&) {
  }
  return 0;
}
