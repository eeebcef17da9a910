// Private to the store codec: the payload layout's constants (magic numbers, codec versions,
// flags, modes and context counts), the table of the features each table codec version may use,
// the grid dimensions and validity states, and the helpers every part of the codec shares
// (channel lists, size limits, error wrapping). docs/store-format.md describes the layouts.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <new>
#include <string>
#include <vector>

#include "../entropy.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/samples.hpp"

// Loops written without branches get an AVX2 copy, chosen at load time where the processor has
// it; the results are the same (integer and exactly rounded double arithmetic).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GONIO_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define GONIO_VECTOR_CLONES
#endif

namespace gonio::store::codec {

using namespace detail;

constexpr uint32_t kMagicIso = 0x4F534947;      // "GISO"
constexpr uint32_t kMagicAniso = 0x494E4147;    // "GANI"
constexpr uint32_t kMagicSamples = 0x504D5347;  // "GSMP"
// Sample payloads have kept their layout since codec 1 and still carry version 3, so readers of
// store format 1.2 read the samples of newer files.
constexpr uint8_t kSampleCodecVersion = 3;

// ---- what each table codec version may use --------------------------------------------------
// One row per table codec version this reader decodes, oldest first; the last is the version the
// encoder writes, and it uses every feature of its row. Readers ask this table rather than
// comparing version numbers. Versions 1 and 2 (store formats 1.0 and 1.1) used other predictors
// and are not read.
struct CodecFeatures {
  uint8_t version;
  bool mask_row_repeats;     // validity masks say per row whether it repeats the row above
  bool north_first_fills;    // cells that are not valid take the north neighbour first
  bool extended_boxes;       // a channel's box means may average rows extended (kExtendedBoxes)
  bool anchored_edges;       // smoothed edges may average several neighbours (kAnchoredEdges)
  bool row_varying_weights;  // slices may take weights varying along their rows (kVaryingMode)
  bool refined_cells;        // sigma mode 3 carries a stream of half-step refinements
  bool parabola_sigma;       // sigma mode 3 follows a parabola through full windows of 7 cells
};
inline constexpr CodecFeatures kCodecFeatures[] = {
    // version, mask rows, north fills, ext. boxes, anchored, row-varying, refined, parabola
    {3, false, false, false, false, false, false, false},  // store format 1.2
    {4, true, true, true, false, false, false, false},     // store format 1.3
    {5, true, true, true, true, true, true, true},         // store format 1.4
};
constexpr std::size_t kCodecFeatureRows = std::size(kCodecFeatures);
constexpr uint8_t kOldestTableCodec = kCodecFeatures[0].version;
constexpr uint8_t kCodecVersion = kCodecFeatures[kCodecFeatureRows - 1].version;

// Whether this reader decodes table codec `version`.
constexpr bool table_codec_known(uint8_t version) {
  return version >= kOldestTableCodec && version <= kCodecVersion;
}
// The features of a table codec version this reader decodes (table_codec_known).
constexpr const CodecFeatures& codec_features(uint8_t version) {
  return kCodecFeatures[version - kOldestTableCodec];
}
// What the encoder writes.
inline constexpr const CodecFeatures& kWrittenFeatures = codec_features(kCodecVersion);

constexpr bool rows_are_consecutive() {
  for (std::size_t k = 0; k < kCodecFeatureRows; ++k)
    if (kCodecFeatures[k].version != kOldestTableCodec + k) return false;
  return true;
}
static_assert(rows_are_consecutive(), "one row per codec version, oldest first");
static_assert(kWrittenFeatures.mask_row_repeats && kWrittenFeatures.north_first_fills &&
                  kWrittenFeatures.extended_boxes && kWrittenFeatures.anchored_edges &&
                  kWrittenFeatures.row_varying_weights && kWrittenFeatures.refined_cells &&
                  kWrittenFeatures.parabola_sigma,
              "the encoder uses every feature of the version it writes");

// ---- grid payload layout --------------------------------------------------------------------

// Table payloads' rANS probabilities are scaled to 2^14 (sample payloads keep 2^12): finer
// probabilities for the very skewed residuals of smooth tables.
constexpr int kTableProbBits = 14;
// Residual contexts: 0..15 activity ("centred" residual model), 16 edge cells, then 64 for the
// "fraction" model: activity (16) x the prediction's fractional part (4).
constexpr int kEdgeContext = 16;
constexpr int kFractionContexts = 17;
constexpr int kResidualContexts = kFractionContexts + 16 * 4;
// A channel's flags (the first symbol of its predictor table). How its interior residuals are
// formed: against the rounded prediction with activity contexts, or against the prediction's
// floor with its fractional part in the context (much better for smooth data, whose residuals
// are mostly below one step).
constexpr uint8_t kCentred = 0, kFraction = 1;
// Added when the channel's edge cells use the smoothed edge predictor.
constexpr uint8_t kSmoothedEdges = 2;
// With kSmoothedEdges, the edge predictor averages over several neighbours (anchored_edges).
constexpr uint8_t kAnchoredEdges = 8;
constexpr uint8_t kExtendedBoxes = 4;  // box means over rows extended (extend_rows)

// The channel flags a payload of codec version `f` may carry.
constexpr uint8_t allowed_channel_flags(const CodecFeatures& f) {
  return static_cast<uint8_t>(kFraction | kSmoothedEdges | (f.extended_boxes ? kExtendedBoxes : 0) |
                              (f.anchored_edges ? kAnchoredEdges : 0));
}

// Per-slice predictor modes: plain, scaled (neighbours in the cell's sigma units), and
// (row_varying_weights) plain with weights varying along the slice's rows.
constexpr uint8_t kPlainMode = 0, kScaledMode = 1, kVaryingMode = 2;

constexpr int kMaskContexts = 27;
// Cell validity states.
constexpr uint8_t kValid = 0, kInvalid = 1, kZero = 2;
// How a grid gets a channel's validity states.
constexpr uint8_t kMaskCoded = 0, kMaskAsPrevious = 1, kMaskKnown = 2;

struct GridDims {
  uint32_t n0 = 0, n1 = 0, n2 = 0;
  std::size_t slice() const { return static_cast<std::size_t>(n1) * n2; }
  std::size_t cells() const { return slice() * n0; }
};

// Whether every state of a row is kValid, as an OR of the states (kValid is 0): this form
// vectorises, a loop over booleans does not.
inline bool all_valid(const uint8_t* sr, std::size_t n) {
  uint8_t any = 0;
  for (std::size_t i = 0; i < n; ++i) any |= sr[i];
  return any == kValid;
}

// Largest cells x channels a payload of `bytes` may describe: every cell of the first channel's
// validity mask costs at least ~0.02 bit, so anything beyond this is a forged size.
inline std::size_t max_cells_for(std::size_t bytes) {
  return bytes * 400 + (std::size_t{1} << 23);
}

// ---- shared by table and sample payloads ----------------------------------------------------

// A channel list (channels.cpp).
void write_channels(ByteWriter& w, const std::vector<Channel>& ch);
std::vector<Channel> read_channels(ByteReader& r);

// Runs a decoder, turning CorruptData and allocation failures into gonio::Error naming the file
// and what was being read.
template <class F>
auto guarded(const std::string& source, const char* what, F&& f) {
  try {
    return f();
  } catch (const CorruptData& e) {
    throw Error(source + ": corrupt " + what + ": " + e.what());
  } catch (const std::bad_alloc&) {
    throw Error(source + ": corrupt " + what + ": sizes exceed available memory");
  }
}

}  // namespace gonio::store::codec
