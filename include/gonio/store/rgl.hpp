// RGL measured BSDF tensor files (`.bsdf`, Dupuy & Jakob 2018, "An Adaptive Parameterization for
// Efficient Material Acquisition and Rendering"), as Mitsuba 3's `measured` BSDF, pbrt-v4's
// `measured` material and RGL's reference loader (powitacq, powitacq_rgb) read them.
//
// - The container (TensorFile): "tensor_file\0", version 1.0, named fields of a dtype and a shape,
//   each at an absolute offset. The parser checks every header entry against the file's size
//   before it allocates anything (a field's data never exceeds the bytes the file has).
// - The material (RglMaterial): the fields the renderers use (theta_i, phi_i, ndf, sigma, vndf,
//   luminance, rgb or spectra + wavelengths, jacobian, description) and the renderers' lookup:
//   the warped square coordinates of a pair are found by inverting the VNDF's piecewise-bilinear
//   marginal/conditional warp (conditioned on phi_i, theta_i, linear in between, clamped), the
//   values are interpolated there and multiplied by ndf / (4 sigma). Isotropic files (at most two
//   phi_i entries) and anisotropic ones (phi_i spanning 2 pi) are read; files whose phi_i span a
//   fraction of 2 pi (a symmetry reduction), fields of another dtype than the renderers take,
//   non-finite or negative densities are refused by name.
// - Writing (build_rgl, export_rgl): from any isotropic Brdf (a measured table, scattered data
//   binned into one): docs/rgl.md describes the recipe, the choice of resolution and what the
//   readers need.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/table.hpp"

namespace gonio::store {

// The container's dtypes, numbered as in the file.
enum class TensorDtype : uint8_t { U8 = 1, I8, U16, I16, U32, I32, U64, I64, F16, F32, F64 };
std::string_view to_string(TensorDtype dtype);

struct TensorField {
  std::string name;
  TensorDtype dtype = TensorDtype::F32;
  std::vector<uint64_t> shape;
  std::vector<uint8_t> data;  // little-endian, C order
  std::size_t count() const;  // product of the shape
};

struct TensorFile {
  std::vector<TensorField> fields;
  const TensorField* find(std::string_view name) const;
};

// `source` names the file in errors.
TensorFile parse_tensor_file(std::span<const uint8_t> bytes, const std::string& source);
// The bytes of a version 1.0 file; each field's data 8-byte aligned.
std::vector<uint8_t> format_tensor_file(const TensorFile& file);
// A field of float32 values.
TensorField float_field(std::string name, std::vector<uint64_t> shape, std::vector<float> values);

bool looks_like_rgl(std::span<const uint8_t> head);

// A .bsdf material and the renderers' lookup of it.
class RglMaterial {
 public:
  static RglMaterial parse(std::span<const uint8_t> bytes, const std::string& source);
  static RglMaterial read(const std::filesystem::path& path);
  ~RglMaterial();
  RglMaterial(RglMaterial&&) noexcept;
  RglMaterial& operator=(RglMaterial&&) noexcept;

  // R, G, B (rgb files) or one channel per wavelength ("550nm", spectral files).
  const std::vector<Channel>& channels() const { return channels_; }
  bool isotropic() const { return isotropic_; }
  bool spectral() const { return spectral_; }
  // Whether the stored values are divided by ndf / (4 sigma) (the lookup always multiplies, as
  // pbrt-v4 and powitacq do; a file with jacobian 0 is read the same way and noted).
  bool jacobian() const { return jacobian_; }
  const std::string& description() const { return description_; }
  const std::vector<float>& theta_i() const { return theta_i_; }
  const std::vector<float>& phi_i() const { return phi_i_; }
  // N of the N x N warped grid of the values.
  int resolution() const { return resolution_; }

  // f_r in 1/sr per channel (0 below the horizon), as the renderers' lookup gives it.
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const;

