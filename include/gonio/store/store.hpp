// The gonio store file: a multi-part OpenEXR file holding scattered samples, tabulated grids
// and metadata in a versioned layout (docs/store-format.md). Any EXR tool can open it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/samples.hpp"
#include "gonio/store/codec.hpp"
#include "gonio/store/table.hpp"

namespace gonio::store {

inline constexpr int kStoreVersionMajor = 1;
inline constexpr int kStoreVersionMinor = 4;

struct StoreContents {
  std::optional<SampleSet> samples;
  std::optional<IsotropicTable> isotropic;
  std::optional<AnisotropicTable> anisotropic;
  // Free-form metadata, one JSON value per key: "units", "rig", "calibration", "plan",
  // "provenance", "fits", ... Each key becomes the string attribute "gonio.meta.<key>".
  nlohmann::json metadata = nlohmann::json::object();
};

void write_store(const std::filesystem::path& path, const StoreContents& contents,
                 const EncodeOptions& opts = {});
StoreContents read_store(const std::filesystem::path& path);
// The same from a whole file's bytes; `source` names it in errors.
StoreContents parse_store(std::span<const uint8_t> bytes, const std::string& source);

// Header-level description without decoding payloads.
struct StorePart {
  std::string kind;  // "samples", "isotropic", "anisotropic"
  std::size_t payload_bytes = 0;
  nlohmann::json summary;    // counts, dimensions, channels
  nlohmann::json precision;  // what the encoding kept (see PrecisionInfo)
};
struct StoreSummary {
  int version_major = 0, version_minor = 0;
  nlohmann::json metadata = nlohmann::json::object();
  std::vector<StorePart> parts;
};
StoreSummary inspect_store(const std::filesystem::path& path);

// The OpenEXR magic number at the start of a file.
bool looks_like_exr(const uint8_t* head, std::size_t n);

}  // namespace gonio::store
