// Image container and encoders: PNG (zlib deflate, CRC from zlib), OpenEXR RGBA, base64; the
// table of image file types.
#include "gonio/output/image.hpp"

#include <ImfArray.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/store/io.hpp"
#include "option_text.hpp"

namespace gonio::output {

Image::Image(int width, int height, Rgb fill, float alpha) : width_(width), height_(height) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw Error("image size " + std::to_string(width) + " x " + std::to_string(height) +
                " is out of range (1 to 16384)");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  rgb_.assign(n, fill);
  alpha_.assign(n, alpha);
}

void Image::blit(const Image& src, int x0, int y0) {
  for (int y = 0; y < src.height(); ++y) {
    const int ty = y0 + y;
    if (ty < 0 || ty >= height_) continue;
    for (int x = 0; x < src.width(); ++x) {
      const int tx = x0 + x;
      if (tx < 0 || tx >= width_) continue;
      at(tx, ty) = src.at(x, y);
      alpha(tx, ty) = src.alpha(x, y);
    }
  }
}

std::uint8_t linear_to_srgb8(float v, float exposure) {
  double x = static_cast<double>(v) * exposure;
  if (!(x > 0)) return 0;  // also NaN
  if (x >= 1) return 255;
  const double s = x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1.0 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(s * 255.0));
}

namespace {

void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  out.push_back(static_cast<std::uint8_t>(v >> 24));
  out.push_back(static_cast<std::uint8_t>(v >> 16));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
  out.push_back(static_cast<std::uint8_t>(v));
}

void put_chunk(std::vector<std::uint8_t>& out, const char type[4],
               const std::vector<std::uint8_t>& data) {
  put_u32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  const uLong crc = crc32(0L, out.data() + start, static_cast<uInt>(out.size() - start));
  put_u32(out, static_cast<std::uint32_t>(crc));
}

// PNG from raw 8-bit rows with `channels` bytes per pixel (3 = RGB, 4 = RGBA).
std::vector<std::uint8_t> encode_png_raw(int width, int height, int channels,
                                         const std::vector<std::uint8_t>& pixels) {
  const std::size_t row = static_cast<std::size_t>(width) * static_cast<std::size_t>(channels);
  std::vector<std::uint8_t> filtered;
  filtered.reserve((row + 1) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y) {
    filtered.push_back(0);  // filter type None
    const auto* src = pixels.data() + static_cast<std::size_t>(y) * row;
    filtered.insert(filtered.end(), src, src + row);
  }
  uLongf bound = compressBound(static_cast<uLong>(filtered.size()));
  std::vector<std::uint8_t> idat(bound);
  if (compress2(idat.data(), &bound, filtered.data(), static_cast<uLong>(filtered.size()), 6) !=
      Z_OK)
    throw Error("PNG encoder: zlib compression failed");
  idat.resize(bound);

  std::vector<std::uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<std::uint8_t> ihdr;
  put_u32(ihdr, static_cast<std::uint32_t>(width));
  put_u32(ihdr, static_cast<std::uint32_t>(height));
  ihdr.push_back(8);                      // bit depth
  ihdr.push_back(channels == 4 ? 6 : 2);  // colour type RGBA / RGB
  ihdr.push_back(0);                      // deflate
  ihdr.push_back(0);                      // adaptive filtering
  ihdr.push_back(0);                      // no interlace
  put_chunk(out, "IHDR", ihdr);
  // sRGB rendering intent: perceptual.
  put_chunk(out, "sRGB", {0});
  put_chunk(out, "IDAT", idat);
  put_chunk(out, "IEND", {});
  return out;
}

}  // namespace

void PngOptions::validate() const {
  if (!(std::isfinite(exposure) && exposure > 0))
    throw InvalidOption("exposure", "must be a finite number > 0, got " + value_text(exposure));
}

std::vector<std::uint8_t> encode_png(const Image& image, const PngOptions& opts) {
  opts.validate();
  const int ch = opts.with_alpha ? 4 : 3;
  std::vector<std::uint8_t> px;
  px.reserve(static_cast<std::size_t>(image.width()) * static_cast<std::size_t>(image.height()) *
             static_cast<std::size_t>(ch));
  for (int y = 0; y < image.height(); ++y)
    for (int x = 0; x < image.width(); ++x) {
      const Rgb& c = image.at(x, y);
      px.push_back(linear_to_srgb8(c.r, opts.exposure));
      px.push_back(linear_to_srgb8(c.g, opts.exposure));
      px.push_back(linear_to_srgb8(c.b, opts.exposure));
      if (ch == 4) {
        const float a = std::clamp(image.alpha(x, y), 0.0f, 1.0f);
        px.push_back(static_cast<std::uint8_t>(std::lround(a * 255.0f)));
      }
    }
  return encode_png_raw(image.width(), image.height(), ch, px);
}

std::vector<std::uint8_t> encode_png_rgb8(int width, int height,
                                          const std::vector<std::uint8_t>& rgb) {
  if (width <= 0 || height <= 0 ||
      rgb.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3)
    throw Error("PNG encoder: pixel buffer does not match " + std::to_string(width) + " x " +
                std::to_string(height));
  return encode_png_raw(width, height, 3, rgb);
}

