// Output files written whole or not at all: a failing writer leaves the earlier file and no
// temporary one; folders and missing folders are refused by name; a durable write (synced to the
// disk) gives the same file and refuses a temporary file it cannot sync.
#include <gtest/gtest.h>

#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio {
namespace {

namespace fs = std::filesystem;

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class OutputFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("gonio-output-file-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::size_t entries() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_), {}));
  }
  fs::path dir_;
};

TEST_F(OutputFile, WritesAndReplaces) {
  const fs::path p = dir_ / "a.txt";
  write_output_file(p, "first");
  EXPECT_EQ(read_all(p), "first");
  write_output_file(p, "second, longer");
  EXPECT_EQ(read_all(p), "second, longer");
  EXPECT_EQ(entries(), 1u);
}

TEST_F(OutputFile, AFailingWriterLeavesTheEarlierFileAndNoTemporary) {
  const fs::path p = dir_ / "a.exr";
  write_output_file(p, "earlier");
  EXPECT_THROW(write_output_via(p,
                                [](const fs::path& tmp) {
                                  std::ofstream(tmp) << "half of it";
                                  throw Error("disk full");
                                }),
               Error);
  EXPECT_EQ(read_all(p), "earlier");
  EXPECT_EQ(entries(), 1u);
}

TEST_F(OutputFile, FoldersAndMissingFoldersAreRefusedByName) {
  fs::create_directories(dir_ / "sub");
  try {
    write_output_file(dir_ / "sub", "x");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("is a folder"), std::string::npos) << e.what();
  }
  try {
    write_output_file(dir_ / "missing" / "x.csv", "x");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing' does not exist"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "missing"));
}

// The sync itself cannot be seen from here; what can: a durable write leaves the whole file and
// nothing else, in a named folder and in the current one (whose path has no folder part).
TEST_F(OutputFile, ADurableWriteLeavesTheWholeFileAndNoTemporary) {
  const fs::path p = dir_ / "session.json";
  write_output_file(p, "first", OutputSync::Durable);
  EXPECT_EQ(read_all(p), "first");
  const std::string longer(100000, 'x');
  write_output_file(p, longer, OutputSync::Durable);
  EXPECT_EQ(read_all(p), longer);
  EXPECT_EQ(entries(), 1u);

  const fs::path before = fs::current_path();
  fs::current_path(dir_);
  write_output_file("here.json", "{}\n", OutputSync::Durable);
  fs::current_path(before);
  EXPECT_EQ(read_all(dir_ / "here.json"), "{}\n");
  EXPECT_EQ(entries(), 2u);
}

// The durable path syncs the temporary file before the rename: a writer that made none fails
// there, naming the target, and the earlier file stays.
TEST_F(OutputFile, ADurableWriteRefusesATemporaryItCannotSync) {
  const fs::path p = dir_ / "calibration.json";
  write_output_file(p, "earlier", OutputSync::Durable);
  try {
    write_output_via(
        p, [](const fs::path&) {}, OutputSync::Durable);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p.string() + ": cannot sync to the disk"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(read_all(p), "earlier");
  EXPECT_EQ(entries(), 1u);
}

}  // namespace
}  // namespace gonio
