// Output files through a temporary file and a rename (see gonio/core/output_file.hpp).
#include "gonio/core/output_file.hpp"

#include <unistd.h>

#include <fstream>
#include <string>
#include <system_error>

#include "gonio/core/error.hpp"

namespace gonio {

namespace fs = std::filesystem;

namespace {

// Beside the target, so that the rename stays within one file system; the process id keeps two
// processes writing the same target apart.
fs::path temporary_for(const fs::path& path) {
  std::string name = ".";
  name.append(path.filename().string());
  name.append(".partial-");
  name.append(std::to_string(::getpid()));
  return path.parent_path() / name;
}

}  // namespace

void check_output_path(const fs::path& path) {
  std::error_code ec;
  if (path.filename().empty()) throw Error("'" + path.string() + "': not a file name");
  if (fs::is_directory(path, ec)) throw Error(path.string() + ": is a folder, not a file");
  const fs::path folder = path.parent_path();
  if (!folder.empty() && !fs::is_directory(folder, ec))
    throw Error(path.string() + ": cannot write: the folder '" + folder.string() +
                "' does not exist");
}

void write_output_via(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  check_output_path(path);
  const fs::path tmp = temporary_for(path);
  std::error_code ec;
  try {
    write(tmp);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw Error(path.string() + ": cannot write: " + ec.message());
  }
}

void write_output_file(const fs::path& path, std::string_view bytes) {
  write_output_via(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path.string() + ": cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw Error(path.string() + ": write failed (is the disk full?)");
  });
}

}  // namespace gonio