namespace {

// The image into the OpenEXR file `file_path` (a temporary file of write_exr).
void write_exr_pixels(const std::filesystem::path& file_path, const Image& image, ExrPixel pixel) {
  const int w = image.width(), h = image.height();
  if (pixel == ExrPixel::Half) {
    Imf::Array2D<Imf::Rgba> px(h, w);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const Rgb& c = image.at(x, y);
        px[y][x] = Imf::Rgba(c.r, c.g, c.b, image.alpha(x, y));
      }
    Imf::RgbaOutputFile file(file_path.string().c_str(), w, h, Imf::WRITE_RGBA, 1, Imath::V2f(0, 0),
                             1, Imf::INCREASING_Y, Imf::ZIP_COMPRESSION);
    file.setFrameBuffer(&px[0][0], 1, static_cast<std::size_t>(w));
    file.writePixels(h);
  } else {
    Imf::Header header(w, h);
    header.compression() = Imf::ZIP_COMPRESSION;
    const char* names[4] = {"R", "G", "B", "A"};
    for (const char* n : names) header.channels().insert(n, Imf::Channel(Imf::FLOAT));
    std::vector<float> planes[4];
    for (auto& p : planes) p.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t i =
            static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        const Rgb& c = image.at(x, y);
        planes[0][i] = c.r;
        planes[1][i] = c.g;
        planes[2][i] = c.b;
        planes[3][i] = image.alpha(x, y);
      }
    Imf::FrameBuffer fb;
    for (int k = 0; k < 4; ++k)
      fb.insert(names[k], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(planes[k].data()),
                                     sizeof(float), sizeof(float) * static_cast<std::size_t>(w)));
    Imf::OutputFile file(file_path.string().c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(h);
  }
}

}  // namespace

void write_exr(const std::filesystem::path& path, const Image& image, ExrPixel pixel) {
  try {
    write_output_via(
        path, [&](const std::filesystem::path& tmp) { write_exr_pixels(tmp, image, pixel); });
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path.string() + ": cannot write OpenEXR image: " + e.what());
  }
}

Image read_exr(const std::filesystem::path& path) {
  try {
    Imf::RgbaInputFile file(path.string().c_str());
    const Imath::Box2i dw = file.dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    Image img(w, h);
    Imf::Array2D<Imf::Rgba> px(h, w);
    file.setFrameBuffer(&px[0][0] - dw.min.x - dw.min.y * w, 1, static_cast<std::size_t>(w));
    file.readPixels(dw.min.y, dw.max.y);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        img.at(x, y) = {px[y][x].r, px[y][x].g, px[y][x].b};
        img.alpha(x, y) = px[y][x].a;
      }
    return img;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path.string() + ": cannot read OpenEXR image: " + e.what());
  }
}

namespace {

// The image file types. How to add one: an enumerator in ImageFileType, a row here and its
// case in write_image; the messages and the command line's help follow from the row.
constexpr ImageFileTypeInfo kImageFileTypes[] = {
    {ImageFileType::Png, ".png", "tonemapped 8-bit sRGB"},
    {ImageFileType::Exr, ".exr", "linear OpenEXR, half floats"},
};

}  // namespace

std::span<const ImageFileTypeInfo> image_file_types() {
  return kImageFileTypes;
}

ImageFileType image_file_type(const std::filesystem::path& path) {
  const std::string ext = store::lower_extension(path);
  for (const ImageFileTypeInfo& t : kImageFileTypes)
    if (t.extension == ext) return t.type;
  throw InvalidOption("output", path.string() + ": unknown image type '" + ext + "' (use " +
                                    join_names(kImageFileTypes,
                                               [](const ImageFileTypeInfo& t) {
                                                 return std::string(t.extension);
                                               }) +
                                    ")");
}

void write_image(const std::filesystem::path& path, const Image& image, const PngOptions& png) {
  switch (image_file_type(path)) {
    case ImageFileType::Png:
      return write_file(path, encode_png(image, png));
    case ImageFileType::Exr:
      return write_exr(path, image);
  }
}

std::string base64_encode(const std::uint8_t* data, std::size_t size) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v =
        (std::uint32_t{data[i]} << 16) | (std::uint32_t{data[i + 1]} << 8) | data[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < size) {
    std::uint32_t v = std::uint32_t{data[i]} << 16;
    if (i + 1 < size) v |= std::uint32_t{data[i + 1]} << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::vector<std::uint8_t> base64_decode(std::string_view text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<std::uint8_t> out;
  out.reserve(text.size() / 4 * 3);
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : text) {
    if (c == '=') break;
    const int v = value(c);
    if (v < 0) throw Error("base64: invalid character");
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

std::string data_uri(std::string_view mime, const std::vector<std::uint8_t>& bytes) {
  return "data:" + std::string(mime) + ";base64," + base64_encode(bytes);
}

void write_file(const std::filesystem::path& path, std::string_view bytes) {
  write_output_file(path, bytes);
}

void write_file(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
  write_file(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace gonio::output
