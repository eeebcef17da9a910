// Shared by every layer's tests: whole-file reads and writes, and scratch folders unique to the
// test process.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace gonio::test {

// The whole file as bytes (empty when it cannot be opened).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Replaces the file's contents with these bytes.
inline void spill(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << bytes;
}

// An empty folder name under the temporary directory, unique to this process:
// <tmp>/gonio_<prefix>_<name>_<pid> (removed if it exists).
inline std::filesystem::path scratch_dir(const std::string& prefix, const std::string& name) {
  std::string leaf = "gonio_";
  leaf += prefix;
  leaf += '_';
  leaf += name;
  leaf += '_';
  leaf += std::to_string(::getpid());
  const std::filesystem::path p = std::filesystem::temp_directory_path() / leaf;
  std::filesystem::remove_all(p);
  return p;
}

}  // namespace gonio::test
