// Helpers shared by the output-layer tests: a per-process scratch folder, whole-file reads and
// running the gonio CLI with its output captured.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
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

struct CmdResult {
  int status = -1;
  std::string out, err;
};

// Runs the gonio CLI (GONIO_EXE) with `args` (already shell-quoted where needed), capturing its
// stdout and stderr through files in `dir`.
inline CmdResult run_gonio_in(const std::filesystem::path& dir, const std::string& args) {
  const std::filesystem::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = std::string("'") + GONIO_EXE + "' " + args + " > '" + out.string() +
                          "' 2> '" + err.string() + "'";
  const int rc = std::system(cmd.c_str());
  CmdResult r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + (WIFSIGNALED(rc) ? WTERMSIG(rc) : 0);
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

// `p` in single quotes, for a shell command line.
inline std::string q(const std::filesystem::path& p) {
  std::string s(1, '\'');  // built in steps: GCC 12 warns (-Wrestrict) on "'" + s + "'"
  s += p.string();
  s += '\'';
  return s;
}

}  // namespace gonio::test
