// The channel list of table and sample payloads: count, then per channel its name and
// optional wavelength (format.hpp).
#include "format.hpp"

namespace gonio::store::codec {

void write_channels(ByteWriter& w, const std::vector<Channel>& ch) {
  w.varint(ch.size());
  for (const auto& c : ch) {
    w.varint(c.name.size());
    w.bytes({reinterpret_cast<const uint8_t*>(c.name.data()), c.name.size()});
    w.u8(c.wavelength_nm ? 1 : 0);
    w.f64(c.wavelength_nm.value_or(0.0));
  }
}

std::vector<Channel> read_channels(ByteReader& r) {
  const uint64_t n = r.varint();
  if (n == 0 || n > 1024) throw CorruptData("implausible channel count");
  std::vector<Channel> ch;
  for (uint64_t i = 0; i < n; ++i) {
    const uint64_t len = r.varint();
    if (len > 256) throw CorruptData("channel name too long");
    const auto b = r.bytes(static_cast<std::size_t>(len));
    Channel c;
    c.name.assign(b.begin(), b.end());
    const uint8_t has = r.u8();
    const double wl = r.f64();
    if (has) c.wavelength_nm = wl;
    ch.push_back(std::move(c));
  }
  return ch;
}

}  // namespace gonio::store::codec
