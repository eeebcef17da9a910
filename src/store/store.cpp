// The OpenEXR container of the store: part 0 "gonio" carries the version and metadata; each
// payload part carries coded bytes in a UINT channel "payload" of a scanline image.
#include "gonio/store/store.hpp"

#include <IexBaseExc.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputPart.h>
#include <ImfIntAttribute.h>
#include <ImfMultiPartInputFile.h>
#include <ImfMultiPartOutputFile.h>
#include <ImfOutputPart.h>
#include <ImfPartType.h>
#include <ImfStringAttribute.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <utility>

#include "gonio/core/error.hpp"
#include "gonio/core/json_file.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio::store {

namespace {

constexpr int kRowWords = 16384;  // wide rows: few chunks, little per-row overhead
const char* const kPayloadChannel = "payload";

uint32_t crc32(const std::vector<uint8_t>& b) {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (uint8_t x : b) c = table[(c ^ x) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::vector<uint32_t> to_words(const std::vector<uint8_t>& b) {
  std::vector<uint32_t> w((b.size() + 3) / 4, 0);
  for (std::size_t i = 0; i < b.size(); ++i)
    w[i / 4] |= static_cast<uint32_t>(b[i]) << (8 * (i % 4));
  return w;
}

struct Payload {
  std::string kind;
  std::vector<uint8_t> bytes;
  nlohmann::json summary, precision;
};

Imf::Header payload_header(const Payload& p, int width, int height) {
  Imf::Header h(width, height);
  // Multi-part files share the display window; part 0 is 1 x 1.
  h.displayWindow() = Imath::Box2i(Imath::V2i(0, 0), Imath::V2i(0, 0));
  h.setName(p.kind);
  h.setType(Imf::SCANLINEIMAGE);
  h.compression() = Imf::NO_COMPRESSION;
  h.channels().insert(kPayloadChannel, Imf::Channel(Imf::UINT));
  h.insert("gonio.kind", Imf::StringAttribute(p.kind));
  h.insert("gonio.payload_bytes", Imf::IntAttribute(static_cast<int>(p.bytes.size())));
  h.insert("gonio.payload_crc32", Imf::IntAttribute(static_cast<int>(crc32(p.bytes))));
  h.insert("gonio.summary", Imf::StringAttribute(p.summary.dump()));
  h.insert("gonio.precision", Imf::StringAttribute(p.precision.dump()));
  return h;
}

const std::string* string_attr(const Imf::Header& h, const char* name) {
  const auto* a = h.findTypedAttribute<Imf::StringAttribute>(name);
  return a ? &a->value() : nullptr;
}

nlohmann::json parse_json_attr(const Imf::Header& h, const char* name, const std::string& source) {
  const std::string* s = string_attr(h, name);
  if (!s) return nullptr;
  try {
    return nlohmann::json::parse(*s);
  } catch (const std::exception&) {
    throw Error(source + ": attribute " + name + " is not valid JSON");
  }
}

// Reads one part's payload bytes, checking sizes against the file before allocating.
std::vector<uint8_t> read_payload(Imf::MultiPartInputFile& file, int index,
                                  std::uintmax_t file_size, const std::string& source) {
  const Imf::Header& h = file.header(index);
  const auto* bytes_attr = h.findTypedAttribute<Imf::IntAttribute>("gonio.payload_bytes");
  if (!bytes_attr || bytes_attr->value() < 0)
    throw Error(source + ": part " + std::to_string(index) + " has no payload size");
  const auto n = static_cast<std::size_t>(bytes_attr->value());
  const Imath::Box2i dw = h.dataWindow();
  const long long w = static_cast<long long>(dw.max.x) - dw.min.x + 1;
  const long long ht = static_cast<long long>(dw.max.y) - dw.min.y + 1;
  if (w <= 0 || ht <= 0 || w > (1 << 20) || ht > (1 << 24))
    throw Error(source + ": part " + std::to_string(index) + " has an implausible data window");
  const auto words = static_cast<unsigned long long>(w * ht);
  if (words * 4 > file_size || n > words * 4)
    throw Error(source + ": part " + std::to_string(index) +
                " declares more payload than the file holds (truncated or corrupt)");
  if (!h.channels().findChannel(kPayloadChannel) ||
      h.channels().findChannel(kPayloadChannel)->type != Imf::UINT)
    throw Error(source + ": part " + std::to_string(index) + " has no UINT payload channel");
  std::vector<uint32_t> buf(words);
  Imf::InputPart part(file, index);
  Imf::FrameBuffer fb;
  char* base =
      reinterpret_cast<char*>(buf.data()) -
      (static_cast<long long>(dw.min.y) * w + dw.min.x) * static_cast<long long>(sizeof(uint32_t));
  fb.insert(kPayloadChannel, Imf::Slice(Imf::UINT, base, sizeof(uint32_t), sizeof(uint32_t) * w));
  part.setFrameBuffer(fb);
  part.readPixels(dw.min.y, dw.max.y);
  std::vector<uint8_t> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<uint8_t>(buf[i / 4] >> (8 * (i % 4)));
  const auto* crc = h.findTypedAttribute<Imf::IntAttribute>("gonio.payload_crc32");
  if (crc && static_cast<uint32_t>(crc->value()) != crc32(out))
    throw Error(source + ": part " + std::to_string(index) + " (" + h.name() +
                ") fails its checksum: the file is damaged");
  return out;
}

// An OpenEXR input stream over bytes already in memory.
class MemoryIStream final : public Imf::IStream {
 public:
  MemoryIStream(std::span<const uint8_t> bytes, const std::string& name)
      : Imf::IStream(name.c_str()), bytes_(bytes) {}
  bool read(char c[], int n) override {
    if (n < 0 || static_cast<uint64_t>(n) > bytes_.size() - pos_)
      throw IEX_NAMESPACE::InputExc("unexpected end of file");
    if (n > 0) std::memcpy(c, bytes_.data() + pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<uint64_t>(n);
    return pos_ < bytes_.size();
  }
  uint64_t tellg() override { return pos_; }
  void seekg(uint64_t pos) override { pos_ = std::min<uint64_t>(pos, bytes_.size()); }

 private:
  std::span<const uint8_t> bytes_;
  uint64_t pos_ = 0;
};

// Walks the OpenEXR headers (attribute name, type, int32 size, value; a null byte ends a header,
// an empty header ends the list of a multi-part file) and refuses attribute sizes the file cannot
// hold, so the OpenEXR library never allocates more than the file justifies.
void check_exr_headers(std::span<const uint8_t> b, const std::string& source) {
  auto fail = [&](const std::string& what) {
    throw Error(source + ": not a readable OpenEXR store file: " + what);
  };
  if (b.size() < 8 || !looks_like_exr(b.data(), b.size())) fail("no OpenEXR magic number");
  const uint32_t flags = static_cast<uint32_t>(b[5]) | static_cast<uint32_t>(b[6]) << 8 |
                         static_cast<uint32_t>(b[7]) << 16;
  const bool multipart = (flags & 0x10) != 0;                   // bit 12 of the version field
  const std::size_t max_name = (flags & 0x04) != 0 ? 255 : 31;  // bit 10: long names
  std::size_t pos = 8;
  auto read_name = [&](const char* what) {
    const std::size_t start = pos;
    while (pos < b.size() && b[pos] != 0) ++pos;
    if (pos >= b.size()) fail(std::string("header truncated in an attribute ") + what);
    if (pos - start > max_name)
      fail(std::string("attribute ") + what + " longer than " + std::to_string(max_name) +
           " bytes");
    ++pos;
    return std::string(reinterpret_cast<const char*>(b.data()) + start, pos - 1 - start);
  };
  for (int header = 0;; ++header) {
    if (pos >= b.size()) fail("header truncated");
    if (b[pos] == 0) {  // end of the header list (multi-part) or an empty header
      if (multipart && header > 0) return;
      fail("empty header");
    }
    while (true) {
      if (pos >= b.size()) fail("header truncated");
      if (b[pos] == 0) {
        ++pos;
        break;
      }
      const std::string name = read_name("name");
      const std::string type = read_name("type");
      if (b.size() - pos < 4) fail("header truncated in attribute '" + name + "'");
      const int32_t size = static_cast<int32_t>(
          static_cast<uint32_t>(b[pos]) | static_cast<uint32_t>(b[pos + 1]) << 8 |
          static_cast<uint32_t>(b[pos + 2]) << 16 | static_cast<uint32_t>(b[pos + 3]) << 24);
      pos += 4;
      if (size < 0 || static_cast<std::size_t>(size) > b.size() - pos)
        fail("attribute '" + name + "' declares " + std::to_string(size) +
             " bytes, more than the file holds (truncated or corrupt)");
      // The library reads fixed-size and self-delimiting values by their type, not by the
      // declared size; a mismatch would desynchronise it from this walk.
      static const std::pair<const char*, int> kFixed[] = {{"int", 4},
                                                           {"float", 4},
                                                           {"double", 8},
                                                           {"box2i", 16},
                                                           {"box2f", 16},
                                                           {"v2i", 8},
                                                           {"v2f", 8},
                                                           {"v2d", 16},
                                                           {"v3i", 12},
                                                           {"v3f", 12},
                                                           {"v3d", 24},
                                                           {"m33f", 36},
                                                           {"m33d", 72},
                                                           {"m44f", 64},
                                                           {"m44d", 128},
                                                           {"compression", 1},
                                                           {"lineOrder", 1},
                                                           {"envmap", 1},
                                                           {"deepImageState", 1},
                                                           {"tiledesc", 9},
                                                           {"rational", 8},
                                                           {"timecode", 8},
                                                           {"keycode", 28},
                                                           {"chromaticities", 32}};
      for (const auto& [t, n] : kFixed)
        if (type == t && size != n)
          fail("attribute '" + name + "' of type " + type + " declares " + std::to_string(size) +
               " bytes, not " + std::to_string(n));
      if (type == "chlist") {  // entries: name, 16 bytes; a null name ends the list
        std::size_t q = pos;
        const std::size_t end = pos + static_cast<std::size_t>(size);
        while (q < end && b[q] != 0) {
          while (q < end && b[q] != 0) ++q;
          q += 1 + 16;
        }
        if (q + 1 != end) fail("channel list '" + name + "' does not match its declared size");
      }
      if (type == "preview") {
        if (size < 8) fail("preview attribute too short");
        const auto pw = static_cast<uint64_t>(
            static_cast<uint32_t>(b[pos]) | static_cast<uint32_t>(b[pos + 1]) << 8 |
            static_cast<uint32_t>(b[pos + 2]) << 16 | static_cast<uint32_t>(b[pos + 3]) << 24);
        const auto ph = static_cast<uint64_t>(
            static_cast<uint32_t>(b[pos + 4]) | static_cast<uint32_t>(b[pos + 5]) << 8 |
            static_cast<uint32_t>(b[pos + 6]) << 16 | static_cast<uint32_t>(b[pos + 7]) << 24);
        if (pw * ph * 4 != static_cast<uint64_t>(size) - 8)
          fail("preview image does not match its declared size");
      }
      auto i32_at = [&](std::size_t at) {
        return static_cast<int64_t>(static_cast<int32_t>(
            static_cast<uint32_t>(b[at]) | static_cast<uint32_t>(b[at + 1]) << 8 |
            static_cast<uint32_t>(b[at + 2]) << 16 | static_cast<uint32_t>(b[at + 3]) << 24));
      };
      // The library sizes its tables from the data window and the chunk count: every chunk
      // costs at least an 8-byte offset, and a chunk holds at most 256 scanlines.
      const auto limit = static_cast<int64_t>(b.size()) * 32 + 64;
      if (name == "dataWindow" && type == "box2i" && size == 16) {
        const int64_t w = i32_at(pos + 8) - i32_at(pos) + 1;
        const int64_t h = i32_at(pos + 12) - i32_at(pos + 4) + 1;
        if (w <= 0 || h <= 0 || w > limit || h > limit)
          fail("data window " + std::to_string(w) + " x " + std::to_string(h) +
               " is not justified by the file size");
      }
      if (name == "chunkCount" && type == "int" && size == 4) {
        const int64_t n = i32_at(pos);
        if (n < 0 || n > static_cast<int64_t>(b.size() / 8))
          fail("chunk count " + std::to_string(n) + " is not justified by the file size");
      }
      pos += static_cast<std::size_t>(size);
    }
    if (!multipart) return;
    if (header > 4096) fail("implausible number of parts");
  }
}

std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path.string() + ": cannot open file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  std::vector<uint8_t> bytes(static_cast<std::size_t>(size));
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())))
    throw Error(path.string() + ": read failed");
  return bytes;
}

