// Counter-based deterministic random numbers: every value is a pure function of (seed, stream,
// index, lane), so noise and random plans depend only on the seed and the sample index, never on
// the order in which values are drawn or on how work is split.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>

namespace gonio {

// The splitmix64 finaliser: a bijective 64-bit mixer with full avalanche.
constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// A stable 64-bit id for a named stream (FNV-1a), e.g. stream_id("synth.noise").
constexpr std::uint64_t stream_id(std::string_view name) {
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (char c : name) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001B3ull;
  }
  return h;
}

class CounterRng {
 public:
  constexpr CounterRng(std::uint64_t seed, std::uint64_t stream)
      : key_(splitmix64(splitmix64(seed) ^ (stream * 0xD1B54A32D192ED03ull))) {}

  // 64 random bits for (index, lane).
  constexpr std::uint64_t bits(std::uint64_t index, std::uint64_t lane = 0) const {
    return splitmix64(splitmix64(key_ ^ index) ^
                      (lane * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull));
  }
  // Uniform in [0, 1) with 53 random bits.
  constexpr double uniform(std::uint64_t index, std::uint64_t lane = 0) const {
    return static_cast<double>(bits(index, lane) >> 11) * 0x1.0p-53;
  }
  // Uniform in (0, 1): never exactly 0, safe for log().
  constexpr double uniform_open(std::uint64_t index, std::uint64_t lane = 0) const {
    return (static_cast<double>(bits(index, lane) >> 11) + 0.5) * 0x1.0p-53;
  }
  // Standard normal (Box-Muller on lanes 2 lane and 2 lane + 1).
  double normal(std::uint64_t index, std::uint64_t lane = 0) const {
    const double u1 = uniform_open(index, 2 * lane);
    const double u2 = uniform(index, 2 * lane + 1);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t key_;
};

}  // namespace gonio
