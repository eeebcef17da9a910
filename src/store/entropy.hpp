// Entropy coding used by the store codecs: a static-model rANS coder with per-context frequency
// tables over a bucketed integer alphabet, a raw bit stream for the bucket's extra bits, an
// adaptive binary range coder (for validity masks), and little-endian byte helpers. Every reader
// is bounds-checked: malformed input sets a flag or throws CorruptData, never reads out of range.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace gonio::store::detail {

// Thrown by the low-level decoders; callers turn it into gonio::Error naming the file.
struct CorruptData : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ---- byte buffers ---------------------------------------------------------------------------

class ByteWriter {
 public:
  void u8(uint8_t v) { buf_.push_back(v); }
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) buf_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) buf_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void i16(int16_t v) {
    u8(static_cast<uint8_t>(static_cast<uint16_t>(v)));
    u8(static_cast<uint8_t>(static_cast<uint16_t>(v) >> 8));
  }
  void f64(double v) { u64(std::bit_cast<uint64_t>(v)); }
  void varint(uint64_t v) {
    while (v >= 0x80) {
      buf_.push_back(static_cast<uint8_t>(v | 0x80));
      v >>= 7;
    }
    buf_.push_back(static_cast<uint8_t>(v));
  }
  void bytes(std::span<const uint8_t> b) { buf_.insert(buf_.end(), b.begin(), b.end()); }
  // A length-prefixed block.
  void block(std::span<const uint8_t> b) {
    u64(b.size());
    bytes(b);
  }
  std::vector<uint8_t>& data() { return buf_; }

 private:
  std::vector<uint8_t> buf_;
};

class ByteReader {
 public:
  explicit ByteReader(std::span<const uint8_t> b) : b_(b) {}
  std::size_t remaining() const { return b_.size() - pos_; }
  void need(std::size_t n) const {
    if (n > remaining()) throw CorruptData("truncated data");
  }
  uint8_t u8() {
    need(1);
    return b_[pos_++];
  }
  uint32_t u32() {
    need(4);
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(b_[pos_ + i]) << (8 * i);
    pos_ += 4;
    return v;
  }
  uint64_t u64() {
    need(8);
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(b_[pos_ + i]) << (8 * i);
    pos_ += 8;
    return v;
  }
  int32_t i32() { return static_cast<int32_t>(u32()); }
  int16_t i16() {
    need(2);
    const auto v = static_cast<uint16_t>(b_[pos_] | (b_[pos_ + 1] << 8));
    pos_ += 2;
    return static_cast<int16_t>(v);
  }
  double f64() { return std::bit_cast<double>(u64()); }
  uint64_t varint() {
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const uint8_t c = u8();
      v |= static_cast<uint64_t>(c & 0x7f) << shift;
      if (!(c & 0x80)) return v;
    }
    throw CorruptData("malformed variable-length integer");
  }
  std::span<const uint8_t> bytes(std::size_t n) {
    need(n);
    auto s = b_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  std::span<const uint8_t> block() {
    const uint64_t n = u64();
    if (n > remaining()) throw CorruptData("block length exceeds the data");
    return bytes(static_cast<std::size_t>(n));
  }

 private:
  std::span<const uint8_t> b_;
  std::size_t pos_ = 0;
};

// ---- integer alphabet -----------------------------------------------------------------------
// A non-negative integer z is a symbol z when z < kDirect, else symbol kDirect + b followed by
// b raw bits, where v = z - kDirect + 1 has its top bit at position b.

inline constexpr int kDirect = 64;
inline constexpr int kAlphabet = kDirect + 64;
inline constexpr int kProbBits = 12;

