// The append-only journal of raw readings of an acquisition session (docs/sessions.md). Each
// record is framed as magic, payload length and CRC32 of the payload, so a torn last record (a
// write cut short by a kill or a power cut) and corrupted records are detected and dropped on
// reading; the samples they held are measured again on resume.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "gonio/acquisition/kinematics.hpp"

namespace gonio::acquisition {

// CRC-32 (IEEE 802.3, reflected, as zlib's crc32).
std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc = 0);

// One measured sample: its index in the plan, the axis angles read back from the encoders after
// the move (rig degrees), and per channel the meter range and the raw reading in watts.
struct SampleRecord {
  std::uint64_t index = 0;
  std::uint32_t attempts = 1;    // readings taken (retries, range changes)
  std::int64_t rig_time_ns = 0;  // session rig time when the sample was complete
  AxisAngles encoder;
  std::vector<double> range_w;
  std::vector<double> reading_w;
};

std::vector<std::uint8_t> encode_record(const SampleRecord& r);
// Throws Error when the payload is not a well-formed sample record of `channels` channels.
SampleRecord decode_record(std::span<const std::uint8_t> payload, std::size_t channels);

inline constexpr std::uint32_t kRecordMagic = 0x4A52474Eu;  // "NGRJ" little-endian
inline constexpr std::size_t kRecordHeaderSize = 12;        // magic, length, crc
inline constexpr std::size_t kMaxRecordPayload = 4096;
inline constexpr std::size_t kJournalHeaderSize = 16;  // "GONIOJNL", version, channels

struct JournalScan {
  std::vector<SampleRecord> records;  // the valid ones, in file order
  std::uint64_t valid_end = 0;        // file offset just past the last valid record
  int torn = 0;                       // an incomplete record at the end
  int corrupted = 0;  // damaged regions skipped (bad CRC, bad frame, undecodable payload)
  std::vector<std::string> problems;  // one line per problem, with the file offset
};

// Reads a journal, recovering every intact record. A missing file gives an empty scan; a file
// whose header is not a journal of `channels` channels throws Error naming it.
JournalScan scan_journal(const std::filesystem::path& path, std::size_t channels);

struct JournalSyncPolicy {
  // fdatasync after this many records (1 = every record) or this much wall time since the last
  // sync, whichever comes first; always on sync() and on close.
  std::size_t every_records = 1;
  std::chrono::milliseconds interval{0};
};

class JournalWriter {
 public:
  // Creates the journal (header, then fsync of the file and its folder) or opens an existing one,
  // cutting it back to `truncate_to` (the valid_end of a scan) so new records follow the last
  // intact one.
  JournalWriter(const std::filesystem::path& path, std::size_t channels, JournalSyncPolicy policy,
                std::uint64_t truncate_to = 0);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;

  // One write() of the whole framed record: a kill never leaves half a record in the page cache
  // unless the write itself was cut, which the reader detects.
  void append(const SampleRecord& r);
  void sync();
  std::size_t records_since_sync() const { return unsynced_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  std::size_t channels_;
  JournalSyncPolicy policy_;
  std::size_t unsynced_ = 0;
  std::chrono::steady_clock::time_point last_sync_;
};

}  // namespace gonio::acquisition
