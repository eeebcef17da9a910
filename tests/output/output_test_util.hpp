// Helpers shared by the output-layer tests: a per-process scratch folder and whole-file reads.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../test_files.hpp"

namespace gonio::test {

// A scratch folder named for the test file and this process, created if missing.
inline std::filesystem::path output_temp_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace gonio::test
