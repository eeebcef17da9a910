// Reading a whole JSON document from a file, with errors that name the file and the kind of
// document expected ("material file", "plan file", ...).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string_view>

namespace gonio {

// Throws Error "<path>: cannot open <kind>" or "<path>: not valid JSON (<reason>)".
nlohmann::json read_json_file(const std::filesystem::path& path, std::string_view kind);

}  // namespace gonio