 private:
  struct Warps;
  RglMaterial();
  std::vector<Channel> channels_;
  bool isotropic_ = true, spectral_ = false, jacobian_ = true;
  std::string description_;
  std::vector<float> theta_i_, phi_i_;
  int resolution_ = 0;
  std::unique_ptr<Warps> warps_;
};

// Reads a .bsdf file into a Dataset: isotropic files tabulated into an isotropic table of the MERL
// layout (a coarser one of the same mapping for spectral files with many wavelengths, so the
// table stays the size of an RGB MERL table), anisotropic files into a 4D table; the description
// and the file's layout go to the metadata, what the reader had to assume to the notes.
void read_rgl_into(const std::filesystem::path& path, Dataset& into);

// What the exporter writes and how it chooses it.
struct RglExportOptions {
  // N of the N x N warped grid holding the values and the luminance; unset: the exporter
  // chooses it with the incident elevations (the smallest of its ladder meeting target_error).
  std::optional<int> resolution;
  // Number of incident elevations (theta_i entries); unset: chosen with the resolution.
  std::optional<int> incident_elevations;
  // Resolution of the ndf and vndf grids (the paper's files use 128 / 64...).
  int ndf_resolution = 128;
  int vndf_resolution = 64;
  // Where the NDF comes from: the lobe's profile in theta_h at this difference angle (0: the
  // retro-reflection, as the paper does). Unset: the one of 0, 45 and 70 degrees that a coarse
  // file reproduces best.
  std::optional<double> ndf_lobe_theta_d_deg;
  // The fidelity E the exporter aims for (estimated through the lookup on random pairs).
  double target_error = 0.02;
  // Whether the stored values are fitted to the fidelity measure (minimising E through the
  // readers' interpolation, non-negative) rather than the material sampled at the grid nodes.
  // Unset: fitted when the exporter chooses the resolution and no rung of its ladder meets
  // target_error with sampled values (and kept only if its estimate is lower); sampled when the
  // resolution or the elevations are given.
  std::optional<bool> fit_values;
  // No file larger than this is chosen by the exporter (an explicit resolution may exceed it).
  std::size_t max_bytes = 8'000'000;
  // Write `spectra` + `wavelengths` (pbrt-v4, Mitsuba 3 spectral variants) instead of `rgb`.
  bool spectral = false;
  std::string description = "written by gonio";
  int threads = 0;  // 0: every core

  // Throws InvalidOption naming the field out of its domain.
  void validate() const;
};

struct RglExportReport {
  std::filesystem::path file;
  int resolution = 0;
  double ndf_lobe_theta_d_deg = 0;  // the NDF's source (0: retro-reflection)
  // One VNDF warp (normal incidence's) for every incident elevation rather than the VNDF of
  // each (the exporter's choice, docs/rgl.md).
  bool shared_warp = false;
  // The shared warp's density built from the data (where the cube-rooted material changes and
  // the measure's pairs fall) rather than the VNDF at normal incidence.
  bool data_warp = false;
  bool fitted = false;  // the values fitted to the measure (RglExportOptions::fit_values)
  std::vector<double> theta_i_deg;  // the incident elevations chosen
  std::size_t bytes = 0;
  double error = 0;             // fidelity E estimated through the lookup against the data
  std::size_t error_pairs = 0;  // the direction pairs E was estimated on (both angles <= 80)
  double seconds = 0;           // time to build the file
  std::vector<std::string> notes;
};

// Builds the bytes of a .bsdf file of an isotropic material (3 channels R, G, B, or 1 taken as
// grey; spectral files take the channels' wavelengths when every channel has one).
std::vector<uint8_t> build_rgl(const Brdf& material, const RglExportOptions& opts,
                               RglExportReport* report = nullptr);

// The material a dataset holds, for the exporter: its isotropic table interpolated, or scattered
// samples taken as isotropic and interpolated (inverse-distance weighting of the 8 nearest in the
// Rusinkiewicz angles, phi_d folded into [0, pi/2]). Error when the data is a 4D table or empty.
BrdfPtr dataset_material(const Dataset& data, std::vector<std::string>* notes = nullptr);

// Writes `out` from a dataset (options validated here).
RglExportReport export_rgl(const Dataset& data, const std::filesystem::path& out,
                           const RglExportOptions& opts);

// The fidelity measure of issue 16 between two materials: E = sqrt(sum (cbrt(cos_i f_a) -
// cbrt(cos_i f_b))^2 / sum cbrt(cos_i f_b)^2) over `pairs` direction pairs uniform in solid angle
// with both polar angles at most max_theta_deg, summed over channels (b is the reference).
double fidelity_error(const Brdf& a, const Brdf& b, std::size_t pairs = 20000,
                      double max_theta_deg = 80.0, uint64_t seed = 1);

}  // namespace gonio::store
