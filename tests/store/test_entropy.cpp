// The store's entropy coder on its own: rANS round trips over contexts whose distributions stress
// the decoder's slot-to-symbol lookup (very skewed, flat, many rare symbols sharing one lookup
// bucket, a single symbol, escapes with raw bits), at each probability precision the codecs use.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include "entropy.hpp"

namespace {

using gonio::store::detail::CorruptData;
using gonio::store::detail::IntDecoder;
using gonio::store::detail::IntEncoder;

// (context, value) pairs in coding order.
std::vector<std::pair<int, uint64_t>> mixed_stream(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::geometric_distribution<int> skewed(0.995);
  std::uniform_int_distribution<int> flat(0, 127);
  std::uniform_int_distribution<int> rare(1, 63);
  std::uniform_int_distribution<int> bits(1, 40);
  std::vector<std::pair<int, uint64_t>> s;
  for (int i = 0; i < 60000; ++i) {
    s.emplace_back(0, static_cast<uint64_t>(skewed(rng)));
    s.emplace_back(1, static_cast<uint64_t>(flat(rng)));
    // Context 2: almost always 0, with each of 63 other symbols seen once or twice, so that at
    // 2^14 they get a slot or two each and many of them share one 16-slot bucket.
    s.emplace_back(2, i % 700 == 0 ? static_cast<uint64_t>(rare(rng)) : 0);
    s.emplace_back(3, 5);  // one symbol only
    // Context 4: escapes carrying up to 40 raw bits.
    s.emplace_back(4, (uint64_t{1} << bits(rng)) + static_cast<uint64_t>(flat(rng)));
  }
  return s;
}

void expect_round_trip(int prob_bits) {
  const auto stream = mixed_stream(static_cast<unsigned>(prob_bits));
  IntEncoder enc(5, prob_bits);
  for (const auto& [ctx, v] : stream) enc.put(ctx, v);
  const std::vector<uint8_t> bytes = enc.finish();
  IntDecoder dec(bytes, 5, prob_bits);
  for (std::size_t i = 0; i < stream.size(); ++i) {
    // Every other symbol through get(ctx0, k), which finds context ctx0 + k's bucket late.
    const int ctx = stream[i].first;
    const uint64_t got = i % 2 ? dec.get(0, static_cast<uint32_t>(ctx)) : dec.get(ctx);
    ASSERT_EQ(got, stream[i].second)
        << "symbol " << i << " in context " << stream[i].first << " at 2^" << prob_bits;
  }
  EXPECT_NO_THROW(dec.check_end());
}

TEST(Entropy, RoundTripsEveryKindOfContextAt12Bits) {
  expect_round_trip(12);
}
TEST(Entropy, RoundTripsEveryKindOfContextAt14Bits) {
  expect_round_trip(14);
}
TEST(Entropy, RoundTripsEveryKindOfContextAt16Bits) {
  expect_round_trip(16);
}

TEST(Entropy, SignedValuesRoundTrip) {
  IntEncoder enc(1, 14);
  std::vector<int64_t> values;
  for (int64_t v = -300; v <= 300; ++v) values.push_back(v);
  values.push_back(int64_t{1} << 40);
  values.push_back(-(int64_t{1} << 40));
  for (int64_t v : values) enc.put_signed(0, v);
  const auto bytes = enc.finish();
  IntDecoder dec(bytes, 1, 14);
  for (int64_t v : values) ASSERT_EQ(dec.get_signed(0), v);
  EXPECT_NO_THROW(dec.check_end());
}

TEST(Entropy, ReadingPastTheEndIsReported) {
  IntEncoder enc(1, 14);
  for (int i = 0; i < 1000; ++i) enc.put(0, static_cast<uint64_t>(i % 50));
  const auto bytes = enc.finish();
  IntDecoder dec(bytes, 1, 14);
  for (int i = 0; i < 1000; ++i) dec.get(0);
  for (int i = 0; i < 64; ++i) dec.get(0);  // more symbols than were written
  EXPECT_THROW(dec.check_end(), CorruptData);
}

TEST(Entropy, TablesThatDoNotSumToTheScaleAreRefused) {
  IntEncoder enc(1, 14);
  for (int i = 0; i < 100; ++i) enc.put(0, static_cast<uint64_t>(i % 3));
  const auto bytes = enc.finish();
  // The same stream read at another precision: its frequencies sum to 2^14, not 2^12.
  EXPECT_THROW(IntDecoder(bytes, 1, 12), CorruptData);
}

}  // namespace
