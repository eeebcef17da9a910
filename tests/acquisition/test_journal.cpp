// The session journal: CRC32 check values, record round trips, torn tails and corrupted records
// detected and dropped, appends after recovery.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "gonio/acquisition/journal.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("gonio_journal_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

SampleRecord record(std::uint64_t i) {
  SampleRecord r;
  r.index = i;
  r.attempts = 1 + static_cast<std::uint32_t>(i % 3);
  r.rig_time_ns = static_cast<std::int64_t>(i) * 1'000'000'007;
  r.encoder.omega = 0.1 * static_cast<double>(i);
  r.encoder.tau = -1.0 / 3.0;
  r.encoder.phi = 1e-300;
  r.encoder.delta = 170.0 - static_cast<double>(i);
  r.range_w = {1e-6, 1e-3};
  r.reading_w = {1e-7 + static_cast<double>(i) * 1e-12, -2e-12};
  return r;
}

void expect_same(const SampleRecord& a, const SampleRecord& b) {
  EXPECT_EQ(a.index, b.index);
  EXPECT_EQ(a.attempts, b.attempts);
  EXPECT_EQ(a.rig_time_ns, b.rig_time_ns);
  EXPECT_EQ(a.encoder.omega, b.encoder.omega);
  EXPECT_EQ(a.encoder.tau, b.encoder.tau);
  EXPECT_EQ(a.encoder.phi, b.encoder.phi);
  EXPECT_EQ(a.encoder.delta, b.encoder.delta);
  EXPECT_EQ(a.range_w, b.range_w);
  EXPECT_EQ(a.reading_w, b.reading_w);
}

std::vector<char> bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::vector<char>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(b.data(), static_cast<std::streamsize>(b.size()));
}

TEST(Journal, Crc32CheckValue) {
  const std::string s = "123456789";
  const std::span<const std::uint8_t> data(reinterpret_cast<const std::uint8_t*>(s.data()),
                                           s.size());
  EXPECT_EQ(crc32(data), 0xCBF43926u);  // the standard check value of CRC-32/IEEE
  EXPECT_EQ(crc32({}), 0u);
  // Incremental use gives the same value.
  EXPECT_EQ(crc32(data.subspan(4), crc32(data.first(4))), 0xCBF43926u);
}

TEST(Journal, RoundTripAndAppendAfterReopen) {
  const fs::path dir = temp_dir("roundtrip");
  const fs::path path = dir / "journal.bin";
  {
    JournalWriter w(path, 2, {});
    for (std::uint64_t i = 0; i < 5; ++i) w.append(record(i));
  }
  JournalScan scan = scan_journal(path, 2);
  ASSERT_EQ(scan.records.size(), 5u);
  EXPECT_EQ(scan.torn, 0);
  EXPECT_EQ(scan.corrupted, 0);
  for (std::uint64_t i = 0; i < 5; ++i) expect_same(scan.records[i], record(i));
  EXPECT_EQ(scan.valid_end, fs::file_size(path));
  {
    JournalWriter w(path, 2, {}, scan.valid_end);
    w.append(record(5));
  }
  scan = scan_journal(path, 2);
  ASSERT_EQ(scan.records.size(), 6u);
  expect_same(scan.records[5], record(5));
  // A journal of another channel count is refused, naming the file.
  try {
    scan_journal(path, 3);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("journal.bin"), std::string::npos);
  }
  EXPECT_TRUE(scan_journal(dir / "missing.bin", 2).records.empty());
  fs::remove_all(dir);
}

TEST(Journal, TornLastRecordIsDroppedAtEveryCutPoint) {
  const fs::path dir = temp_dir("torn");
  const fs::path path = dir / "journal.bin";
  {
    JournalWriter w(path, 2, {});
    for (std::uint64_t i = 0; i < 3; ++i) w.append(record(i));
  }
  const auto full = bytes_of(path);
  const std::size_t record_size = (full.size() - kJournalHeaderSize) / 3;
  // Cut the last record at every length from 1 byte to all but one byte.
  for (std::size_t keep = 1; keep < record_size; ++keep) {
    std::vector<char> cut(full.begin(),
                          full.end() - static_cast<std::ptrdiff_t>(record_size - keep));
    write_bytes(path, cut);
    const JournalScan scan = scan_journal(path, 2);
    ASSERT_EQ(scan.records.size(), 2u) << "keep " << keep;
    EXPECT_EQ(scan.torn + scan.corrupted, 1) << "keep " << keep;
    EXPECT_EQ(scan.valid_end, kJournalHeaderSize + 2 * record_size);
  }
  // Appending after the recovery cuts the torn bytes away first.
  std::vector<char> cut(full.begin(), full.end() - 7);
  write_bytes(path, cut);
  JournalScan scan = scan_journal(path, 2);
  {
    JournalWriter w(path, 2, {}, scan.valid_end);
    w.append(record(2));
  }
  EXPECT_EQ(bytes_of(path), full);
  fs::remove_all(dir);
}

TEST(Journal, CorruptedRecordInTheMiddleIsSkipped) {
  const fs::path dir = temp_dir("corrupt");
  const fs::path path = dir / "journal.bin";
  {
    JournalWriter w(path, 2, {});
    for (std::uint64_t i = 0; i < 4; ++i) w.append(record(i));
  }
  const auto full = bytes_of(path);
  const std::size_t record_size = (full.size() - kJournalHeaderSize) / 4;
  // Flip one bit in every byte position of record 1 in turn: exactly record 1 is lost.
  for (std::size_t at = 0; at < record_size; ++at) {
    auto bad = full;
    bad[kJournalHeaderSize + record_size + at] ^= 0x10;
    write_bytes(path, bad);
    const JournalScan scan = scan_journal(path, 2);
    ASSERT_EQ(scan.records.size(), 3u) << "byte " << at;
    EXPECT_EQ(scan.records[0].index, 0u);
    EXPECT_EQ(scan.records[1].index, 2u);
    EXPECT_EQ(scan.records[2].index, 3u);
    EXPECT_EQ(scan.corrupted, 1);
    EXPECT_EQ(scan.valid_end, full.size());
  }
  // A damaged header is an error, not an empty journal.
  auto bad = full;
  bad[0] = 'X';
  write_bytes(path, bad);
  EXPECT_THROW(scan_journal(path, 2), Error);
  // A header cut short (a crash while creating the file) reads as empty.
  write_bytes(path, std::vector<char>(full.begin(), full.begin() + 5));
  EXPECT_TRUE(scan_journal(path, 2).records.empty());
  fs::remove_all(dir);
}

TEST(Journal, OversizedLengthFieldDoesNotAllocate) {
  const fs::path dir = temp_dir("oversize");
  const fs::path path = dir / "journal.bin";
  {
    JournalWriter w(path, 2, {});
    w.append(record(0));
    w.append(record(1));
  }
  auto b = bytes_of(path);
  // Length field of record 0 set to 4 GB - 1.
  std::memset(b.data() + kJournalHeaderSize + 4, 0xFF, 4);
  write_bytes(path, b);
  const JournalScan scan = scan_journal(path, 2);
  ASSERT_EQ(scan.records.size(), 1u);
  EXPECT_EQ(scan.records[0].index, 1u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gonio