// The store's parts, as written by write_store, into the file `file_path`.
void write_parts(const std::filesystem::path& file_path, std::vector<Imf::Header>& headers,
                 std::vector<std::vector<uint32_t>>& words) {
  Imf::MultiPartOutputFile file(file_path.c_str(), headers.data(),
                                static_cast<int>(headers.size()));
  {
    Imf::OutputPart part(file, 0);
    float y = 0;
    Imf::FrameBuffer fb;
    fb.insert("Y",
              Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(&y), sizeof(float), sizeof(float)));
    part.setFrameBuffer(fb);
    part.writePixels(1);
  }
  for (std::size_t i = 0; i < words.size(); ++i) {
    Imf::OutputPart part(file, static_cast<int>(i + 1));
    const int width = headers[i + 1].dataWindow().max.x + 1;
    const int height = headers[i + 1].dataWindow().max.y + 1;
    Imf::FrameBuffer fb;
    fb.insert(kPayloadChannel, Imf::Slice(Imf::UINT, reinterpret_cast<char*>(words[i].data()),
                                          sizeof(uint32_t), sizeof(uint32_t) * width));
    part.setFrameBuffer(fb);
    part.writePixels(height);
  }
}

template <class F>
auto exr_guard(const std::string& source, F&& f) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw Error(source + ": not a readable store file (sizes exceed available memory)");
  } catch (const std::exception& e) {
    throw Error(source + ": not a readable OpenEXR store file: " + e.what());
  }
}

