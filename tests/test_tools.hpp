// What a test needs from outside the tree (a program such as chromium, node or exrheader, or the
// npm tooling in tools/js) and which Debian package provides it, from scripts/requirements: a test
// that cannot find one fails with a message naming the package, instead of skipping or failing
// with the tool's own error.
#pragma once

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace gonio::test {

// The Debian package scripts/requirements gives for `name` (a command, module or npm package),
// or "" when it is not listed.
inline std::string package_providing(const std::string& name) {
  std::ifstream in(std::string(GONIO_SOURCE_DIR) + "/scripts/requirements");
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string kind, listed, package;
    if (fields >> kind >> listed >> package && listed == name) return package;
  }
  return {};
}

// "chromium not found: install Debian's chromium package (scripts/setup installs it)".
inline std::string missing_tool_message(const std::string& name) {
  const std::string package = package_providing(name);
  if (package.empty()) return name + " not found, and scripts/requirements does not list it";
  return name + " not found: install Debian's " + package + " package (scripts/setup installs it)";
}

// Whether a command is on PATH.
inline bool have_command(const std::string& name) {
  return std::system(("command -v '" + name + "' > /dev/null 2>&1").c_str()) == 0;
}

}  // namespace gonio::test
