// Compact encodings of tables and scattered samples (see codec.hpp and docs/store-format.md);
// this file holds the table payloads' entry points and headers, the parts live in codec/.
//
// Tables: each channel is quantised (in the log domain, or in quarter steps of each cell's own
// sigma; codec/quantise.hpp, codec/sigma.hpp, codec/planar.cpp), then a 3D integer grid (slices x
// rows x periodic columns) is coded by a per-slice least-squares linear predictor over causal
// neighbours, smoothed boxes of the two previous slices and the previous channel's local steps
// (codec/predictor.hpp, shared by codec/grid_encoder.cpp and codec/grid_decoder.cpp), with
// residuals entropy-coded by rANS in contexts chosen from the neighbouring residual magnitudes
// (and, for smooth data, the prediction's fractional part). Validity (valid / invalid / zero) is
// coded first by an adaptive binary range coder; invalid cells are filled deterministically so
// the predictor always sees values. Sigma is either its own grid or predicted from the decoded
// values and corrected where it drifts. What each table codec version may use is one table,
// kCodecFeatures (codec/format.hpp). Scattered samples: codec/samples.cpp.
#include "gonio/store/codec.hpp"

#include "codec/format.hpp"
#include "codec/planar.hpp"
#include "codec/sigma.hpp"
#include "gonio/store/store.hpp"

namespace gonio::store {

using namespace codec;

namespace {

// The table codec versions this reader decodes are the rows of kCodecFeatures; decode_planar
// follows each payload's row.
void check_table_codec_version(uint8_t v) {
  if (!table_codec_known(v))
    throw CorruptData("payload codec version " + std::to_string(v) +
                      " is not supported (this gonio reads codec versions " +
                      std::to_string(kOldestTableCodec) + " to " + std::to_string(kCodecVersion) +
                      ", store format 1." + std::to_string(kStoreVersionMinor) + ")");
}

uint32_t checked_dim(ByteReader& r) {
  const uint32_t v = r.u32();
  if (v == 0 || v > 65536) throw CorruptData("table dimension out of range");
  return v;
}

}  // namespace

std::vector<uint8_t> encode_table(const IsotropicTable& t, const EncodeOptions& opts,
                                  PrecisionInfo* info) {
  t.check_shape();
  ByteWriter w;
  w.u32(kMagicIso);
  w.u8(kCodecVersion);
  w.u32(static_cast<uint32_t>(t.n_theta_h));
  w.u32(static_cast<uint32_t>(t.n_theta_d));
  w.u32(static_cast<uint32_t>(t.n_phi_d));
  w.u8(static_cast<uint8_t>(t.theta_h_mapping));
  write_channels(w, t.channels);
  const GridDims g{static_cast<uint32_t>(t.n_theta_h), static_cast<uint32_t>(t.n_theta_d),
                   static_cast<uint32_t>(t.n_phi_d)};
  encode_planar(w, g, t.values, t.sigma, opts, info);
  return std::move(w.data());
}

IsotropicTable decode_isotropic_table(std::span<const uint8_t> data, const std::string& source) {
  return guarded(source, "isotropic table", [&] {
    ByteReader r(data);
    if (r.u32() != kMagicIso) throw CorruptData("not an isotropic table payload");
    const uint8_t codec = r.u8();
    check_table_codec_version(codec);
    IsotropicTable t;
    t.n_theta_h = static_cast<int>(checked_dim(r));
    t.n_theta_d = static_cast<int>(checked_dim(r));
    t.n_phi_d = static_cast<int>(checked_dim(r));
    const uint8_t mapping = r.u8();
    if (mapping > 1) throw CorruptData("unknown theta_h mapping");
    t.theta_h_mapping = static_cast<ThetaHMapping>(mapping);
    t.channels = read_channels(r);
    const uint8_t has_sigma = r.u8();
    if (has_sigma > kSigmaFollows) throw CorruptData("bad sigma mode");
    const GridDims g{static_cast<uint32_t>(t.n_theta_h), static_cast<uint32_t>(t.n_theta_d),
                     static_cast<uint32_t>(t.n_phi_d)};
    if (g.cells() * t.channels.size() > max_cells_for(data.size()))
      throw CorruptData("table size not justified by the data length");
    decode_planar(r, g, t.channels.size(), codec, has_sigma, t.values, t.sigma);
    return t;
  });
}

std::vector<uint8_t> encode_table(const AnisotropicTable& t, const EncodeOptions& opts,
                                  PrecisionInfo* info) {
  t.check_shape();
  ByteWriter w;
  w.u32(kMagicAniso);
  w.u8(kCodecVersion);
  for (int n : {t.n_theta_i, t.n_phi_i, t.n_theta_o, t.n_phi_o}) w.u32(static_cast<uint32_t>(n));
  write_channels(w, t.channels);
  const GridDims g{static_cast<uint32_t>(t.n_theta_i * t.n_phi_i),
                   static_cast<uint32_t>(t.n_theta_o), static_cast<uint32_t>(t.n_phi_o)};
  encode_planar(w, g, t.values, t.sigma, opts, info);
  return std::move(w.data());
}

AnisotropicTable decode_anisotropic_table(std::span<const uint8_t> data,
                                          const std::string& source) {
  return guarded(source, "anisotropic table", [&] {
    ByteReader r(data);
    if (r.u32() != kMagicAniso) throw CorruptData("not an anisotropic table payload");
    const uint8_t codec = r.u8();
    check_table_codec_version(codec);
    AnisotropicTable t;
    t.n_theta_i = static_cast<int>(checked_dim(r));
    t.n_phi_i = static_cast<int>(checked_dim(r));
    t.n_theta_o = static_cast<int>(checked_dim(r));
    t.n_phi_o = static_cast<int>(checked_dim(r));
    if (static_cast<uint64_t>(t.n_theta_i) * t.n_phi_i > 65536)
      throw CorruptData("table dimension out of range");
    t.channels = read_channels(r);
    const uint8_t has_sigma = r.u8();
    if (has_sigma > kSigmaFollows) throw CorruptData("bad sigma mode");
    const GridDims g{static_cast<uint32_t>(t.n_theta_i * t.n_phi_i),
                     static_cast<uint32_t>(t.n_theta_o), static_cast<uint32_t>(t.n_phi_o)};
    if (g.cells() * t.channels.size() > max_cells_for(data.size()))
      throw CorruptData("table size not justified by the data length");
    decode_planar(r, g, t.channels.size(), codec, has_sigma, t.values, t.sigma);
    return t;
  });
}

}  // namespace gonio::store