inline uint64_t zigzag(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
inline int64_t unzigzag(uint64_t z) {
  return static_cast<int64_t>(z >> 1) ^ -static_cast<int64_t>(z & 1);
}

struct SymbolCode {
  uint32_t symbol;
  uint32_t nbits;
  uint64_t extra;
};
inline SymbolCode symbol_of(uint64_t z) {
  if (z < kDirect) return {static_cast<uint32_t>(z), 0, 0};
  const uint64_t v = z - kDirect + 1;
  const auto b = static_cast<uint32_t>(63 - std::countl_zero(v));
  return {kDirect + b, b, v - (uint64_t{1} << b)};
}

// ---- raw bits -------------------------------------------------------------------------------

class BitWriter {
 public:
  void put(uint64_t v, uint32_t n) {
    while (n > 0) {
      const uint32_t take = n > 32 ? 32 : n;
      const uint64_t part = v & ((uint64_t{1} << take) - 1);
      acc_ |= part << fill_;
      fill_ += take;
      v >>= take;
      n -= take;
      while (fill_ >= 8) {
        out_.push_back(static_cast<uint8_t>(acc_));
        acc_ >>= 8;
        fill_ -= 8;
      }
    }
  }
  std::vector<uint8_t> finish() {
    if (fill_ > 0) out_.push_back(static_cast<uint8_t>(acc_));
    acc_ = 0;
    fill_ = 0;
    return std::move(out_);
  }

 private:
  std::vector<uint8_t> out_;
  uint64_t acc_ = 0;
  uint32_t fill_ = 0;
};

class BitReader {
 public:
  explicit BitReader(std::span<const uint8_t> b) : b_(b) {}
  uint64_t get(uint32_t n) {
    uint64_t v = 0;
    uint32_t done = 0;
    while (done < n) {
      const uint32_t take = (n - done) > 32 ? 32 : (n - done);
      refill();
      if (fill_ < take) {
        overrun_ = true;
        return 0;
      }
      v |= (acc_ & ((uint64_t{1} << take) - 1)) << done;
      acc_ >>= take;
      fill_ -= take;
      done += take;
    }
    return v;
  }
  bool overrun() const { return overrun_; }

 private:
  void refill() {
    while (fill_ <= 56 && pos_ < b_.size()) {
      acc_ |= static_cast<uint64_t>(b_[pos_++]) << fill_;
      fill_ += 8;
    }
  }
  std::span<const uint8_t> b_;
  std::size_t pos_ = 0;
  uint64_t acc_ = 0;
  uint32_t fill_ = 0;
  bool overrun_ = false;
};

// ---- static rANS over contexts --------------------------------------------------------------

struct FrequencyTable {
  std::array<uint32_t, kAlphabet> freq{};
  std::array<uint32_t, kAlphabet> start{};
};

// Scales counts to sum `scale`, every present symbol keeping a non-zero frequency.
FrequencyTable normalise_counts(const std::array<uint64_t, kAlphabet>& counts, uint32_t scale);
void write_table(ByteWriter& w, const FrequencyTable& t);
FrequencyTable read_table(ByteReader& r, uint32_t scale);

// Encodes (context, value) pairs: symbols through rANS, extra bits into a raw stream.
class IntEncoder {
 public:
  // Probabilities are scaled to 2^prob_bits (at most 16).
  explicit IntEncoder(int contexts, int prob_bits = kProbBits)
      : counts_(contexts), prob_bits_(prob_bits) {}
  void put(int ctx, uint64_t z) {
    const SymbolCode s = symbol_of(z);
    ctx_.push_back(static_cast<uint8_t>(ctx));
    sym_.push_back(static_cast<uint8_t>(s.symbol));
    counts_[ctx][s.symbol]++;
    bits_.put(s.extra, s.nbits);
  }
  void put_signed(int ctx, int64_t v) { put(ctx, zigzag(v)); }
  // Tables, then the rANS bytes, then the raw bits; each a length-prefixed block.
  std::vector<uint8_t> finish();

 private:
  std::vector<std::array<uint64_t, kAlphabet>> counts_;
  int prob_bits_;
  std::vector<uint8_t> ctx_, sym_;
  BitWriter bits_;
};

class IntDecoder {
 public:
  // Parses the tables; throws CorruptData on malformed input.
  IntDecoder(std::span<const uint8_t> data, int contexts, int prob_bits = kProbBits);
  // Symbols alternate between two rANS states so consecutive decodes can overlap.
  [[gnu::always_inline]] uint64_t get(int ctx) { return get(ctx, 0); }
  // Decodes in context ctx0 + k, for a caller that learns k late: the lookup address is formed
  // from ctx0 and the rANS state first, so k adds one step to the decode, not four.
  [[gnu::always_inline]] uint64_t get(int ctx0, uint32_t k) {
    uint32_t& x = x_[which_];
    which_ ^= 1;
    const uint32_t slot = x & slot_mask_;
    const std::size_t first =
        (static_cast<std::size_t>(ctx0) << kBucketBits) + (slot >> bucket_shift_);
    const std::size_t ctx = static_cast<std::size_t>(ctx0) + k;
    // The bucket's first symbol, then on past the symbols that end at or before the slot.
    uint32_t s = bucket_sym_[first + (static_cast<std::size_t>(k) << kBucketBits)];
    const uint32_t* end = ends_.data() + ctx * kAlphabet;
    while (slot >= end[s]) ++s;
    const FrequencyTable& t = tables_[ctx];
    x = t.freq[s] * (x >> prob_bits_) + slot - t.start[s];
    while (x < kRansL) {
      if (pos_ < rans_.size()) {
        x = (x << 8) | rans_[pos_++];
      } else {
        overrun_ = true;
        x = (x << 8) | 0xff;
      }
    }
    if (s < kDirect) return s;
    const uint32_t b = s - kDirect;
    const uint64_t v = (uint64_t{1} << b) + bits_.get(b);
    return v + kDirect - 1;
  }
  [[gnu::always_inline]] int64_t get_signed(int ctx) { return unzigzag(get(ctx)); }
  [[gnu::always_inline]] int64_t get_signed(int ctx0, uint32_t k) { return unzigzag(get(ctx0, k)); }
  // Throws CorruptData when the stream was overrun or did not end where the encoder ended.
  void check_end() const;

  static constexpr uint32_t kRansL = 1u << 23;

 private:
  // Slots map to symbols through 2^kBucketBits buckets per context (a table small enough to stay
  // in cache), each holding the symbol of its first slot.
  static constexpr int kBucketBits = 10;
  std::vector<FrequencyTable> tables_;
  int prob_bits_;
  uint32_t slot_mask_;
  int bucket_shift_;
  std::vector<uint8_t> bucket_sym_;
  std::vector<uint32_t> ends_;  // per context and symbol: start + frequency
  std::span<const uint8_t> rans_;
  std::size_t pos_ = 0;
  uint32_t x_[2] = {0, 0};
  int which_ = 0;
  BitReader bits_;
  bool overrun_ = false;
};

// ---- adaptive binary range coder (LZMA style) -----------------------------------------------

class BinEncoder {
 public:
  void put(uint16_t& p, int bit) {
    const uint32_t bound = (range_ >> 11) * p;
    if (!bit) {
      range_ = bound;
      p = static_cast<uint16_t>(p + ((2048 - p) >> 5));
    } else {
      low_ += bound;
      range_ -= bound;
      p = static_cast<uint16_t>(p - (p >> 5));
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      shift_low();
    }
  }
  std::vector<uint8_t> finish() {
    for (int i = 0; i < 5; ++i) shift_low();
    return std::move(out_);
  }

 private:
  void shift_low() {
    if (static_cast<uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const auto carry = static_cast<uint8_t>(low_ >> 32);
      uint8_t temp = cache_;
      do {
        out_.push_back(static_cast<uint8_t>(temp + carry));
        temp = 0xFF;
      } while (--cache_size_ != 0);
      cache_ = static_cast<uint8_t>(low_ >> 24);
    }
    cache_size_++;
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }
  uint64_t low_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint8_t cache_ = 0;
  uint64_t cache_size_ = 1;
  std::vector<uint8_t> out_;
};

class BinDecoder {
 public:
  explicit BinDecoder(std::span<const uint8_t> b) : b_(b) {
    for (int i = 0; i < 5; ++i) code_ = (code_ << 8) | next();
  }
  int get(uint16_t& p) {
    const uint32_t bound = (range_ >> 11) * p;
    int bit;
    if (code_ < bound) {
      range_ = bound;
      p = static_cast<uint16_t>(p + ((2048 - p) >> 5));
      bit = 0;
    } else {
      code_ -= bound;
      range_ -= bound;
      p = static_cast<uint16_t>(p - (p >> 5));
      bit = 1;
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      code_ = (code_ << 8) | next();
    }
    return bit;
  }
  bool overrun() const { return overrun_ > 4; }

 private:
  uint32_t next() {
    if (pos_ < b_.size()) return b_[pos_++];
    ++overrun_;
    return 0;
  }
  std::span<const uint8_t> b_;
  std::size_t pos_ = 0;
  uint32_t code_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  int overrun_ = 0;
};

}  // namespace gonio::store::detail
