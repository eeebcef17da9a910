// The compact encodings inside a store file: tables and scattered samples are quantised relative
// to each value's uncertainty (a step of at most sigma/4) or to a declared relative precision,
// angles to a declared step, then coded losslessly (prediction + context-modelled rANS).
// docs/store-format.md describes the byte layouts.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/samples.hpp"
#include "gonio/store/table.hpp"

namespace gonio::store {

inline constexpr double kDefaultPrecision = 1e-4;   // max relative error without sigma
inline constexpr double kDefaultAngleStep = 1e-6;   // radians
inline constexpr double kSigmaStepFraction = 0.25;  // value step <= sigma / 4
// Sigma itself is kept to this relative precision or better (1/16 to 1/64 in tables, chosen by
// the payload size; 1/64 for scattered samples).
inline constexpr double kSigmaRelativePrecision = 1.0 / 16;

struct EncodeOptions {
  double precision = kDefaultPrecision;   // declared max relative error where there is no sigma
  double angle_step = kDefaultAngleStep;  // quantisation step of sample angles (radians)
};

// What an encoding keeps: one JSON object per payload (also written into the store file).
// Keys: "value_max_relative_error" (per channel), "value_log_step" (per channel, where values are
// log-quantised), "value_step" (how sigma set the steps), "declared_precision",
// "sigma_step_fraction" (when sigma decides), "sigma_relative_precision", "angle_step_rad".
using PrecisionInfo = nlohmann::json;

std::vector<uint8_t> encode_table(const IsotropicTable& table, const EncodeOptions& opts,
                                  PrecisionInfo* info = nullptr);
std::vector<uint8_t> encode_table(const AnisotropicTable& table, const EncodeOptions& opts,
                                  PrecisionInfo* info = nullptr);
std::vector<uint8_t> encode_samples(const SampleSet& samples, const EncodeOptions& opts,
                                    PrecisionInfo* info = nullptr);

// Decoders; `source` names the file in errors. Malformed data throws gonio::Error.
IsotropicTable decode_isotropic_table(std::span<const uint8_t> data, const std::string& source);
AnisotropicTable decode_anisotropic_table(std::span<const uint8_t> data, const std::string& source);
SampleSet decode_samples(std::span<const uint8_t> data, const std::string& source);

}  // namespace gonio::store