void check_version(const Imf::Header& h0, const std::string& source, int& major, int& minor) {
  const auto* ma = h0.findTypedAttribute<Imf::IntAttribute>("gonio.version_major");
  const auto* mi = h0.findTypedAttribute<Imf::IntAttribute>("gonio.version_minor");
  if (!ma) throw Error(source + ": an OpenEXR file but not a gonio store (no gonio.version_major)");
  major = ma->value();
  minor = mi ? mi->value() : 0;
  if (major != kStoreVersionMajor)
    throw Error(source + ": store format version " + std::to_string(major) + "." +
                std::to_string(minor) + " is not supported (this gonio reads version " +
                std::to_string(kStoreVersionMajor) + ".x)");
}

}  // namespace

bool looks_like_exr(const uint8_t* head, std::size_t n) {
  return n >= 4 && head[0] == 0x76 && head[1] == 0x2f && head[2] == 0x31 && head[3] == 0x01;
}

void write_store(const std::filesystem::path& path, const StoreContents& sc,
                 const EncodeOptions& opts) {
  const std::string source = path.string();
  std::vector<Payload> payloads;
  std::vector<Channel> channels;
  if (sc.samples) {
    Payload p{"samples", {}, {}, {}};
    p.bytes = encode_samples(*sc.samples, opts, &p.precision);
    p.summary = {{"count", sc.samples->size()},
                 {"channels", channels_json(sc.samples->channels())},
                 {"has_sigma", sc.samples->has_sigma()}};
    channels = sc.samples->channels();
    payloads.push_back(std::move(p));
  }
  if (sc.isotropic) {
    const auto& t = *sc.isotropic;
    Payload p{"isotropic", {}, {}, {}};
    p.bytes = encode_table(t, opts, &p.precision);
    p.summary = {{"dims", {t.n_theta_h, t.n_theta_d, t.n_phi_d}},
                 {"theta_h_mapping", t.theta_h_mapping == ThetaHMapping::Merl ? "merl" : "linear"},
                 {"channels", channels_json(t.channels)},
                 {"has_sigma", t.has_sigma()}};
    if (channels.empty()) channels = t.channels;
    payloads.push_back(std::move(p));
  }
  if (sc.anisotropic) {
    const auto& t = *sc.anisotropic;
    Payload p{"anisotropic", {}, {}, {}};
    p.bytes = encode_table(t, opts, &p.precision);
    p.summary = {{"dims", {t.n_theta_i, t.n_phi_i, t.n_theta_o, t.n_phi_o}},
                 {"channels", channels_json(t.channels)},
                 {"has_sigma", t.has_sigma()}};
    if (channels.empty()) channels = t.channels;
    payloads.push_back(std::move(p));
  }
  for (const auto& p : payloads)
    if (p.bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw Error(source + ": payload too large for one store part");

  std::vector<Imf::Header> headers;
  Imf::Header h0(1, 1);
  h0.setName("gonio");
  h0.setType(Imf::SCANLINEIMAGE);
  h0.compression() = Imf::NO_COMPRESSION;
  h0.channels().insert("Y", Imf::Channel(Imf::FLOAT));
  h0.insert("gonio.format", Imf::StringAttribute("gonio-store"));
  h0.insert("gonio.version_major", Imf::IntAttribute(kStoreVersionMajor));
  h0.insert("gonio.version_minor", Imf::IntAttribute(kStoreVersionMinor));
  h0.insert("gonio.channels", Imf::StringAttribute(channels_json(channels).dump()));
  nlohmann::json meta = sc.metadata.is_object() ? sc.metadata : nlohmann::json::object();
  if (!meta.contains("units")) meta["units"] = "1/sr";
  for (const auto& [k, v] : meta.items())
    h0.insert("gonio.meta." + k, Imf::StringAttribute(v.dump()));
  headers.push_back(h0);
  std::vector<std::vector<uint32_t>> words;
  for (const auto& p : payloads) {
    words.push_back(to_words(p.bytes));
    auto& w = words.back();
    // As few rows as kRowWords allows, each as short as the rows can be: padding below one word
    // per row.
    const std::size_t n = std::max<std::size_t>(w.size(), 1);
    const int height = static_cast<int>((n + kRowWords - 1) / kRowWords);
    const int width = static_cast<int>((n + height - 1) / height);
    w.resize(static_cast<std::size_t>(width) * std::max(height, 1), 0);
    headers.push_back(payload_header(p, width, std::max(height, 1)));
  }
  write_output_via(path, [&](const std::filesystem::path& tmp) {
    try {
      write_parts(tmp, headers, words);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error(source + ": cannot write the store file: " + e.what());
    }
  });
}

StoreSummary inspect_store(const std::filesystem::path& path) {
  const std::string source = path.string();
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  check_exr_headers(bytes, source);
  return exr_guard(source, [&] {
    MemoryIStream in(bytes, source);
    Imf::MultiPartInputFile file(in);
    StoreSummary s;
    check_version(file.header(0), source, s.version_major, s.version_minor);
    const Imf::Header& h0 = file.header(0);
    for (auto it = h0.begin(); it != h0.end(); ++it) {
      const std::string name = it.name();
      if (name.rfind("gonio.meta.", 0) != 0) continue;
      s.metadata[name.substr(11)] = parse_json_attr(h0, name.c_str(), source);
    }
    for (int i = 1; i < file.parts(); ++i) {
      const Imf::Header& h = file.header(i);
      const std::string* kind = string_attr(h, "gonio.kind");
      if (!kind) continue;
      StorePart p;
      p.kind = *kind;
      if (const auto* b = h.findTypedAttribute<Imf::IntAttribute>("gonio.payload_bytes"))
        p.payload_bytes = static_cast<std::size_t>(std::max(0, b->value()));
      p.summary = parse_json_attr(h, "gonio.summary", source);
      p.precision = parse_json_attr(h, "gonio.precision", source);
      s.parts.push_back(std::move(p));
    }
    return s;
  });
}

namespace {

StoreContents read_parts(Imf::MultiPartInputFile& file, std::uintmax_t file_size,
                         const std::string& source) {
  StoreContents sc;
  int major = 0, minor = 0;
  check_version(file.header(0), source, major, minor);
  const Imf::Header& h0 = file.header(0);
  for (auto it = h0.begin(); it != h0.end(); ++it) {
    const std::string name = it.name();
    if (name.rfind("gonio.meta.", 0) != 0) continue;
    sc.metadata[name.substr(11)] = parse_json_attr(h0, name.c_str(), source);
  }
  for (int i = 1; i < file.parts(); ++i) {
    const std::string* kind = string_attr(file.header(i), "gonio.kind");
    if (!kind) continue;  // parts added by other tools are ignored
    if (*kind != "samples" && *kind != "isotropic" && *kind != "anisotropic") {
      if (minor <= kStoreVersionMinor)
        throw Error(source + ": unknown store part kind '" + *kind + "'");
      continue;
    }
    const auto bytes = read_payload(file, i, file_size, source);
    if (*kind == "samples") {
      sc.samples = decode_samples(bytes, source);
    } else if (*kind == "isotropic") {
      sc.isotropic = decode_isotropic_table(bytes, source);
    } else {
      sc.anisotropic = decode_anisotropic_table(bytes, source);
    }
  }
  return sc;
}

}  // namespace

StoreContents read_store(const std::filesystem::path& path) {
  return parse_store(read_file_bytes(path), path.string());
}

StoreContents parse_store(std::span<const uint8_t> bytes, const std::string& source) {
  check_exr_headers(bytes, source);
  return exr_guard(source, [&] {
    MemoryIStream in(bytes, source);
    Imf::MultiPartInputFile file(in);
    return read_parts(file, bytes.size(), source);
  });
}

}  // namespace gonio::store
