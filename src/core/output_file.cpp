// Output files through a temporary file and a rename (see gonio/core/output_file.hpp).
#include "gonio/core/output_file.hpp"

#include <fcntl.h>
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

// Waits until the file or folder at `path` is on the disk; false when it cannot be opened or
// synced.
bool sync_to_disk(const fs::path& path, bool folder) {
  const int fd = ::open(path.c_str(), (folder ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return false;
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  return synced;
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

void write_output_via(const fs::path& path, const std::function<void(const fs::path&)>& write,
                      OutputSync sync) {
  check_output_path(path);
  const fs::path tmp = temporary_for(path);
  std::error_code ec;
  try {
    write(tmp);
    if (sync == OutputSync::Durable && !sync_to_disk(tmp, false))
      throw Error(path.string() + ": cannot sync to the disk");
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
  if (sync == OutputSync::Durable) {
    const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    (void)sync_to_disk(folder, true);  // best effort, see OutputSync
  }
}

void write_output_file(const fs::path& path, std::string_view bytes, OutputSync sync) {
  write_output_via(
      path,
      [&](const fs::path& tmp) {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        if (!out) throw Error(path.string() + ": cannot open for writing");
        out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
        out.close();
        if (!out) throw Error(path.string() + ": write failed (is the disk full?)");
      },
      sync);
}

}  // namespace gonio
