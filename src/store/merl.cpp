// MERL .binary reading and writing.
#include "gonio/store/merl.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio::store {

namespace {
int32_t le_i32(const uint8_t* p) {
  return static_cast<int32_t>(static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
                              static_cast<uint32_t>(p[2]) << 16 |
                              static_cast<uint32_t>(p[3]) << 24);
}
double le_f64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return std::bit_cast<double>(v);
}

void check_header(const uint8_t* h, std::size_t file_size, const std::string& source) {
  const int32_t a = le_i32(h), b = le_i32(h + 4), c = le_i32(h + 8);
  if (a != merl::kThetaH || b != merl::kThetaD || c != merl::kPhiD)
    throw Error(source + ": MERL dimensions " + std::to_string(a) + " x " + std::to_string(b) +
                " x " + std::to_string(c) + ", expected 90 x 90 x 180");
  if (file_size != kMerlFileSize)
    throw Error(source + ": MERL file is " + std::to_string(file_size) + " bytes, expected " +
                std::to_string(kMerlFileSize) + (file_size < kMerlFileSize ? " (truncated)" : ""));
}

IsotropicTable table_from_body(const uint8_t* body, const std::string& source) {
  IsotropicTable t = IsotropicTable::make(rgb_channels());
  const std::size_t n = merl::kCells;
  for (std::size_t c = 0; c < 3; ++c) {
    double* out = t.values[c].data();
    const uint8_t* in = body + c * n * 8;
    for (std::size_t i = 0; i < n; ++i) {
      const double v = le_f64(in + 8 * i);
      if (std::isnan(v) || std::isinf(v))
        throw Error(source + ": MERL cell " + std::to_string(i) + " of channel " +
                    t.channels[c].name + " is not a finite number");
      out[i] = v < 0 ? -1.0 : v * kMerlScale[c];
    }
  }
  return t;
}
}  // namespace

IsotropicTable parse_merl(std::span<const uint8_t> bytes, const std::string& source) {
  if (bytes.size() < 12)
    throw Error(source + ": MERL file too short for its header (" + std::to_string(bytes.size()) +
                " bytes)");
  check_header(bytes.data(), bytes.size(), source);
  return table_from_body(bytes.data() + 12, source);
}

IsotropicTable read_merl(const std::filesystem::path& path) {
  const std::string source = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(source + ": cannot open file");
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(source + ": cannot determine the file size");
  uint8_t header[12];
  if (!in.read(reinterpret_cast<char*>(header), 12))
    throw Error(source + ": MERL file too short for its header");
  check_header(header, static_cast<std::size_t>(size), source);
  std::vector<uint8_t> body(kMerlFileSize - 12);
  if (!in.read(reinterpret_cast<char*>(body.data()), static_cast<std::streamsize>(body.size())))
    throw Error(source + ": MERL file truncated while reading");
  return table_from_body(body.data(), source);
}

std::vector<uint8_t> format_merl(const IsotropicTable& t) {
  t.check_shape();
  if (!t.is_merl_layout())
    throw Error(
        "MERL files hold a 90 x 90 x 180 table with the square-root theta_h mapping; this "
        "table is " +
        std::to_string(t.n_theta_h) + " x " + std::to_string(t.n_theta_d) + " x " +
        std::to_string(t.n_phi_d));
  if (t.channels.size() != 3 && t.channels.size() != 1)
    throw Error("MERL files hold 3 channels; the table has " + std::to_string(t.channels.size()));
  std::vector<uint8_t> out(kMerlFileSize);
  auto put_i32 = [&](std::size_t at, int32_t v) {
    for (int i = 0; i < 4; ++i)
      out[at + i] = static_cast<uint8_t>(static_cast<uint32_t>(v) >> (8 * i));
  };
  put_i32(0, merl::kThetaH);
  put_i32(4, merl::kThetaD);
  put_i32(8, merl::kPhiD);
  const std::size_t n = merl::kCells;
  for (std::size_t c = 0; c < 3; ++c) {
    const auto& src = t.values[t.channels.size() == 3 ? c : 0];
    uint8_t* o = out.data() + 12 + c * n * 8;
    for (std::size_t i = 0; i < n; ++i) {
      const double v = cell_valid(src[i]) ? src[i] / kMerlScale[c] : -1.0;
      const uint64_t b = std::bit_cast<uint64_t>(v);
      for (int k = 0; k < 8; ++k) o[8 * i + k] = static_cast<uint8_t>(b >> (8 * k));
    }
  }
  return out;
}

void write_merl(const std::filesystem::path& path, const IsotropicTable& t) {
  const auto bytes = format_merl(t);
  write_output_file(path,
                    std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace gonio::store
