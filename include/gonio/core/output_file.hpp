// Output files written whole or not at all. The bytes go to a temporary file beside the target,
// which replaces the target only once everything is written and flushed: a failed write (a full
// disk, a missing folder, a target that is a folder) throws an Error naming the target, leaves no
// partial file and leaves an earlier file at the target as it was. With OutputSync::Durable the
// write also survives a power cut: the temporary file is synced to the disk before the rename and
// the folder after it, so the target holds the old bytes or the new ones, never neither.
#pragma once

#include <filesystem>
#include <functional>
#include <string_view>

namespace gonio {

// Whether a write waits for the disk. None leaves it to the system (outputs a user can write
// again); Durable syncs the file and its folder (a session's own files, which a crash must not
// lose). A failed sync of the file throws an Error naming the target; the folder's sync is best
// effort (some file systems cannot sync a folder).
enum class OutputSync { None, Durable };

// Throws an Error naming `path` when it cannot be an output file: it is a folder, or its folder
// does not exist. Writers of several files check them all before writing the first.
void check_output_path(const std::filesystem::path& path);

// Writes `bytes` to `path` (see above).
void write_output_file(const std::filesystem::path& path, std::string_view bytes,
                       OutputSync sync = OutputSync::None);

// For writers that open the file themselves (OpenEXR): `write` writes the temporary file whose
// path it is given, throwing on failure; the temporary file then replaces `path`.
void write_output_via(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& temporary)>& write,
                      OutputSync sync = OutputSync::None);

}  // namespace gonio
