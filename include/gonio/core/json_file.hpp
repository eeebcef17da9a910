// Reading a whole JSON document from a file, with errors that name the file and the kind of
// document expected ("material file", "plan file", ...); the JSON form of a channel list.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string_view>

#include "gonio/core/samples.hpp"

namespace gonio {

// Throws Error "<path>: cannot open <kind>" or "<path>: not valid JSON (<reason>)".
nlohmann::json read_json_file(const std::filesystem::path& path, std::string_view kind);

// [{"name": "R", "wavelength_nm": 630}, ...]: the channels as every gonio JSON document and
// header records them (no "wavelength_nm" where the channel has none).
nlohmann::json channels_json(std::span<const Channel> channels);

}  // namespace gonio
