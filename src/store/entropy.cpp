// Static-model rANS with per-context frequency tables (see entropy.hpp).
#include "entropy.hpp"

#include <algorithm>

namespace gonio::store::detail {

FrequencyTable normalise_counts(const std::array<uint64_t, kAlphabet>& counts, uint32_t scale) {
  FrequencyTable t;
  uint64_t total = 0;
  for (auto c : counts) total += c;
  if (total == 0) {
    t.freq[0] = scale;
  } else {
    uint64_t sum = 0;
    for (int s = 0; s < kAlphabet; ++s) {
      if (counts[s] == 0) continue;
      const uint64_t f = std::max<uint64_t>(1, (counts[s] * scale + total / 2) / total);
      t.freq[s] = static_cast<uint32_t>(f);
      sum += f;
    }
    // Fix the total: adjust the most frequent symbols, never dropping one below 1.
    while (sum != scale) {
      int best = 0;
      for (int s = 1; s < kAlphabet; ++s)
        if (t.freq[s] > t.freq[best]) best = s;
      if (sum < scale) {
        t.freq[best] += static_cast<uint32_t>(scale - sum);
        sum = scale;
      } else {
        const uint64_t excess = sum - scale;
        const uint64_t take = std::min<uint64_t>(excess, t.freq[best] - 1);
        t.freq[best] -= static_cast<uint32_t>(std::max<uint64_t>(take, 1));
        sum -= std::max<uint64_t>(take, 1);
      }
    }
  }
  uint32_t start = 0;
  for (int s = 0; s < kAlphabet; ++s) {
    t.start[s] = start;
    start += t.freq[s];
  }
  return t;
}

void write_table(ByteWriter& w, const FrequencyTable& t) {
  int n = 0;
  for (int s = 0; s < kAlphabet; ++s)
    if (t.freq[s]) n = s + 1;
  w.u8(static_cast<uint8_t>(n));
  for (int s = 0; s < n; ++s) w.varint(t.freq[s]);
}

FrequencyTable read_table(ByteReader& r, uint32_t scale) {
  FrequencyTable t;
  const int n = r.u8();
  if (n > kAlphabet) throw CorruptData("frequency table has too many symbols");
  uint64_t sum = 0;
  for (int s = 0; s < n; ++s) {
    const uint64_t f = r.varint();
    if (f > scale) throw CorruptData("frequency out of range");
    t.freq[s] = static_cast<uint32_t>(f);
    sum += f;
  }
  if (sum != scale) throw CorruptData("frequency table does not sum to the scale");
  uint32_t start = 0;
  for (int s = 0; s < kAlphabet; ++s) {
    t.start[s] = start;
    start += t.freq[s];
  }
  return t;
}

std::vector<uint8_t> IntEncoder::finish() {
  std::vector<FrequencyTable> tables;
  tables.reserve(counts_.size());
  const auto scale = uint32_t{1} << prob_bits_;
  for (const auto& c : counts_) tables.push_back(normalise_counts(c, scale));

  std::vector<uint8_t> rev;
  rev.reserve(sym_.size() / 2 + 16);
  // Symbol k uses state k & 1; encoding runs backwards so the decoder reads forwards.
  uint32_t xs[2] = {IntDecoder::kRansL, IntDecoder::kRansL};
  for (std::size_t i = sym_.size(); i-- > 0;) {
    uint32_t& x = xs[i & 1];
    const FrequencyTable& t = tables[ctx_[i]];
    const uint32_t f = t.freq[sym_[i]];
    const uint32_t x_max = ((IntDecoder::kRansL >> prob_bits_) << 8) * f;
    while (x >= x_max) {
      rev.push_back(static_cast<uint8_t>(x & 0xff));
      x >>= 8;
    }
    x = ((x / f) << prob_bits_) + (x % f) + t.start[sym_[i]];
  }
  for (int st = 1; st >= 0; --st)
    for (int k = 3; k >= 0; --k) rev.push_back(static_cast<uint8_t>(xs[st] >> (8 * k)));
  std::reverse(rev.begin(), rev.end());

  ByteWriter w;
  w.varint(tables.size());
  for (const auto& t : tables) write_table(w, t);
  w.block(rev);
  w.block(bits_.finish());
  return std::move(w.data());
}

IntDecoder::IntDecoder(std::span<const uint8_t> data, int contexts, int prob_bits)
    : prob_bits_(prob_bits), slot_mask_((uint32_t{1} << prob_bits) - 1), bits_({}) {
  ByteReader r(data);
  const uint64_t n = r.varint();
  if (n != static_cast<uint64_t>(contexts)) throw CorruptData("unexpected number of contexts");
  tables_.reserve(contexts);
  for (int c = 0; c < contexts; ++c) tables_.push_back(read_table(r, slot_mask_ + 1));
  bucket_shift_ = std::max(0, prob_bits_ - kBucketBits);
  bucket_sym_.assign(static_cast<std::size_t>(contexts) << kBucketBits, 0);
  ends_.resize(static_cast<std::size_t>(contexts) * kAlphabet);
  for (int c = 0; c < contexts; ++c) {
    const FrequencyTable& t = tables_[c];
    uint8_t* bucket = bucket_sym_.data() + (static_cast<std::size_t>(c) << kBucketBits);
    uint32_t* end = ends_.data() + static_cast<std::size_t>(c) * kAlphabet;
    for (int s = 0; s < kAlphabet; ++s) {
      end[s] = t.start[s] + t.freq[s];
      if (t.freq[s] == 0) continue;
      // Buckets whose first slot lies in this symbol's range.
      const uint32_t first = (t.start[s] + (1u << bucket_shift_) - 1) >> bucket_shift_;
      const uint32_t last = (end[s] - 1) >> bucket_shift_;
      for (uint32_t b = first; b <= last && b < (1u << kBucketBits); ++b)
        bucket[b] = static_cast<uint8_t>(s);
    }
  }
  rans_ = r.block();
  bits_ = BitReader(r.block());
  if (rans_.size() < 8) throw CorruptData("entropy stream too short");
  for (int st = 0; st < 2; ++st) {
    const uint8_t* b = rans_.data() + 4 * st;
    x_[st] = static_cast<uint32_t>(b[0]) | static_cast<uint32_t>(b[1]) << 8 |
             static_cast<uint32_t>(b[2]) << 16 | static_cast<uint32_t>(b[3]) << 24;
  }
  pos_ = 8;
}

void IntDecoder::check_end() const {
  if (overrun_ || bits_.overrun()) throw CorruptData("entropy stream overrun");
  if (x_[0] != kRansL || x_[1] != kRansL || pos_ != rans_.size())
    throw CorruptData("entropy stream inconsistent");
}

}  // namespace gonio::store::detail
