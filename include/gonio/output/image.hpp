// Linear-light RGB images and their encodings: OpenEXR (RGBA half or float), PNG (tonemapped to
// 8-bit sRGB, deflate via zlib) and base64 data URIs for embedding in SVG and HTML. The image
// file types write_image writes are one table (image_file_types()).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/memory.hpp"

namespace gonio::output {

struct Rgb {
  float r = 0, g = 0, b = 0;
};

// A width x height image of linear RGB values with an alpha (coverage) channel, row 0 at the top.
class Image {
 public:
  Image() = default;
  Image(int width, int height, Rgb fill = {}, float alpha = 1.0f);

  int width() const { return width_; }
  int height() const { return height_; }
  Rgb& at(int x, int y) { return rgb_[index(x, y)]; }
  const Rgb& at(int x, int y) const { return rgb_[index(x, y)]; }
  float& alpha(int x, int y) { return alpha_[index(x, y)]; }
  float alpha(int x, int y) const { return alpha_[index(x, y)]; }

  // Copies `src` into this image with its top-left corner at (x0, y0), clipped.
  void blit(const Image& src, int x0, int y0);

 private:
  std::size_t index(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(x);
  }
  int width_ = 0, height_ = 0;
  HugePageVector<Rgb> rgb_;  // on huge pages: large images are filled at once
  HugePageVector<float> alpha_;
};

// Linear value to 8-bit sRGB after multiplying by `exposure` and clamping to [0, 1].
std::uint8_t linear_to_srgb8(float v, float exposure = 1.0f);

struct PngOptions {
  float exposure = 1.0f;    // multiplies the linear values before tonemapping: finite, > 0
  bool with_alpha = false;  // RGBA instead of RGB

  // Throws InvalidOption naming the field out of its domain (exposure).
  void validate() const;
};

// PNG file bytes of the tonemapped image.
std::vector<std::uint8_t> encode_png(const Image& image, const PngOptions& opts = {});
// PNG of 8-bit RGB pixels given directly (3 bytes per pixel, rows top to bottom).
std::vector<std::uint8_t> encode_png_rgb8(int width, int height,
                                          const std::vector<std::uint8_t>& rgb);

enum class ExrPixel { Half, Float };
// Writes an RGBA OpenEXR file (ZIP compression) with the linear values; throws Error naming the
// path on failure.
void write_exr(const std::filesystem::path& path, const Image& image,
               ExrPixel pixel = ExrPixel::Half);
// Reads an RGBA OpenEXR file back (for checks and comparisons).
Image read_exr(const std::filesystem::path& path);

// The image file types write_image writes, chosen by the file's extension.
enum class ImageFileType { Png, Exr };
struct ImageFileTypeInfo {
  ImageFileType type;
  std::string_view extension;    // lower case, with the dot
  std::string_view description;  // one line
};
std::span<const ImageFileTypeInfo> image_file_types();
// The type of `path` from its extension in any case; InvalidOption on field "output" (the file
// to write) for another extension, listing the known ones.
ImageFileType image_file_type(const std::filesystem::path& path);

// Writes PNG or EXR chosen by the extension (image_file_type).
void write_image(const std::filesystem::path& path, const Image& image, const PngOptions& png = {});

std::string base64_encode(const std::uint8_t* data, std::size_t size);
inline std::string base64_encode(const std::vector<std::uint8_t>& bytes) {
  return base64_encode(bytes.data(), bytes.size());
}
std::vector<std::uint8_t> base64_decode(std::string_view text);
// "data:<mime>;base64,<...>"
std::string data_uri(std::string_view mime, const std::vector<std::uint8_t>& bytes);

// Writes bytes to a file; throws Error naming the path on failure.
void write_file(const std::filesystem::path& path, std::string_view bytes);
void write_file(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes);

}  // namespace gonio::output
