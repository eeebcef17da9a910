// The session journal: record framing, CRC32, recovery scan and the appending writer.
#include "gonio/acquisition/journal.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <cerrno>
#include <cstring>
#include <fstream>

#include "gonio/core/error.hpp"

namespace gonio::acquisition {

namespace {

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

constexpr char kJournalMagic[8] = {'G', 'O', 'N', 'I', 'O', 'J', 'N', 'L'};
constexpr std::uint32_t kJournalVersion = 1;
constexpr std::uint8_t kSampleRecordType = 1;

void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put_u64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void put_f64(std::vector<std::uint8_t>& out, double v) {
  put_u64(out, std::bit_cast<std::uint64_t>(v));
}

std::uint32_t get_u32(std::span<const std::uint8_t> in, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(in[at + i]) << (8 * i);
  return v;
}
std::uint64_t get_u64(std::span<const std::uint8_t> in, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(in[at + i]) << (8 * i);
  return v;
}
double get_f64(std::span<const std::uint8_t> in, std::size_t at) {
  return std::bit_cast<double>(get_u64(in, at));
}

std::size_t payload_size(std::size_t channels) {
  return 1 + 3 + 4 + 8 + 8 + 4 * 8 + channels * 16;
}

std::vector<std::uint8_t> journal_header(std::size_t channels) {
  std::vector<std::uint8_t> h(kJournalMagic, kJournalMagic + 8);
  put_u32(h, kJournalVersion);
  put_u32(h, static_cast<std::uint32_t>(channels));
  return h;
}

std::string errno_text() {
  return std::strerror(errno);
}

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc) {
  crc = ~crc;
  for (std::uint8_t b : data) crc = kCrcTable[(crc ^ b) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

std::vector<std::uint8_t> encode_record(const SampleRecord& r) {
  if (r.range_w.size() != r.reading_w.size())
    throw Error("journal record: ranges and readings differ in count");
  std::vector<std::uint8_t> p;
  p.reserve(payload_size(r.reading_w.size()));
  p.push_back(kSampleRecordType);
  p.push_back(0);
  p.push_back(0);
  p.push_back(0);
  put_u32(p, static_cast<std::uint32_t>(r.reading_w.size()));
  put_u64(p, r.index);
  put_u64(p, static_cast<std::uint64_t>(r.rig_time_ns));
  put_f64(p, r.encoder.omega);
  put_f64(p, r.encoder.tau);
  put_f64(p, r.encoder.phi);
  put_f64(p, r.encoder.delta);
  for (std::size_t c = 0; c < r.reading_w.size(); ++c) {
    put_f64(p, r.range_w[c]);
    put_f64(p, r.reading_w[c]);
  }
  // The attempt count rides in the three spare bytes after the type.
  p[1] = static_cast<std::uint8_t>(r.attempts & 0xFF);
  p[2] = static_cast<std::uint8_t>((r.attempts >> 8) & 0xFF);
  p[3] = static_cast<std::uint8_t>((r.attempts >> 16) & 0xFF);

  std::vector<std::uint8_t> framed;
  framed.reserve(kRecordHeaderSize + p.size());
  put_u32(framed, kRecordMagic);
  put_u32(framed, static_cast<std::uint32_t>(p.size()));
  put_u32(framed, crc32(p));
  framed.insert(framed.end(), p.begin(), p.end());
  return framed;
}

SampleRecord decode_record(std::span<const std::uint8_t> p, std::size_t channels) {
  if (p.size() != payload_size(channels))
    throw Error("journal record has " + std::to_string(p.size()) + " bytes, expected " +
                std::to_string(payload_size(channels)));
  if (p[0] != kSampleRecordType)
    throw Error("journal record has unknown type " + std::to_string(p[0]));
  if (get_u32(p, 4) != channels) throw Error("journal record has the wrong channel count");
  SampleRecord r;
  r.attempts =
      p[1] | (static_cast<std::uint32_t>(p[2]) << 8) | (static_cast<std::uint32_t>(p[3]) << 16);
  r.index = get_u64(p, 8);
  r.rig_time_ns = static_cast<std::int64_t>(get_u64(p, 16));
  r.encoder.omega = get_f64(p, 24);
  r.encoder.tau = get_f64(p, 32);
  r.encoder.phi = get_f64(p, 40);
  r.encoder.delta = get_f64(p, 48);
  for (std::size_t c = 0; c < channels; ++c) {
    r.range_w.push_back(get_f64(p, 56 + 16 * c));
    r.reading_w.push_back(get_f64(p, 64 + 16 * c));
  }
  return r;
}

JournalScan scan_journal(const std::filesystem::path& path, std::size_t channels) {
  JournalScan scan;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return scan;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open journal");
  std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(in)),
                                 std::istreambuf_iterator<char>());
  if (data.size() < kJournalHeaderSize) {
    // A crash while creating the file: nothing was recorded yet.
    if (!data.empty()) {
      scan.torn = 1;
      scan.problems.push_back("journal header is incomplete (" + std::to_string(data.size()) +
                              " bytes); starting it again");
    }
    return scan;
  }
  const std::span<const std::uint8_t> all(data);
  if (std::memcmp(data.data(), kJournalMagic, 8) != 0)
    throw Error(path.string() + ": not a gonio journal (bad magic)");
  if (get_u32(all, 8) != kJournalVersion)
    throw Error(path.string() + ": journal version " + std::to_string(get_u32(all, 8)) +
                " is not supported");
  if (get_u32(all, 12) != channels)
    throw Error(path.string() + ": journal has " + std::to_string(get_u32(all, 12)) +
                " channels, the session " + std::to_string(channels));

  auto valid_at = [&](std::size_t pos, SampleRecord* out) {
    if (pos + kRecordHeaderSize > data.size()) return false;
    if (get_u32(all, pos) != kRecordMagic) return false;
    const std::uint32_t len = get_u32(all, pos + 4);
    if (len > kMaxRecordPayload || pos + kRecordHeaderSize + len > data.size()) return false;
    const auto payload = all.subspan(pos + kRecordHeaderSize, len);
    if (crc32(payload) != get_u32(all, pos + 8)) return false;
    try {
      SampleRecord r = decode_record(payload, channels);
      if (out) *out = std::move(r);
    } catch (const Error&) {
      return false;
    }
    return true;
  };

  std::size_t pos = kJournalHeaderSize;
  scan.valid_end = pos;
  while (pos < data.size()) {
    SampleRecord r;
    if (valid_at(pos, &r)) {
      scan.records.push_back(std::move(r));
      pos += kRecordHeaderSize + get_u32(all, pos + 4);
      scan.valid_end = pos;
      continue;
    }
    // Damage: find the next intact record, if any.
    std::size_t next = pos + 1;
    while (next < data.size() && !valid_at(next, nullptr)) ++next;
    const bool complete_frame = pos + kRecordHeaderSize <= data.size() &&
                                get_u32(all, pos) == kRecordMagic &&
                                get_u32(all, pos + 4) <= kMaxRecordPayload &&
                                pos + kRecordHeaderSize + get_u32(all, pos + 4) <= data.size();
    if (next >= data.size() && !complete_frame) {
      ++scan.torn;
      scan.problems.push_back("torn record at byte " + std::to_string(pos) + " (" +
                              std::to_string(data.size() - pos) + " bytes) dropped");
    } else {
      ++scan.corrupted;
      scan.problems.push_back("corrupted record at byte " + std::to_string(pos) + " (" +
                              std::to_string(next - pos) + " bytes) skipped");
    }
    pos = next;
  }
  return scan;
}

JournalWriter::JournalWriter(const std::filesystem::path& path, std::size_t channels,
                             JournalSyncPolicy policy, std::uint64_t truncate_to)
    : path_(path),
      channels_(channels),
      policy_(policy),
      last_sync_(std::chrono::steady_clock::now()) {
  std::error_code ec;
  const bool fresh = !std::filesystem::exists(path, ec) || truncate_to < kJournalHeaderSize;
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(path.string() + ": cannot open journal: " + errno_text());
  const off_t keep = fresh ? 0 : static_cast<off_t>(truncate_to);
  if (::ftruncate(fd_, keep) != 0) {
    const std::string why = errno_text();
    ::close(fd_);
    throw Error(path.string() + ": cannot truncate journal: " + why);
  }
  if (::lseek(fd_, keep, SEEK_SET) < 0) {
    ::close(fd_);
    throw Error(path.string() + ": cannot seek in journal: " + errno_text());
  }
  if (fresh) {
    const auto header = journal_header(channels);
    if (::write(fd_, header.data(), header.size()) != static_cast<ssize_t>(header.size())) {
      const std::string why = errno_text();
      ::close(fd_);
      throw Error(path.string() + ": cannot write journal header: " + why);
    }
  }
  ::fsync(fd_);
  // Make the file's directory entry durable too.
  const auto dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) {
    ::fdatasync(fd_);
    ::close(fd_);
  }
}

void JournalWriter::append(const SampleRecord& r) {
  if (r.reading_w.size() != channels_)
    throw Error(path_.string() + ": record has the wrong channel count");
  const auto framed = encode_record(r);
  std::size_t done = 0;
  while (done < framed.size()) {
    const ssize_t n = ::write(fd_, framed.data() + done, framed.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error(path_.string() + ": cannot append to journal: " + errno_text());
    }
    done += static_cast<std::size_t>(n);
  }
  ++unsynced_;
  const auto now = std::chrono::steady_clock::now();
  if (unsynced_ >= policy_.every_records ||
      (policy_.interval.count() > 0 && now - last_sync_ >= policy_.interval))
    sync();
}

void JournalWriter::sync() {
  if (unsynced_ == 0) return;
  if (::fdatasync(fd_) != 0) throw Error(path_.string() + ": cannot sync journal: " + errno_text());
  unsynced_ = 0;
  last_sync_ = std::chrono::steady_clock::now();
}

}  // namespace gonio::acquisition
