// RGL .bsdf tensor files: the container, the renderers' lookup (the piecewise-bilinear
// marginal/conditional 2D warp of Dupuy & Jakob 2018, single precision as the renderers compute
// it), reading a file into gonio's tables and building a file from an isotropic material.
#include "gonio/store/rgl.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <numeric>
#include <random>

#include <Eigen/LU>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/store/tabulated.hpp"

namespace gonio::store {

namespace {

constexpr char kMagic[12] = {'t', 'e', 'n', 's', 'o', 'r', '_', 'f', 'i', 'l', 'e', '\0'};
constexpr float kPiF = 3.14159265358979323846f;
constexpr float kOneMinusEpsilon = 0.999999940395355225f;

std::size_t dtype_size(TensorDtype d) {
  switch (d) {
    case TensorDtype::U8:
    case TensorDtype::I8:
      return 1;
    case TensorDtype::U16:
    case TensorDtype::I16:
    case TensorDtype::F16:
      return 2;
    case TensorDtype::U32:
    case TensorDtype::I32:
    case TensorDtype::F32:
      return 4;
    case TensorDtype::U64:
    case TensorDtype::I64:
    case TensorDtype::F64:
      return 8;
  }
  return 0;
}

uint64_t le(const uint8_t* p, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

}  // namespace

std::string_view to_string(TensorDtype dtype) {
  static constexpr std::string_view names[] = {"u8",  "i8",  "u16", "i16", "u32", "i32",
                                               "u64", "i64", "f16", "f32", "f64"};
  const auto k = static_cast<std::size_t>(dtype);
  return k >= 1 && k <= 11 ? names[k - 1] : std::string_view("unknown");
}

std::size_t TensorField::count() const {
  std::size_t n = 1;
  for (uint64_t s : shape) n *= static_cast<std::size_t>(s);
  return n;
}

const TensorField* TensorFile::find(std::string_view name) const {
  for (const TensorField& f : fields)
    if (f.name == name) return &f;
  return nullptr;
}

bool looks_like_rgl(std::span<const uint8_t> head) {
  return head.size() >= 12 && std::memcmp(head.data(), kMagic, 12) == 0;
}

TensorFile parse_tensor_file(std::span<const uint8_t> bytes, const std::string& source) {
  const std::size_t size = bytes.size();
  if (size < 18)
    throw Error(source + ": RGL tensor file too short for its header (" + std::to_string(size) +
                " bytes)");
  if (!looks_like_rgl(bytes)) throw Error(source + ": not an RGL tensor file (no tensor_file tag)");
  if (bytes[12] != 1 || bytes[13] != 0)
    throw Error(source + ": RGL tensor file version " + std::to_string(bytes[12]) + "." +
                std::to_string(bytes[13]) + ", the readers take 1.0");
  const uint64_t n_fields = le(bytes.data() + 14, 4);
  // A field's entry takes at least 13 bytes (name length, ndim, dtype, offset).
  if (n_fields > (size - 18) / 13)
    throw Error(source + ": RGL tensor file declares " + std::to_string(n_fields) +
                " fields, more than its " + std::to_string(size) + " bytes can hold");
  TensorFile file;
  std::size_t pos = 18;
  const auto need = [&](std::size_t n, const std::string& what) {
    if (n > size - pos)
      throw Error(source + ": RGL tensor file truncated in " + what + " (at byte " +
                  std::to_string(pos) + " of " + std::to_string(size) + ")");
  };
  for (uint64_t k = 0; k < n_fields; ++k) {
    const std::string entry = "the header of field " + std::to_string(k);
    need(2, entry);
    const std::size_t name_length = le(bytes.data() + pos, 2);
    pos += 2;
    need(name_length + 11, entry);
    TensorField f;
    f.name.assign(reinterpret_cast<const char*>(bytes.data() + pos), name_length);
    pos += name_length;
    for (const TensorField& g : file.fields)
      if (g.name == f.name) throw Error(source + ": RGL field '" + f.name + "' appears twice");
    const std::size_t ndim = le(bytes.data() + pos, 2);
    const uint8_t dtype = bytes[pos + 2];
    const uint64_t offset = le(bytes.data() + pos + 3, 8);
    pos += 11;
    const std::string field = "RGL field '" + f.name + "'";
    if (dtype < 1 || dtype > 11)
      throw Error(source + ": " + field + " has unknown dtype " + std::to_string(dtype));
    f.dtype = static_cast<TensorDtype>(dtype);
    need(8 * ndim, "the shape of " + field);
    uint64_t total = dtype_size(f.dtype);
    for (std::size_t j = 0; j < ndim; ++j) {
      const uint64_t extent = le(bytes.data() + pos + 8 * j, 8);
      f.shape.push_back(extent);
      if (total != 0 && extent > size / total)
        throw Error(source + ": " + field + " of shape extent " + std::to_string(extent) +
                    " holds more data than the file's " + std::to_string(size) + " bytes");
      total *= extent;
    }
    pos += 8 * ndim;
    if (offset > size || total > size - offset)
      throw Error(source + ": " + field + "'s data (" + std::to_string(total) +
                  " bytes at offset " + std::to_string(offset) + ") runs past the end of the " +
                  std::to_string(size) + "-byte file");
    f.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(offset),
                  bytes.begin() + static_cast<std::ptrdiff_t>(offset + total));
    file.fields.push_back(std::move(f));
  }
  return file;
}

std::vector<uint8_t> format_tensor_file(const TensorFile& file) {
  std::size_t header = 18;
  for (const TensorField& f : file.fields)
    header += 2 + f.name.size() + 2 + 1 + 8 + 8 * f.shape.size();
  std::vector<uint64_t> offsets;
  std::size_t at = (header + 7) / 8 * 8;
  for (const TensorField& f : file.fields) {
    if (f.data.size() != f.count() * dtype_size(f.dtype))
      throw Error("internal: RGL field '" + f.name + "' data does not match its shape");
    offsets.push_back(at);
    at = (at + f.data.size() + 7) / 8 * 8;
  }
  std::vector<uint8_t> out(at, 0);
  std::size_t pos = 0;
  const auto put = [&](uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out[pos++] = static_cast<uint8_t>(v >> (8 * i));
  };
  std::memcpy(out.data(), kMagic, 12);
  pos = 12;
  put(1, 1);
  put(0, 1);
  put(file.fields.size(), 4);
  for (std::size_t k = 0; k < file.fields.size(); ++k) {
    const TensorField& f = file.fields[k];
    put(f.name.size(), 2);
    if (!f.name.empty()) std::memcpy(out.data() + pos, f.name.data(), f.name.size());
    pos += f.name.size();
    put(f.shape.size(), 2);
    put(static_cast<uint8_t>(f.dtype), 1);
    put(offsets[k], 8);
    for (uint64_t extent : f.shape) put(extent, 8);
  }
  for (std::size_t k = 0; k < file.fields.size(); ++k)
    if (!file.fields[k].data.empty())
      std::memcpy(out.data() + offsets[k], file.fields[k].data.data(), file.fields[k].data.size());
  return out;
}

TensorField float_field(std::string name, std::vector<uint64_t> shape, std::vector<float> values) {
  TensorField f;
  f.name = std::move(name);
  f.dtype = TensorDtype::F32;
  f.shape = std::move(shape);
  f.data.resize(values.size() * 4);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const uint32_t b = std::bit_cast<uint32_t>(values[i]);
    for (int k = 0; k < 4; ++k) f.data[4 * i + k] = static_cast<uint8_t>(b >> (8 * k));
  }
  return f;
}

namespace {

std::vector<float> floats_of(const TensorField& f) {
  std::vector<float> v(f.count());
  for (std::size_t i = 0; i < v.size(); ++i)
    v[i] = std::bit_cast<float>(static_cast<uint32_t>(le(f.data.data() + 4 * i, 4)));
  return v;
}

// The index i in [0, size - 2] with pred(i) true and pred(i + 1) false (clamped), as the
// renderers' find_interval.
template <class Pred>
uint32_t find_interval(uint32_t size, const Pred& pred) {
  int64_t n = static_cast<int64_t>(size) - 2, first = 1;
  while (n > 0) {
    const int64_t half = n >> 1, middle = first + half;
    if (pred(static_cast<uint32_t>(middle))) {
      first = middle + 1;
      n -= half + 1;
    } else {
      n = half;
    }
  }
  return static_cast<uint32_t>(std::clamp<int64_t>(first - 1, 0, static_cast<int64_t>(size) - 2));
}

// A piecewise-bilinear 2D density on [0, 1]^2 of nx x ny nodes, conditioned on up to three
// parameters (interpolated linearly, clamped), sampled by the marginal (rows) / conditional
// (columns) inversion method: the renderers' Marginal2D.
class Warp2D {
 public:
  Warp2D() = default;
  // `data` holds the slices (parameters in order, the last fastest) of ny rows of nx values.
  // With `distribution`, each slice is normalised to a density and its CDFs are built.
  Warp2D(uint32_t nx, uint32_t ny, std::span<const float> data,
         std::vector<std::vector<float>> params, bool distribution)
      : nx_(nx), ny_(ny), params_(std::move(params)) {
    uint32_t slices = 1;
    strides_.assign(params_.size(), 0);
    for (int i = static_cast<int>(params_.size()) - 1; i >= 0; --i) {
      strides_[i] = params_[i].size() > 1 ? slices : 0;
      slices *= static_cast<uint32_t>(params_[i].size());
    }
    const std::size_t n = static_cast<std::size_t>(nx) * ny;
    data_.assign(data.begin(), data.begin() + static_cast<std::ptrdiff_t>(slices * n));
    if (!distribution) return;
    marginal_.assign(static_cast<std::size_t>(slices) * ny, 0.f);
    conditional_.assign(static_cast<std::size_t>(slices) * n, 0.f);
    for (uint32_t s = 0; s < slices; ++s) {
      const float* in = data.data() + s * n;
      float* cond = conditional_.data() + s * n;
      float* marg = marginal_.data() + static_cast<std::size_t>(s) * ny;
      for (uint32_t y = 0; y < ny; ++y) {
        double sum = 0;
        std::size_t i = static_cast<std::size_t>(y) * nx;
        cond[i] = 0;
        for (uint32_t x = 0; x + 1 < nx; ++x, ++i) {
          sum += 0.5 * (static_cast<double>(in[i]) + static_cast<double>(in[i + 1]));
          cond[i + 1] = static_cast<float>(sum);
        }
      }
      double sum = 0;
      marg[0] = 0;
      for (uint32_t y = 0; y + 1 < ny; ++y) {
        sum += 0.5 * (static_cast<double>(cond[(y + 1) * nx - 1]) +
                      static_cast<double>(cond[(y + 2) * nx - 1]));
        marg[y + 1] = static_cast<float>(sum);
      }
      const float norm = 1.f / marg[ny - 1];
      for (std::size_t i = 0; i < n; ++i) cond[i] *= norm;
      for (uint32_t i = 0; i < ny; ++i) marg[i] *= norm;
      for (std::size_t i = 0; i < n; ++i) data_[s * n + i] = in[i] * norm;
      scale_ = static_cast<float>(nx - 1) * static_cast<float>(ny - 1);
    }
  }

  struct Point {
    float x, y, pdf;
  };

  Point sample(float sx, float sy, const float* param) const {
    sx = std::clamp(sx, 1.f - kOneMinusEpsilon, kOneMinusEpsilon);
    sy = std::clamp(sy, 1.f - kOneMinusEpsilon, kOneMinusEpsilon);
    const Weights w = weights(param);
    uint32_t offset = w.slice_offset * ny_;
    const auto marginal = [&](uint32_t i) { return lookup(marginal_.data(), offset + i, ny_, w); };
    const uint32_t row = find_interval(ny_, [&](uint32_t i) { return marginal(i) < sy; });
    sy -= marginal(row);
    const uint32_t slice = nx_ * ny_;
    offset = row * nx_ + w.slice_offset * slice;
    const float r0 = lookup(conditional_.data(), offset + nx_ - 1, slice, w);
    const float r1 = lookup(conditional_.data(), offset + 2 * nx_ - 1, slice, w);
    bool is_const = std::abs(r0 - r1) < 1e-4f * (r0 + r1);
    sy = is_const ? 2.f * sy : r0 - std::sqrt(r0 * r0 - 2.f * sy * (r0 - r1));
    sy /= is_const ? r0 + r1 : r0 - r1;
    sx *= (1.f - sy) * r0 + sy * r1;
    const auto conditional = [&](uint32_t i) {
      const float v0 = lookup(conditional_.data(), offset + i, slice, w);
      const float v1 = lookup(conditional_.data() + nx_, offset + i, slice, w);
      return (1.f - sy) * v0 + sy * v1;
    };
    const uint32_t col = find_interval(nx_, [&](uint32_t i) { return conditional(i) < sx; });
    sx -= conditional(col);
    offset += col;
    const float v00 = lookup(data_.data(), offset, slice, w);
    const float v10 = lookup(data_.data() + 1, offset, slice, w);
    const float v01 = lookup(data_.data() + nx_, offset, slice, w);
    const float v11 = lookup(data_.data() + nx_ + 1, offset, slice, w);
    const float c0 = std::fma(1.f - sy, v00, sy * v01);
    const float c1 = std::fma(1.f - sy, v10, sy * v11);
    is_const = std::abs(c0 - c1) < 1e-4f * (c0 + c1);
    sx = is_const ? 2.f * sx : c0 - std::sqrt(c0 * c0 - 2.f * sx * (c0 - c1));
    sx /= is_const ? c0 + c1 : c0 - c1;
    return {(static_cast<float>(col) + sx) / static_cast<float>(nx_ - 1),
            (static_cast<float>(row) + sy) / static_cast<float>(ny_ - 1),
            ((1.f - sx) * c0 + sx * c1) * scale_};
  }

  Point invert(float ux, float uy, const float* param) const {
    const Weights w = weights(param);
    float px = ux * static_cast<float>(nx_ - 1), py = uy * static_cast<float>(ny_ - 1);
    const uint32_t ix = std::min(static_cast<uint32_t>(px), nx_ - 2);
    const uint32_t iy = std::min(static_cast<uint32_t>(py), ny_ - 2);
    px -= static_cast<float>(ix);
    py -= static_cast<float>(iy);
    const uint32_t slice = nx_ * ny_;
    uint32_t offset = ix + iy * nx_ + w.slice_offset * slice;
    const float v00 = lookup(data_.data(), offset, slice, w);
    const float v10 = lookup(data_.data() + 1, offset, slice, w);
    const float v01 = lookup(data_.data() + nx_, offset, slice, w);
    const float v11 = lookup(data_.data() + nx_ + 1, offset, slice, w);
    const float c0 = std::fma(1.f - py, v00, py * v01);
    const float c1 = std::fma(1.f - py, v10, py * v11);
    const float pdf = std::fma(1.f - px, c0, px * c1);
    px *= c0 + 0.5f * px * (c1 - c0);
    const float v0 = lookup(conditional_.data(), offset, slice, w);
    const float v1 = lookup(conditional_.data() + nx_, offset, slice, w);
    px += (1.f - py) * v0 + py * v1;
    offset = iy * nx_ + w.slice_offset * slice;
    const float r0 = lookup(conditional_.data(), offset + nx_ - 1, slice, w);
    const float r1 = lookup(conditional_.data(), offset + 2 * nx_ - 1, slice, w);
    px /= (1.f - py) * r0 + py * r1;
    py *= r0 + 0.5f * py * (r1 - r0);
    py += lookup(marginal_.data(), iy + w.slice_offset * ny_, ny_, w);
    return {px, py, pdf * scale_};
  }

  // The interpolated value at (x, y) in [0, 1]^2 (a density when built as a distribution).
  float eval(float x, float y, const float* param) const {
    const Weights w = weights(param);
    float px = x * static_cast<float>(nx_ - 1), py = y * static_cast<float>(ny_ - 1);
    const uint32_t ix = std::min(static_cast<uint32_t>(std::max(px, 0.f)), nx_ - 2);
    const uint32_t iy = std::min(static_cast<uint32_t>(std::max(py, 0.f)), ny_ - 2);
    const float wx = px - static_cast<float>(ix), wy = py - static_cast<float>(iy);
    const uint32_t slice = nx_ * ny_;
    const uint32_t i = ix + iy * nx_ + w.slice_offset * slice;
    const float v00 = lookup(data_.data(), i, slice, w);
    const float v10 = lookup(data_.data() + 1, i, slice, w);
    const float v01 = lookup(data_.data() + nx_, i, slice, w);
    const float v11 = lookup(data_.data() + nx_ + 1, i, slice, w);
    return std::fma(1.f - wy, std::fma(1.f - wx, v00, wx * v10),
                    wy * std::fma(1.f - wx, v01, wx * v11)) *
           scale_;
  }

 private:
  struct Weights {
    uint32_t slice_offset = 0;
    std::array<float, 6> w{};
  };
  Weights weights(const float* param) const {
    Weights out;
    for (std::size_t d = 0; d < params_.size(); ++d) {
      const std::vector<float>& values = params_[d];
      if (values.size() == 1) {
        out.w[2 * d] = 1.f;
        out.w[2 * d + 1] = 0.f;
        continue;
      }
      const uint32_t k = find_interval(static_cast<uint32_t>(values.size()),
                                       [&](uint32_t i) { return values[i] <= param[d]; });
      const float p0 = values[k], p1 = values[k + 1];
      out.w[2 * d + 1] = std::clamp((param[d] - p0) / (p1 - p0), 0.f, 1.f);
      out.w[2 * d] = 1.f - out.w[2 * d + 1];
      out.slice_offset += strides_[d] * k;
    }
    return out;
  }
  float lookup(const float* data, uint32_t i0, uint32_t size, const Weights& w,
               std::size_t dims) const {
    if (dims == 0) return data[i0];
    const uint32_t i1 = i0 + strides_[dims - 1] * size;
    const float v0 = lookup(data, i0, size, w, dims - 1);
    const float v1 = lookup(data, i1, size, w, dims - 1);
    return std::fma(v0, w.w[2 * dims - 2], v1 * w.w[2 * dims - 1]);
  }
  float lookup(const float* data, uint32_t i0, uint32_t size, const Weights& w) const {
    return lookup(data, i0, size, w, params_.size());
  }

  uint32_t nx_ = 2, ny_ = 2;
  float scale_ = 1.f;
  std::vector<std::vector<float>> params_;
  std::vector<uint32_t> strides_;
  std::vector<float> data_, marginal_, conditional_;
};

float u2theta(float u) {
  return u * u * (kPiF / 2.f);
}
float u2phi(float u) {
  return (2.f * u - 1.f) * kPiF;
}
float theta2u(float theta) {
  return std::sqrt(theta * (2.f / kPiF));
}
float phi2u(float phi) {
  return (phi + kPiF) / (2.f * kPiF);
}
// acos(d.z), robustly (as the renderers compute it).
float elevation(float x, float y, float z) {
  return 2.f * std::asin(0.5f * std::sqrt(x * x + y * y + (z - 1.f) * (z - 1.f)));
}

}  // namespace

struct RglMaterial::Warps {
  Warp2D ndf, sigma, vndf, luminance, values;
  std::vector<float> channel_params;
};

RglMaterial::RglMaterial() : warps_(std::make_unique<Warps>()) {}
RglMaterial::~RglMaterial() = default;
RglMaterial::RglMaterial(RglMaterial&&) noexcept = default;
RglMaterial& RglMaterial::operator=(RglMaterial&&) noexcept = default;

RglMaterial RglMaterial::parse(std::span<const uint8_t> bytes, const std::string& source) {
  const TensorFile file = parse_tensor_file(bytes, source);
  const auto field = [&](const char* name) -> const TensorField& {
    const TensorField* f = file.find(name);
    if (!f) throw Error(source + ": RGL file has no '" + std::string(name) + "' field");
    return *f;
  };
  const auto check = [&](const TensorField& f, TensorDtype dtype, std::size_t ndim) {
    if (f.dtype != dtype)
      throw Error(source + ": RGL field '" + f.name + "' has dtype " +
                  std::string(to_string(f.dtype)) + ", the readers take " +
                  std::string(to_string(dtype)));
    if (f.shape.size() != ndim)
      throw Error(source + ": RGL field '" + f.name + "' has " + std::to_string(f.shape.size()) +
                  " dimensions, expected " + std::to_string(ndim));
  };
  const auto shape_text = [](const TensorField& f) {
    std::string s = "[";
    for (std::size_t k = 0; k < f.shape.size(); ++k)
      s += (k ? ", " : "") + std::to_string(f.shape[k]);
    return s + "]";
  };
  const auto finite = [&](const TensorField& f, bool non_negative) {
    std::vector<float> v = floats_of(f);
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i]) || (non_negative && v[i] < 0))
        throw Error(source + ": RGL field '" + f.name + "' entry " + std::to_string(i) + " is " +
                    (std::isfinite(v[i]) ? "negative" : "not a finite number"));
    return v;
  };

  RglMaterial m;
  m.spectral_ = file.find("spectra") != nullptr;
  if (!m.spectral_ && !file.find("rgb"))
    throw Error(source + ": RGL file has neither an 'rgb' nor a 'spectra' field");
  if (const TensorField* d = file.find("description")) {
    check(*d, TensorDtype::U8, 1);
    m.description_.assign(d->data.begin(), d->data.end());
  }
  if (const TensorField* j = file.find("jacobian")) {
    check(*j, TensorDtype::U8, 1);
    if (j->count() != 1) throw Error(source + ": RGL field 'jacobian' must hold one value");
    m.jacobian_ = j->data[0] != 0;
  }
  const TensorField& theta_i = field("theta_i");
  const TensorField& phi_i = field("phi_i");
  const TensorField& ndf = field("ndf");
  const TensorField& sigma = field("sigma");
  const TensorField& vndf = field("vndf");
  const TensorField& luminance = field("luminance");
  const TensorField& values = field(m.spectral_ ? "spectra" : "rgb");
  check(theta_i, TensorDtype::F32, 1);
  check(phi_i, TensorDtype::F32, 1);
  check(ndf, TensorDtype::F32, 2);
  check(sigma, TensorDtype::F32, 2);
  check(vndf, TensorDtype::F32, 4);
  check(luminance, TensorDtype::F32, 4);
  check(values, TensorDtype::F32, 5);
  const uint64_t n_theta = theta_i.shape[0], n_phi = phi_i.shape[0];
  if (n_theta < 1 || n_phi < 1)
    throw Error(source + ": RGL fields 'theta_i' and 'phi_i' must not be empty");
  for (const TensorField* f : {&ndf, &sigma, &vndf, &luminance})
    if (f->shape[f->shape.size() - 1] < 2 || f->shape[f->shape.size() - 2] < 2)
      throw Error(source + ": RGL field '" + f->name + "' of shape " + shape_text(*f) +
                  " needs at least 2 x 2 nodes");
  for (const TensorField* f : {&vndf, &luminance, &values})
    if (f->shape[0] != n_phi || f->shape[1] != n_theta)
      throw Error(source + ": RGL field '" + f->name + "' of shape " + shape_text(*f) +
                  " does not start with the phi_i, theta_i counts " + std::to_string(n_phi) + ", " +
                  std::to_string(n_theta));
  if (luminance.shape[2] != luminance.shape[3] || values.shape[3] != luminance.shape[2] ||
      values.shape[4] != luminance.shape[3])
    throw Error(source + ": RGL fields 'luminance' " + shape_text(luminance) + " and '" +
                values.name + "' " + shape_text(values) + " must share a square N x N grid");
  const uint64_t n_channels = values.shape[2];
  if (n_channels < 1) throw Error(source + ": RGL field '" + values.name + "' holds no channel");
  if (!m.spectral_ && n_channels != 3)
    throw Error(source + ": RGL field 'rgb' holds " + std::to_string(n_channels) +
                " channels, expected 3");
  for (const TensorField* f : {&ndf, &sigma, &vndf, &luminance, &values})
    if (f->count() >= (uint64_t{1} << 31))
      throw Error(source + ": RGL field '" + f->name + "' is too large to look up");

  m.theta_i_ = finite(theta_i, false);
  m.phi_i_ = finite(phi_i, false);
  for (std::size_t k = 0; k < m.theta_i_.size(); ++k) {
    if (!(m.theta_i_[k] >= 0.f && m.theta_i_[k] <= kPiF / 2.f + 1e-4f))
      throw Error(source + ": RGL theta_i entry " + std::to_string(k) + " = " +
                  std::to_string(m.theta_i_[k]) + " rad is outside [0, pi/2]");
    if (k > 0 && !(m.theta_i_[k] > m.theta_i_[k - 1]))
      throw Error(source + ": RGL theta_i entries must increase (entry " + std::to_string(k) + ")");
  }
  for (std::size_t k = 0; k < m.phi_i_.size(); ++k) {
    if (!(std::abs(m.phi_i_[k]) <= 2.f * kPiF + 1e-3f))
      throw Error(source + ": RGL phi_i entry " + std::to_string(k) + " = " +
                  std::to_string(m.phi_i_[k]) + " rad is outside [-2 pi, 2 pi]");
    if (k > 0 && !(m.phi_i_[k] > m.phi_i_[k - 1]))
      throw Error(source + ": RGL phi_i entries must increase (entry " + std::to_string(k) + ")");
  }
  m.isotropic_ = n_phi <= 2;
  if (!m.isotropic_) {
    const float span = m.phi_i_.back() - m.phi_i_.front();
    const long reduction = std::lround(2.0 * kPi / span);
    if (reduction != 1)
      throw Error(source + ": RGL phi_i spans " + std::to_string(span) +
                  " rad: an anisotropic file reduced by " + std::to_string(reduction) +
                  "-fold symmetry, which gonio does not read (phi_i must span 2 pi)");
  }
  if (m.spectral_) {
    const TensorField& wavelengths = field("wavelengths");
    check(wavelengths, TensorDtype::F32, 1);
    if (wavelengths.shape[0] != n_channels)
      throw Error(source + ": RGL field 'wavelengths' holds " +
                  std::to_string(wavelengths.shape[0]) + " entries for " +
                  std::to_string(n_channels) + " spectral channels");
    const std::vector<float> nm = finite(wavelengths, true);
    for (float w : nm) {
      char name[32];
      std::snprintf(name, sizeof name, "%gnm", static_cast<double>(w));
      m.channels_.push_back({name, static_cast<double>(w)});
    }
  } else {
    m.channels_ = rgb_channels();
  }
  m.resolution_ = static_cast<int>(luminance.shape[2]);

  const std::vector<float> ndf_v = finite(ndf, true), sigma_v = finite(sigma, true);
  const std::vector<float> vndf_v = finite(vndf, true), lum_v = finite(luminance, true);
  const std::vector<float> values_v = finite(values, false);
  for (std::size_t i = 0; i < sigma_v.size(); ++i)
    if (!(sigma_v[i] > 0))
      throw Error(source + ": RGL field 'sigma' entry " + std::to_string(i) +
                  " is zero (the lookup divides by it)");
  // Each slice of a sampling density must hold some density (the warps normalise them).
  for (const auto* pair : {&vndf, &luminance}) {
    const std::vector<float>& v = pair == &vndf ? vndf_v : lum_v;
    const std::size_t n = pair->shape[2] * pair->shape[3];
    for (std::size_t s = 0; s < v.size() / n; ++s) {
      double sum = 0;
      for (std::size_t i = 0; i < n; ++i) sum += v[s * n + i];
      if (!(sum > 1e-30))
        throw Error(source + ": RGL field '" + pair->name + "' slice " + std::to_string(s) +
                    " holds no density");
    }
  }
  const std::vector<std::vector<float>> incidence = {m.phi_i_, m.theta_i_};
  Warps& w = *m.warps_;
  w.ndf = Warp2D(static_cast<uint32_t>(ndf.shape[1]), static_cast<uint32_t>(ndf.shape[0]), ndf_v,
                 {}, false);
  w.sigma = Warp2D(static_cast<uint32_t>(sigma.shape[1]), static_cast<uint32_t>(sigma.shape[0]),
                   sigma_v, {}, false);
  w.vndf = Warp2D(static_cast<uint32_t>(vndf.shape[3]), static_cast<uint32_t>(vndf.shape[2]),
                  vndf_v, incidence, true);
  w.luminance = Warp2D(static_cast<uint32_t>(luminance.shape[3]),
                       static_cast<uint32_t>(luminance.shape[2]), lum_v, incidence, true);
  w.channel_params.resize(n_channels);
  std::iota(w.channel_params.begin(), w.channel_params.end(), 0.f);
  w.values = Warp2D(static_cast<uint32_t>(values.shape[4]), static_cast<uint32_t>(values.shape[3]),
                    values_v, {m.phi_i_, m.theta_i_, w.channel_params}, false);
  return m;
}

RglMaterial RglMaterial::read(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), {}};
  return parse(bytes, path.string());
}

void RglMaterial::eval(const Vec3& wi_d, const Vec3& wo_d, std::span<double> fr) const {
  std::fill(fr.begin(), fr.end(), 0.0);
  if (!(wi_d.z() > 0) || !(wo_d.z() > 0)) return;
  const float wi[3] = {static_cast<float>(wi_d.x()), static_cast<float>(wi_d.y()),
                       static_cast<float>(wi_d.z())};
  float wm[3] = {static_cast<float>(wi_d.x() + wo_d.x()), static_cast<float>(wi_d.y() + wo_d.y()),
                 static_cast<float>(wi_d.z() + wo_d.z())};
  const float len = std::sqrt(wm[0] * wm[0] + wm[1] * wm[1] + wm[2] * wm[2]);
  if (!(len > 0)) return;
  for (float& c : wm) c /= len;
  const float theta_i = elevation(wi[0], wi[1], wi[2]);
  const float phi_i = std::atan2(wi[1], wi[0]);
  const float theta_m = elevation(wm[0], wm[1], wm[2]);
  const float phi_m = std::atan2(wm[1], wm[0]);
  const float u_wi[2] = {theta2u(theta_i), phi2u(phi_i)};
  float u_wm[2] = {theta2u(theta_m), phi2u(isotropic_ ? phi_m - phi_i : phi_m)};
  u_wm[1] -= std::floor(u_wm[1]);
  const float params[2] = {phi_i, theta_i};
  const Warp2D::Point s = warps_->vndf.invert(u_wm[0], u_wm[1], params);
  const float scale = warps_->ndf.eval(u_wm[0], u_wm[1], params) /
                      (4.f * warps_->sigma.eval(u_wi[0], u_wi[1], params));
  for (std::size_t c = 0; c < channels_.size() && c < fr.size(); ++c) {
    const float p[3] = {phi_i, theta_i, warps_->channel_params[c]};
    fr[c] = static_cast<double>(warps_->values.eval(s.x, s.y, p) * scale);
  }
}

// ---------------------------------------------------------------------------------------------
// Reading into gonio's tables

namespace {
class RglBrdf final : public Brdf {
 public:
  explicit RglBrdf(const RglMaterial& m) : m_(m) {}
  const std::vector<Channel>& channels() const override { return m_.channels(); }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    m_.eval(wi, wo, fr);
  }
  std::string name() const override { return "rgl"; }

 private:
  const RglMaterial& m_;
};
}  // namespace

void read_rgl_into(const std::filesystem::path& path, Dataset& into) {
  const RglMaterial m = RglMaterial::read(path);
  const std::size_t channels = m.channels().size();
  nlohmann::json layout = {{"isotropic", m.isotropic()},
                           {"spectral", m.spectral()},
                           {"resolution", m.resolution()},
                           {"jacobian", m.jacobian()}};
  std::vector<double> theta_deg;
  for (float t : m.theta_i()) theta_deg.push_back(rad_to_deg(t));
  layout["theta_i_deg"] = theta_deg;
  layout["phi_i_count"] = m.phi_i().size();
  if (m.spectral()) {
    std::vector<double> nm;
    for (const Channel& c : m.channels()) nm.push_back(*c.wavelength_nm);
    layout["wavelengths_nm"] = nm;
  }
  into.metadata["rgl"] = layout;
  if (!m.description().empty()) into.metadata["description"] = m.description();
  if (!m.jacobian())
    into.notes.push_back(path.string() +
                         ": jacobian 0 in the file; read as the renderers that ignore it do "
                         "(values multiplied by ndf / (4 sigma))");
  if (m.isotropic()) {
    // An RGB MERL-layout table, or a coarser one of the same mapping holding as many values.
    int n = merl::kThetaH;
    if (channels > 3)
      n = std::max(8, static_cast<int>(std::floor(merl::kThetaH * std::cbrt(3.0 / channels))));
    IsotropicTable t = IsotropicTable::make(m.channels(), n, n, 2 * n);
    parallel_for(static_cast<std::size_t>(n), resolve_threads(0), [&](std::size_t h) {
      std::vector<double> fr(channels);
      Vec3 wi, wo;
      for (int d = 0; d < t.n_theta_d; ++d)
        for (int p = 0; p < t.n_phi_d; ++p) {
          if (!t.cell_directions(static_cast<int>(h), d, p, wi, wo)) continue;
          m.eval(wi, wo, fr);
          const std::size_t i = t.index(static_cast<int>(h), d, p);
          for (std::size_t c = 0; c < channels; ++c) t.values[c][i] = std::max(0.0, fr[c]);
        }
    });
    into.notes.push_back(path.string() + ": RGL .bsdf tabulated through the renderers' lookup at " +
                         "the centres of a " + std::to_string(n) + " x " + std::to_string(n) +
                         " x " + std::to_string(2 * n) + " isotropic table");
    into.isotropic = std::move(t);
  } else {
    const int nt = 24, np = 48;
    AnisotropicTable t = AnisotropicTable::make(m.channels(), nt, np, nt, np);
    parallel_for(static_cast<std::size_t>(nt), resolve_threads(0), [&](std::size_t ti) {
      std::vector<double> fr(channels);
      for (int pi = 0; pi < np; ++pi)
        for (int to = 0; to < nt; ++to)
          for (int po = 0; po < np; ++po) {
            const Vec3 wi = spherical_to_cartesian(t.theta_centre(static_cast<int>(ti), nt),
                                                   t.phi_centre(pi, np));
            const Vec3 wo = spherical_to_cartesian(t.theta_centre(to, nt), t.phi_centre(po, np));
            m.eval(wi, wo, fr);
            const std::size_t i = t.index(static_cast<int>(ti), pi, to, po);
            for (std::size_t c = 0; c < channels; ++c) t.values[c][i] = std::max(0.0, fr[c]);
          }
    });
    into.notes.push_back(path.string() + ": anisotropic RGL .bsdf tabulated through the " +
                         "renderers' lookup at the centres of a 24 x 48 x 24 x 48 table");
    into.anisotropic = std::move(t);
  }
}

// ---------------------------------------------------------------------------------------------
// The fidelity measure

double fidelity_error(const Brdf& a, const Brdf& b, std::size_t pairs, double max_theta_deg,
                      uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double cos_max = std::cos(deg_to_rad(max_theta_deg));
  const std::size_t channels = std::min(a.channels().size(), b.channels().size());
  std::vector<double> fa(a.channels().size()), fb(b.channels().size());
  double num = 0, den = 0;
  const auto direction = [&] {
    const double z = cos_max + (1.0 - cos_max) * uniform(rng);
    const double phi = 2 * kPi * uniform(rng);
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    return Vec3(r * std::cos(phi), r * std::sin(phi), z);
  };
  for (std::size_t k = 0; k < pairs; ++k) {
    const Vec3 wi = direction(), wo = direction();
    a.eval(wi, wo, fa);
    b.eval(wi, wo, fb);
    for (std::size_t c = 0; c < channels; ++c) {
      const double x = std::cbrt(wi.z() * fa[c]), y = std::cbrt(wi.z() * fb[c]);
      num += (x - y) * (x - y);
      den += y * y;
    }
  }
  return den > 0 ? std::sqrt(num / den) : 0.0;
}

// ---------------------------------------------------------------------------------------------
// Building a file

void RglExportOptions::validate() const {
  if (resolution && (*resolution < 8 || *resolution > 512))
    throw InvalidOption("resolution", "must be in [8, 512], got " + std::to_string(*resolution));
  if (incident_elevations && (*incident_elevations < 2 || *incident_elevations > 90))
    throw InvalidOption("incident_elevations",
                        "must be in [2, 90], got " + std::to_string(*incident_elevations));
  if (ndf_resolution < 8 || ndf_resolution > 1024)
    throw InvalidOption("ndf_resolution",
                        "must be in [8, 1024], got " + std::to_string(ndf_resolution));
  if (vndf_resolution < 8 || vndf_resolution > 1024)
    throw InvalidOption("vndf_resolution",
                        "must be in [8, 1024], got " + std::to_string(vndf_resolution));
  if (!(target_error > 0 && target_error < 1))
    throw InvalidOption("target_error", "must be in (0, 1), got " + std::to_string(target_error));
  if (ndf_lobe_theta_d_deg && !(*ndf_lobe_theta_d_deg >= 0 && *ndf_lobe_theta_d_deg <= 85))
    throw InvalidOption("ndf_lobe_theta_d_deg",
                        "must be in [0, 85] degrees, got " + std::to_string(*ndf_lobe_theta_d_deg));
  if (max_bytes < (64u << 10))
    throw InvalidOption("max_bytes", "must be at least 64 KiB, got " + std::to_string(max_bytes));
}

namespace {

// The highest incident elevation written; directions beyond it take its slice (clamped).
constexpr double kMaxThetaIDeg = 87.0;

// The parts of a file that do not depend on the value grid: NDF, sigma and the incident grid.
// The exporter builds two kinds and keeps the one a coarse file reproduces best:
// - the paper's: the VNDF of each incident elevation as the warp, D floored by 2 % (kPaperFloor),
//   elevations placed over candidates uniform in cos theta;
// - a shared warp (shared_warp): the VNDF at normal incidence as the warp of every elevation, D
//   floored by 30 % (kSharedFloor), candidates uniform in theta. For lobes so sharp that their
//   tail gets a few percent of the nodes (black-obsidian, the steels, chrome); vndf_slice and
//   place_elevations say why.
struct Parameterisation {
  int wn = 128;                   // ndf / sigma columns (u_theta)
  std::vector<float> ndf, sigma;  // [2, wn] each (the row repeated)
  Warp2D ndf_warp, sigma_warp;
  bool shared_warp = false;
  // With a shared warp: its density on the [vn, vn] grid over u_m when it is built from the data
  // (data_warp_density) rather than the VNDF at normal incidence; empty otherwise.
  std::vector<float> shared_density;
};

// Weights of the channels for one "luminance" value: Rec. 709 Y of R, G, B; the mean otherwise.
std::vector<double> luminance_weights(std::size_t channels) {
  if (channels == 3) return {0.2126, 0.7152, 0.0722};
  return std::vector<double>(channels, 1.0 / static_cast<double>(channels));
}

// The integral over the hemisphere of D(m) max(0, w.m) for an isotropic D given at u nodes,
// w at polar angle theta_w (the azimuthal integral in closed form).
double projected_area(const std::vector<double>& d_nodes, double theta_w) {
  const int n = static_cast<int>(d_nodes.size());
  const int steps = 2048;
  double sum = 0;
  const double cw = std::cos(theta_w), sw = std::sin(theta_w);
  for (int k = 0; k < steps; ++k) {
    const double u = (k + 0.5) / steps;
    const double theta = u * u * kPi / 2;
    const double x = u * (n - 1);
    const int i = std::min(static_cast<int>(x), n - 2);
    const double d = d_nodes[i] + (x - i) * (d_nodes[i + 1] - d_nodes[i]);
    const double a = cw * std::cos(theta), b = sw * std::sin(theta);
    double azimuthal;
    if (a >= b)
      azimuthal = 2 * kPi * a;
    else if (a <= -b)
      azimuthal = 0;
    else {
      const double phi0 = std::acos(-a / b);
      azimuthal = 2 * (a * phi0 + b * std::sin(phi0));
    }
    // d theta = pi u du; solid angle sin(theta) d theta d phi.
    sum += d * azimuthal * std::sin(theta) * kPi * u / steps;
  }
  return sum;
}

// The share of the NDF spread uniformly (in projected area) over the hemisphere, so that D covers
// every direction: the warped grid puts about that share of its nodes outside the lobe. With a
// shared warp, a larger share: there a sharp lobe's material is small or exactly zero, and the
// cube root of the measure makes every leak of the interpolation count.
constexpr double kPaperFloor = 0.02;
constexpr double kSharedFloor = 0.3;

// D by power iteration (Dupuy et al. 2015: the retro-reflection f(w, w) is proportional to
// D(w) / (4 cos(w) sigma(w)), so D = f_retro cos sigma[D], normalised to unit projected area),
// floored so it covers every direction ((1 - floor) D + floor / pi). With lobe_theta_d > 0
// the lobe's profile in theta_h at that difference angle (phi_d = 90 deg) takes the
// retro-reflection's place: real materials' lobes widen towards grazing, and a D as wide as them
// there keeps the stored values smooth where they are largest.
Parameterisation make_parameterisation(const Brdf& material, int wn, double lobe_theta_d,
                                       bool shared_warp) {
  Parameterisation p;
  p.wn = wn;
  p.shared_warp = shared_warp;
  const double floor = shared_warp ? kSharedFloor : kPaperFloor;
  const std::vector<double> weights = luminance_weights(material.channels().size());
  std::vector<double> retro(wn), fr(material.channels().size());
  for (int k = 0; k < wn; ++k) {
    const double u = static_cast<double>(k) / (wn - 1);
    const double theta = std::min(u * u * kPi / 2, deg_to_rad(89.0));
    // Retro-reflection (theta_d = 0), or the lobe across the incidence plane at theta_d.
    Vec3 wi = spherical_to_cartesian(theta, 0.0), wo = wi;
    if (lobe_theta_d > 0) from_half_diff({theta, 0.0, lobe_theta_d, kPi / 2}, wi, wo);
    material.eval(wi, wo, fr);
    double y = 0;
    for (std::size_t c = 0; c < fr.size(); ++c) y += weights[c] * std::max(0.0, fr[c]);
    retro[k] = y;
  }
  const double peak = *std::max_element(retro.begin(), retro.end());
  std::vector<double> d(wn), sigma(wn, 1.0);
  const auto normalise = [&](std::vector<double>& dn) {
    // Unit projected area: sigma(normal) = integral D cos = 1.
    const double area = projected_area(dn, 0.0);
    for (double& v : dn) v = area > 0 ? v / area : 1.0 / kPi;
  };
  for (int k = 0; k < wn; ++k) {
    const double theta = std::pow(static_cast<double>(k) / (wn - 1), 2) * kPi / 2;
    d[k] = std::max(retro[k], 1e-6 * peak + 1e-12) * std::max(std::cos(theta), 0.05);
  }
  normalise(d);
  for (int iteration = 0; iteration < 6; ++iteration) {
    for (int k = 0; k < wn; ++k) {
      const double theta = std::pow(static_cast<double>(k) / (wn - 1), 2) * kPi / 2;
      sigma[k] = projected_area(d, theta);
    }
    for (int k = 0; k < wn; ++k) {
      const double theta = std::pow(static_cast<double>(k) / (wn - 1), 2) * kPi / 2;
      d[k] = std::max(retro[k], 1e-6 * peak + 1e-12) * std::max(std::cos(theta), 0.05) * sigma[k];
    }
    normalise(d);
  }
  for (double& v : d) v = (1 - floor) * v + floor / kPi;
  p.ndf.resize(2 * static_cast<std::size_t>(wn));
  p.sigma.resize(2 * static_cast<std::size_t>(wn));
  for (int k = 0; k < wn; ++k) {
    const double theta = std::pow(static_cast<double>(k) / (wn - 1), 2) * kPi / 2;
    const float s = static_cast<float>(projected_area(d, theta));
    p.ndf[k] = p.ndf[wn + k] = static_cast<float>(d[k]);
    p.sigma[k] = p.sigma[wn + k] = std::max(s, 1e-6f);
  }
  p.ndf_warp = Warp2D(static_cast<uint32_t>(wn), 2, p.ndf, {}, false);
  p.sigma_warp = Warp2D(static_cast<uint32_t>(wn), 2, p.sigma, {}, false);
  return p;
}

// The warp's density of one incident elevation on its [vn, vn] grid over u_m (columns u_theta,
// rows u_phi relative to phi_i), with the Jacobian of the u-parameterisation: the VNDF
// D(m) max(0, wi.m) / sigma(wi) of that elevation (the paper's), or with a shared warp the VNDF
// at normal incidence for every elevation. The readers interpolate the values of two elevations
// at the same warped point; with the VNDF of each elevation that point is a different half
// vector in each of them wherever the warp is compressed (a sharp lobe leaves its tail a few
// percent of the nodes, and a small change of the lobe's share between elevations moves the
// tail's nodes by tens of degrees), so the readers blend values of unrelated directions there.
// One warp for every elevation keeps each node at the same half vector; any density is valid for
// the readers (their sampling pdf is the warp's own), and at normal incidence it covers every
// half vector of the upper hemisphere.
std::vector<float> vndf_slice(const Parameterisation& p, float theta_i, int vn) {
  if (p.shared_warp && !p.shared_density.empty()) return p.shared_density;
  if (p.shared_warp) theta_i = 0.f;
  std::vector<float> out(static_cast<std::size_t>(vn) * vn);
  const float sigma_i = p.sigma_warp.eval(theta2u(theta_i), 0.5f, nullptr);
  const float wi[3] = {std::sin(theta_i), 0.f, std::cos(theta_i)};
  for (int y = 0; y < vn; ++y)
    for (int x = 0; x < vn; ++x) {
      const float ux = static_cast<float>(x) / static_cast<float>(vn - 1);
      const float uy = static_cast<float>(y) / static_cast<float>(vn - 1);
      const float theta_m = u2theta(ux), phi_m = u2phi(uy);
      const float m[3] = {std::sin(theta_m) * std::cos(phi_m), std::sin(theta_m) * std::sin(phi_m),
                          std::cos(theta_m)};
      const float dot = std::max(0.f, wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2]);
      const float d = p.ndf_warp.eval(ux, uy, nullptr);
      out[static_cast<std::size_t>(y) * vn + x] =
          d * dot / sigma_i * 2.f * kPiF * kPiF * ux * std::sin(theta_m);
    }
  return out;
}

// A shared warp built from the data rather than from D (equidistribution): nodes where the
// cube-rooted material changes and the measure's pairs fall, few inside flat regions (a sharp
// lobe's exactly-zero neighbourhood). At the nodes of the [vn, vn] grid over u_m and at
// incident elevations uniform in theta up to 80 degrees, g = cbrt(cos_i Y(wi, reflect(wi, m)))
// and w = cos theta_d sin theta_m u_theta, the measure's density of pairs over u_m up to a
// constant factor (0 where wo is beyond 80 degrees); the density is (sum over the elevations of (w
// + 1e-3)^2 |grad g|^2) ^ 1/4, made symmetric in phi_m (isotropic materials) and blurred by one 3 x
// 3 pass so the warp's piecewise-bilinear inversion stays smooth. The same density serves every
// elevation, so a warped point is one half vector in every slice. On black-obsidian (fitted values)
// E 0.025 at N 144 / 22 elevations (mixed 80 / 20 with the VNDF at normal incidence) against 0.032
// with that VNDF alone; unmixed at N 112 / 36, 0.019 against 0.035 with that VNDF; the exponents
// were chosen by that material's E (docs/rgl.md).
std::vector<float> data_warp_density(const Brdf& material, int vn) {
  const std::size_t vv = static_cast<std::size_t>(vn) * vn;
  const int elevations = 24;
  const std::vector<double> weights = luminance_weights(material.channels().size());
  const double cos_max = std::cos(deg_to_rad(80.0));
  std::vector<std::vector<double>> indicator(elevations, std::vector<double>(vv, 0.0));
  parallel_for(elevations, resolve_threads(0), [&](std::size_t k) {
    const double theta_i = deg_to_rad(80.0) * static_cast<double>(k) / (elevations - 1);
    const Vec3 wi(std::sin(theta_i), 0.0, std::cos(theta_i));
    std::vector<double> fr(material.channels().size());
    std::vector<double> g(vv, 0.0), w(vv, 0.0);
    for (int y = 0; y < vn; ++y)
      for (int x = 0; x < vn; ++x) {
        const double ux = static_cast<double>(x) / (vn - 1), uy = static_cast<double>(y) / (vn - 1);
        const double theta_m = ux * ux * kPi / 2, phi_m = (2 * uy - 1) * kPi;
        const Vec3 wm = spherical_to_cartesian(theta_m, phi_m);
        const double cos_d = wi.dot(wm);
        const Vec3 wo = 2.0 * cos_d * wm - wi;
        if (wo.z() <= 0 || cos_d <= 0) continue;
        material.eval(wi, wo, fr);
        double lum = 0;
        for (std::size_t c = 0; c < fr.size(); ++c) lum += weights[c] * std::max(0.0, fr[c]);
        const std::size_t i = static_cast<std::size_t>(y) * vn + x;
        g[i] = std::cbrt(lum * wi.z());
        w[i] = wo.z() >= cos_max ? cos_d * std::sin(theta_m) * ux : 0.0;
      }
    for (int y = 0; y < vn; ++y)
      for (int x = 0; x < vn; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * vn + x;
        double grad = 0;
        if (x + 1 < vn) grad += std::pow(g[i + 1] - g[i], 2);
        if (x > 0) grad += std::pow(g[i] - g[i - 1], 2);
        if (y + 1 < vn) grad += std::pow(g[i + vn] - g[i], 2);
        if (y > 0) grad += std::pow(g[i] - g[i - vn], 2);
        indicator[k][i] = std::pow(w[i] + 1e-3, 2) * grad;
      }
  });
  std::vector<double> sum(vv, 0.0);
  for (const auto& e : indicator)
    for (std::size_t i = 0; i < vv; ++i) sum[i] += e[i];
  for (int y = 0; y < vn / 2; ++y)
    for (int x = 0; x < vn; ++x) {
      const std::size_t a = static_cast<std::size_t>(y) * vn + x,
                        b = static_cast<std::size_t>(vn - 1 - y) * vn + x;
      sum[a] = sum[b] = 0.5 * (sum[a] + sum[b]);
    }
  double peak = 0;
  for (double& v : sum) {
    v = std::pow(v, 0.25);
    peak = std::max(peak, v);
  }
  std::vector<float> out(vv);
  for (int y = 0; y < vn; ++y)
    for (int x = 0; x < vn; ++x) {
      double acc = 0, total = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= vn || yy >= vn) continue;
          const double k = (dx == 0 ? 2 : 1) * (dy == 0 ? 2 : 1);
          acc += k * sum[static_cast<std::size_t>(yy) * vn + xx];
          total += k;
        }
      // A uniform floor far below the mean keeps every cell of the warp sampleable.
      out[static_cast<std::size_t>(y) * vn + x] =
          static_cast<float>(acc / total / (peak > 0 ? peak : 1.0) + 1e-4);
    }
  return out;
}

// One incident elevation's values on the N x N warped grid (channel-major) and luminance.
struct Slice {
  std::vector<float> values, luminance;
};

Slice value_slice(const Brdf& material, const Parameterisation& p, const Warp2D& vndf,
                  float theta_i, std::size_t channels, int n, const std::vector<double>& weights) {
  Slice s;
  const std::size_t nn = static_cast<std::size_t>(n) * n;
  s.values.assign(channels * nn, 0.f);
  s.luminance.assign(nn, 0.f);
  const float params[2] = {0.f, theta_i};
  const float sigma_i = p.sigma_warp.eval(theta2u(theta_i), 0.5f, nullptr);
  const Vec3 wi(std::sin(static_cast<double>(theta_i)), 0.0,
                std::cos(static_cast<double>(theta_i)));
  std::vector<double> fr(material.channels().size());
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const Warp2D::Point m =
          vndf.sample(static_cast<float>(x) / static_cast<float>(n - 1),
                      static_cast<float>(y) / static_cast<float>(n - 1), params);
      const double theta_m = u2theta(m.x), phi_m = u2phi(m.y);
      const Vec3 wm = spherical_to_cartesian(theta_m, phi_m);
      const Vec3 wo = 2.0 * wi.dot(wm) * wm - wi;
      const std::size_t i = static_cast<std::size_t>(y) * n + x;
      double lum = 0;
      if (wo.z() > 0) {
        material.eval(wi, wo, fr);
        const float d = p.ndf_warp.eval(m.x, m.y, nullptr);
        const double to_stored = 4.0 * sigma_i / d;
        for (std::size_t c = 0; c < channels; ++c) {
          const double f = fr[fr.size() == 1 ? 0 : c];
          s.values[c * nn + i] = static_cast<float>(f * to_stored);
          lum += weights[c] * f * to_stored;
        }
      }
      s.luminance[i] = static_cast<float>(std::max(lum, 0.0));
    }
  // A slice of all-zero luminance cannot be normalised: a tiny uniform floor keeps it sampleable.
  float peak = 0;
  for (float v : s.luminance) peak = std::max(peak, v);
  for (float& v : s.luminance) v += std::max(peak * 1e-4f, 1e-12f);
  return s;
}

// With a warp built from the data, the elevations' density is 85 % uniform (in theta) and 15 %
// where the values change: the warp already follows the material, and the remaining error is
// spread over every elevation (black-obsidian at N 144 / 22 elevations: E 0.024 against 0.025
// with half uniform, 0.029 with 30 %).
constexpr double kDataWarpUniformElevations = 0.85;

// Incident elevations where the material changes: a density over candidate elevations (uniform
// in cos theta, or in theta with a shared warp) that is half uniform and half proportional to
// how much the (cube-rooted) values on a coarse warped grid change from one candidate to the
// next; the elevations sit at its quantiles. (With a shared warp, candidates uniform in cos theta
// left the first gap near 20 degrees, where a sharp lobe's neighbourhood changes with theta_d:
// black-obsidian E 0.035 against 0.032.)
std::vector<float> place_elevations(const Brdf& material, const Parameterisation& p, int count,
                                    std::size_t channels, const std::vector<double>& weights,
                                    int vn) {
  const int candidates = 48;
  const double max_theta = deg_to_rad(kMaxThetaIDeg);
  std::vector<float> theta(candidates);
  for (int k = 0; k < candidates; ++k)
    theta[k] = static_cast<float>(
        p.shared_warp ? max_theta * k / (candidates - 1.0)
                      : std::acos(1.0 - (1.0 - std::cos(max_theta)) * k / (candidates - 1.0)));
  const int coarse = 16;
  std::vector<std::vector<float>> feature(candidates);
  parallel_for(candidates, resolve_threads(0), [&](std::size_t k) {
    const std::vector<float> v = vndf_slice(p, theta[k], vn);
    const Warp2D warp(static_cast<uint32_t>(vn), static_cast<uint32_t>(vn), v,
                      {std::vector<float>{0.f}, std::vector<float>{theta[k]}}, true);
    const Slice s = value_slice(material, p, warp, theta[k], channels, coarse, weights);
    feature[k].resize(s.luminance.size());
    for (std::size_t i = 0; i < s.luminance.size(); ++i) feature[k][i] = std::cbrt(s.luminance[i]);
  });
  std::vector<double> change(candidates - 1);
  double total_change = 0, scale = 0;
  for (const auto& f : feature)
    for (float v : f) scale += static_cast<double>(v) * v;
  scale = std::sqrt(scale / candidates) + 1e-30;
  for (int k = 0; k + 1 < candidates; ++k) {
    double d = 0;
    for (std::size_t i = 0; i < feature[k].size(); ++i)
      d += std::pow(feature[k + 1][i] - feature[k][i], 2);
    change[k] = std::sqrt(d) / scale;
    total_change += change[k];
  }
  std::vector<double> cumulative(candidates, 0.0);
  const double uni = p.shared_density.empty() ? 0.5 : kDataWarpUniformElevations;
  for (int k = 0; k + 1 < candidates; ++k)
    cumulative[k + 1] =
        cumulative[k] + uni / (candidates - 1) +
        (total_change > 0 ? (1 - uni) * change[k] / total_change : (1 - uni) / (candidates - 1));
  std::vector<float> out(count);
  for (int j = 0; j < count; ++j) {
    const double q = cumulative.back() * j / (count - 1);
    int k = 0;
    while (k + 2 < candidates && cumulative[k + 1] < q) ++k;
    const double t = (q - cumulative[k]) / std::max(cumulative[k + 1] - cumulative[k], 1e-30);
    out[j] = static_cast<float>(theta[k] + std::clamp(t, 0.0, 1.0) * (theta[k + 1] - theta[k]));
  }
  out.front() = 0.f;
  out.back() = static_cast<float>(max_theta);
  for (int j = 1; j < count; ++j) out[j] = std::max(out[j], std::nextafter(out[j - 1], 2.f));
  return out;
}

std::size_t file_bytes(int n, int elevations, std::size_t channels, int vn, int wn) {
  return static_cast<std::size_t>(elevations) * n * n * 4 * (channels + 1) +
         static_cast<std::size_t>(elevations) * vn * vn * 4 + 4 * 4 * static_cast<std::size_t>(wn) +
         4096;
}

// The fit of the stored values (fit_values): pairs drawn per node (at most this many target
// values in all), iterations, and the floor of its weights relative to the data's scale.
constexpr std::size_t kFitPairsPerNode = 5;
constexpr std::size_t kFitSampleBudget = 12'000'000;
constexpr int kFitIterations = 8;
constexpr double kFitWeightFloor = 1e-2;

// The cube root to 1e-5 relative (the fit's weights need no more): a first guess from the
// float's exponent bits, refined by two Newton steps.
double approximate_cbrt(double v) {
  const float x = static_cast<float>(v);
  if (!(x >= 1e-30f)) return v > 0 ? std::cbrt(v) : 0.0;
  float y = std::bit_cast<float>(std::bit_cast<uint32_t>(x) / 3 + 709921077u);
  y = (2.f * y + x / (y * y)) * (1.f / 3.f);
  y = (2.f * y + x / (y * y)) * (1.f / 3.f);
  return static_cast<double>(y);
}

// The stored values fitted to the fidelity measure rather than point-sampled at the nodes: the
// readers interpolate the values bilinearly within a slice and linearly between the incident
// elevations around theta_i, so next to a region where the material is exactly zero a
// point-sampled node leaks into it, and the cube root makes that leak count. Over direction pairs
// drawn as the measure draws them (uniform in solid angle, both polar angles up to 80 degrees;
// other pairs than the exporter's estimate), the values minimise sum cbrt(cos_i f_file) -
// cbrt(cos_i f) squared, non-negative: iteratively reweighted least squares whose weights make
// the weighted residuals' gradient that of the cube-root measure at the current values (so its
// fixed points are the measure's stationary points), each step a projected simultaneous (SIRT)
// update of every node from the pairs it takes part in.
// Nodes no pair reaches (directions beyond 80 degrees) keep their sampled values. The order of
// the sums does not depend on the threads (a slice's pairs are summed by one thread).
void fit_values(const Brdf& material, const Parameterisation& p, const Warp2D& vndf,
                const std::vector<float>& theta, std::size_t channels, int n,
                std::vector<float>& values, int threads) {
  const std::size_t nn = static_cast<std::size_t>(n) * n, slices = theta.size();
  if (slices < 2) return;
  const std::size_t nodes = slices * nn;
  const std::size_t pairs =
      std::min<std::size_t>(kFitPairsPerNode * nodes, kFitSampleBudget / channels);
  struct Pair {
    uint32_t node;  // ix + iy n within the lower slice
    float w, fx, fy, scale, cos_weight;
  };
  // The pairs of each lower slice k, drawn in fixed blocks with their own seeds.
  const std::size_t blocks = 64, per_block = (pairs + blocks - 1) / blocks;
  std::vector<std::vector<Pair>> block_pairs(blocks);
  std::vector<std::vector<uint32_t>> block_slice(blocks);
  std::vector<std::vector<float>> block_target(blocks);
  const double cos_max = std::cos(deg_to_rad(80.0));
  parallel_for(blocks, resolve_threads(threads), [&](std::size_t b) {
    std::mt19937_64 rng(0x6a09e667f3bcc908ull + b);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    std::vector<double> fr(material.channels().size());
    const auto direction = [&](double phi) {
      const double z = cos_max + (1.0 - cos_max) * uniform(rng);
      const double r = std::sqrt(std::max(0.0, 1 - z * z));
      return Vec3(r * std::cos(phi), r * std::sin(phi), z);
    };
    for (std::size_t k = 0; k < per_block; ++k) {
      const Vec3 wi = direction(0.0), wo = direction(2 * kPi * uniform(rng));
      // As RglMaterial::eval finds the warped point, the slices and the scale.
      const float wi_f[3] = {static_cast<float>(wi.x()), static_cast<float>(wi.y()),
                             static_cast<float>(wi.z())};
      float wm[3] = {static_cast<float>(wi.x() + wo.x()), static_cast<float>(wi.y() + wo.y()),
                     static_cast<float>(wi.z() + wo.z())};
      const float len = std::sqrt(wm[0] * wm[0] + wm[1] * wm[1] + wm[2] * wm[2]);
      if (!(len > 0)) continue;
      for (float& c : wm) c /= len;
      const float theta_i = elevation(wi_f[0], wi_f[1], wi_f[2]);
      const float phi_i = std::atan2(wi_f[1], wi_f[0]);
      const float theta_m = elevation(wm[0], wm[1], wm[2]);
      const float phi_m = std::atan2(wm[1], wm[0]);
      float u_wm[2] = {theta2u(theta_m), phi2u(phi_m - phi_i)};
      u_wm[1] -= std::floor(u_wm[1]);
      const float params[2] = {phi_i, theta_i};
      const Warp2D::Point s = vndf.invert(u_wm[0], u_wm[1], params);
      const float scale = p.ndf_warp.eval(u_wm[0], u_wm[1], nullptr) /
                          (4.f * p.sigma_warp.eval(theta2u(theta_i), phi2u(phi_i), nullptr));
      const uint32_t slice = find_interval(static_cast<uint32_t>(slices),
                                           [&](uint32_t i) { return theta[i] <= theta_i; });
      const float w =
          std::clamp((theta_i - theta[slice]) / (theta[slice + 1] - theta[slice]), 0.f, 1.f);
      const float px = s.x * static_cast<float>(n - 1), py = s.y * static_cast<float>(n - 1);
      const uint32_t ix =
          std::min(static_cast<uint32_t>(std::max(px, 0.f)), static_cast<uint32_t>(n - 2));
      const uint32_t iy =
          std::min(static_cast<uint32_t>(std::max(py, 0.f)), static_cast<uint32_t>(n - 2));
      material.eval(wi, wo, fr);
      block_pairs[b].push_back({ix + iy * static_cast<uint32_t>(n), w, px - static_cast<float>(ix),
                                py - static_cast<float>(iy), scale,
                                static_cast<float>(std::cbrt(wi.z() * wi.z()))});
      block_slice[b].push_back(slice);
      for (std::size_t c = 0; c < channels; ++c)
        block_target[b].push_back(static_cast<float>(std::max(0.0, fr[fr.size() == 1 ? 0 : c])));
    }
  });
  // Gathered by lower slice, in block order.
  std::vector<std::vector<Pair>> by_slice(slices);
  std::vector<std::vector<float>> target(slices);
  for (std::size_t b = 0; b < blocks; ++b)
    for (std::size_t i = 0; i < block_pairs[b].size(); ++i) {
      const uint32_t k = block_slice[b][i];
      by_slice[k].push_back(block_pairs[b][i]);
      target[k].insert(target[k].end(), block_target[b].begin() + i * channels,
                       block_target[b].begin() + (i + 1) * channels);
    }
  block_pairs.clear();
  block_target.clear();
  // Each slice's pairs in the order of their nodes, so that the sweeps below walk the value
  // grids in order; the target values' cube roots beside the values.
  std::vector<std::vector<float>> target_cbrt(slices);
  parallel_for(slices, resolve_threads(threads), [&](std::size_t k) {
    std::vector<uint32_t> order(by_slice[k].size());
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
      return by_slice[k][a].node < by_slice[k][b].node;
    });
    std::vector<Pair> pairs_sorted(order.size());
    std::vector<float> sorted(order.size() * channels);
    for (std::size_t i = 0; i < order.size(); ++i) {
      pairs_sorted[i] = by_slice[k][order[i]];
      for (std::size_t c = 0; c < channels; ++c)
        sorted[i * channels + c] = target[k][order[i] * channels + c];
    }
    by_slice[k] = std::move(pairs_sorted);
    target[k] = std::move(sorted);
    target_cbrt[k].resize(target[k].size());
    for (std::size_t i = 0; i < target[k].size(); ++i) target_cbrt[k][i] = std::cbrt(target[k][i]);
  });
  // The weights' floor: a small fraction of the mean squared cube root of the data.
  double mean_square = 0;
  std::size_t count = 0;
  for (const auto& t : target)
    for (float f : t) {
      mean_square += std::cbrt(static_cast<double>(f) * f);
      ++count;
    }
  const double floor = kFitWeightFloor * (count ? mean_square / count : 1.0);
  std::vector<double> step(values.size()), norm(values.size());
  for (int iteration = 0; iteration < kFitIterations; ++iteration) {
    std::fill(step.begin(), step.end(), 0.0);
    std::fill(norm.begin(), norm.end(), 0.0);
    // Pairs of lower slice k touch slices k and k + 1: the even k, then the odd k, in parallel.
    for (std::size_t parity = 0; parity < 2; ++parity) {
      const std::size_t groups = (slices - 1 + 1 - parity) / 2;
      parallel_for(groups, resolve_threads(threads), [&](std::size_t g) {
        const std::size_t k = 2 * g + parity;
        if (k + 1 >= slices) return;
        for (std::size_t i = 0; i < by_slice[k].size(); ++i) {
          const Pair& q = by_slice[k][i];
          const double a00 = (1 - q.fx) * (1 - q.fy), a10 = q.fx * (1 - q.fy);
          const double a01 = (1 - q.fx) * q.fy, a11 = q.fx * q.fy;
          const std::size_t at[4] = {q.node, q.node + 1, q.node + static_cast<std::size_t>(n),
                                     q.node + static_cast<std::size_t>(n) + 1};
          const double bilinear[4] = {a00, a10, a01, a11};
          for (std::size_t c = 0; c < channels; ++c) {
            const std::size_t lower = (k * channels + c) * nn, upper = lower + channels * nn;
            double v0 = 0, v1 = 0;
            for (int j = 0; j < 4; ++j) {
              v0 += bilinear[j] * values[lower + at[j]];
              v1 += bilinear[j] * values[upper + at[j]];
            }
            const double fit = q.scale * ((1 - q.w) * v0 + q.w * v1);
            const double f = target[k][i * channels + c];
            const double x = approximate_cbrt(fit), y = target_cbrt[k][i * channels + c];
            const double d = x * x + x * y + y * y + floor;
            const double weight = q.cos_weight / (d * (3 * x * x + floor));
            const double r = weight * (f - fit) * q.scale, s = weight * q.scale * q.scale;
            for (int j = 0; j < 4; ++j) {
              step[lower + at[j]] += (1 - q.w) * bilinear[j] * r;
              norm[lower + at[j]] += (1 - q.w) * bilinear[j] * s;
              step[upper + at[j]] += q.w * bilinear[j] * r;
              norm[upper + at[j]] += q.w * bilinear[j] * s;
            }
          }
        }
      });
    }
    for (std::size_t i = 0; i < values.size(); ++i)
      if (norm[i] > 0) values[i] = static_cast<float>(std::max(0.0, values[i] + step[i] / norm[i]));
  }
}

std::vector<uint8_t> build_once(const Brdf& material, const Parameterisation& p,
                                const RglExportOptions& opts, int n, int elevations,
                                const std::vector<Channel>& out_channels,
                                std::vector<float>* theta_out, bool fit) {
  const std::size_t channels = out_channels.size();
  const std::vector<double> weights = luminance_weights(channels);
  const int vn = opts.vndf_resolution;
  const std::vector<float> theta = place_elevations(material, p, elevations, channels, weights, vn);
  if (theta_out) *theta_out = theta;
  const std::size_t vv = static_cast<std::size_t>(vn) * vn;
  std::vector<float> vndf(theta.size() * vv);
  for (std::size_t k = 0; k < theta.size(); ++k) {
    const std::vector<float> v = vndf_slice(p, theta[k], vn);
    std::copy(v.begin(), v.end(), vndf.begin() + static_cast<std::ptrdiff_t>(k * vv));
  }
  const Warp2D vndf_warp(static_cast<uint32_t>(vn), static_cast<uint32_t>(vn), vndf,
                         {std::vector<float>{0.f}, theta}, true);
  const std::size_t nn = static_cast<std::size_t>(n) * n;
  std::vector<float> values(theta.size() * channels * nn), luminance(theta.size() * nn);
  parallel_for(theta.size(), resolve_threads(opts.threads), [&](std::size_t k) {
    const Slice s = value_slice(material, p, vndf_warp, theta[k], channels, n, weights);
    std::copy(s.values.begin(), s.values.end(),
              values.begin() + static_cast<std::ptrdiff_t>(k * channels * nn));
    std::copy(s.luminance.begin(), s.luminance.end(),
              luminance.begin() + static_cast<std::ptrdiff_t>(k * nn));
  });
  if (fit) {
    fit_values(material, p, vndf_warp, theta, channels, n, values, opts.threads);
    for (std::size_t k = 0; k < theta.size(); ++k) {
      float* lum = luminance.data() + k * nn;
      float peak = 0;
      for (std::size_t i = 0; i < nn; ++i) {
        double y = 0;
        for (std::size_t c = 0; c < channels; ++c)
          y += weights[c] * values[(k * channels + c) * nn + i];
        lum[i] = static_cast<float>(std::max(y, 0.0));
        peak = std::max(peak, lum[i]);
      }
      for (std::size_t i = 0; i < nn; ++i) lum[i] += std::max(peak * 1e-4f, 1e-12f);
    }
  }
  TensorFile file;
  TensorField description;
  description.name = "description";
  description.dtype = TensorDtype::U8;
  description.shape = {opts.description.size()};
  description.data.assign(opts.description.begin(), opts.description.end());
  file.fields.push_back(std::move(description));
  TensorField jacobian;
  jacobian.name = "jacobian";
  jacobian.dtype = TensorDtype::U8;
  jacobian.shape = {1};
  jacobian.data = {1};
  file.fields.push_back(std::move(jacobian));
  const uint64_t nt = theta.size(), wn = static_cast<uint64_t>(p.wn);
  file.fields.push_back(float_field("theta_i", {nt}, theta));
  file.fields.push_back(float_field("phi_i", {1}, {0.f}));
  file.fields.push_back(float_field("ndf", {2, wn}, p.ndf));
  file.fields.push_back(float_field("sigma", {2, wn}, p.sigma));
  file.fields.push_back(
      float_field("vndf", {1, nt, static_cast<uint64_t>(vn), static_cast<uint64_t>(vn)}, vndf));
  file.fields.push_back(float_field(
      "luminance", {1, nt, static_cast<uint64_t>(n), static_cast<uint64_t>(n)}, luminance));
  if (opts.spectral) {
    file.fields.push_back(float_field(
        "spectra", {1, nt, channels, static_cast<uint64_t>(n), static_cast<uint64_t>(n)}, values));
    std::vector<float> nm;
    for (const Channel& c : out_channels) nm.push_back(static_cast<float>(*c.wavelength_nm));
    file.fields.push_back(float_field("wavelengths", {channels}, nm));
  } else {
    file.fields.push_back(float_field(
        "rgb", {1, nt, channels, static_cast<uint64_t>(n), static_cast<uint64_t>(n)}, values));
  }
  return format_tensor_file(file);
}

// A material presenting another's channels in a new order (spectral files need increasing
// wavelengths), or its one channel as three.
class ChannelView final : public Brdf {
 public:
  ChannelView(const Brdf& inner, std::vector<std::size_t> order, std::vector<Channel> channels)
      : inner_(inner), order_(std::move(order)), channels_(std::move(channels)) {}
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    thread_local std::vector<double> buffer;
    buffer.resize(inner_.channels().size());
    inner_.eval(wi, wo, buffer);
    for (std::size_t c = 0; c < order_.size() && c < fr.size(); ++c) fr[c] = buffer[order_[c]];
  }
  std::string name() const override { return inner_.name(); }

 private:
  const Brdf& inner_;
  std::vector<std::size_t> order_;
  std::vector<Channel> channels_;
};

// RGB to spectrum, for spectral files of RGB data: the spectrum at the file's wavelengths
// (kUpsampleNm) is c_R b_R + c_G b_G + c_B b_B over smooth step functions summing to 1 (blue
// below 490 nm, red above 590 nm, green between, 15 nm wide), with c chosen so the spectrum as a
// renderer sees it (linear between the wavelengths, constant beyond them) projects back onto the
// RGB exactly: XYZ by the CIE 1931 observer (Wyman, Sloan & Shirley 2013's multi-lobe fit) under
// an equal-energy illuminant, linear sRGB primaries, white-balanced so a constant spectrum is
// grey. A constant (grey) RGB gives a constant spectrum.
constexpr std::array<double, 10> kUpsampleNm = {400, 430, 460, 490, 520, 550, 580, 610, 640, 670};

double lobe(double x, double mu, double s1, double s2) {
  const double t = (x - mu) / (x < mu ? s1 : s2);
  return std::exp(-0.5 * t * t);
}

std::array<double, 3> cie_xyz(double nm) {
  return {1.056 * lobe(nm, 599.8, 37.9, 31.0) + 0.362 * lobe(nm, 442.0, 16.0, 26.7) -
              0.065 * lobe(nm, 501.1, 20.4, 26.2),
          0.821 * lobe(nm, 568.8, 46.9, 40.5) + 0.286 * lobe(nm, 530.9, 16.3, 31.1),
          1.217 * lobe(nm, 437.0, 11.8, 36.0) + 0.681 * lobe(nm, 459.0, 26.0, 13.8)};
}

std::array<double, 3> srgb_of_xyz(const std::array<double, 3>& x) {
  return {3.2406 * x[0] - 1.5372 * x[1] - 0.4986 * x[2],
          -0.9689 * x[0] + 1.8758 * x[1] + 0.0415 * x[2],
          0.0557 * x[0] - 0.2040 * x[1] + 1.0570 * x[2]};
}

std::array<double, 3> rgb_basis(double nm) {
  const double blue = 1.0 / (1.0 + std::exp((nm - 490.0) / 15.0));
  const double red = 1.0 / (1.0 + std::exp(-(nm - 590.0) / 15.0));
  return {red, 1.0 - red - blue, blue};
}

struct Upsampling {
  // project[i][l]: channel i of the RGB of a spectrum with value 1 at wavelength l (0 at the
  // others), as a renderer interpolates it; to_spectrum[l][j]: spectrum at l per unit of RGB j.
  std::array<std::array<double, kUpsampleNm.size()>, 3> project{};
  std::array<std::array<double, 3>, kUpsampleNm.size()> to_spectrum{};

  Upsampling() {
    const std::size_t n = kUpsampleNm.size();
    std::array<double, 3> white{};
    for (int nm = 360; nm <= 830; ++nm) {
      const std::array<double, 3> rgb = srgb_of_xyz(cie_xyz(nm));
      // The hat functions of linear interpolation, constant beyond the ends.
      std::vector<double> hat(n, 0.0);
      if (nm <= kUpsampleNm.front()) {
        hat.front() = 1;
      } else if (nm >= kUpsampleNm.back()) {
        hat.back() = 1;
      } else {
        std::size_t l = 0;
        while (kUpsampleNm[l + 1] < nm) ++l;
        const double t = (nm - kUpsampleNm[l]) / (kUpsampleNm[l + 1] - kUpsampleNm[l]);
        hat[l] = 1 - t;
        hat[l + 1] = t;
      }
      for (int i = 0; i < 3; ++i) {
        white[i] += rgb[i];
        for (std::size_t l = 0; l < n; ++l) project[i][l] += rgb[i] * hat[l];
      }
    }
    for (int i = 0; i < 3; ++i)
      for (std::size_t l = 0; l < n; ++l) project[i][l] /= white[i];
    // M = project * basis (3 x 3), then to_spectrum = basis * M^-1.
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    for (int i = 0; i < 3; ++i)
      for (std::size_t l = 0; l < n; ++l) {
        const std::array<double, 3> b = rgb_basis(kUpsampleNm[l]);
        for (int j = 0; j < 3; ++j) m(i, j) += project[i][l] * b[j];
      }
    const Eigen::Matrix3d inv = m.inverse();
    for (std::size_t l = 0; l < n; ++l) {
      const std::array<double, 3> b = rgb_basis(kUpsampleNm[l]);
      for (int j = 0; j < 3; ++j) {
        to_spectrum[l][j] = 0;
        for (int k = 0; k < 3; ++k) to_spectrum[l][j] += b[k] * inv(k, j);
      }
    }
  }
  static const Upsampling& get() {
    static const Upsampling u;
    return u;
  }
};

// An RGB material seen as spectra at kUpsampleNm.
class SpectralView final : public Brdf {
 public:
  explicit SpectralView(const Brdf& rgb) : rgb_(rgb) {
    for (double nm : kUpsampleNm) {
      char name[16];
      std::snprintf(name, sizeof name, "%gnm", nm);
      channels_.push_back({name, nm});
    }
  }
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    double rgb[3];
    rgb_.eval(wi, wo, rgb);
    const Upsampling& u = Upsampling::get();
    for (std::size_t l = 0; l < channels_.size() && l < fr.size(); ++l)
      fr[l] = u.to_spectrum[l][0] * rgb[0] + u.to_spectrum[l][1] * rgb[1] +
              u.to_spectrum[l][2] * rgb[2];
  }
  std::string name() const override { return rgb_.name(); }

 private:
  const Brdf& rgb_;
  std::vector<Channel> channels_;
};

// A spectral material (at kUpsampleNm) seen as RGB through the same projection.
class RgbOfSpectra final : public Brdf {
 public:
  explicit RgbOfSpectra(const Brdf& spectral) : spectral_(spectral) {}
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    double s[kUpsampleNm.size()];
    spectral_.eval(wi, wo, s);
    const Upsampling& u = Upsampling::get();
    for (std::size_t i = 0; i < 3 && i < fr.size(); ++i) {
      fr[i] = 0;
      for (std::size_t l = 0; l < kUpsampleNm.size(); ++l) fr[i] += u.project[i][l] * s[l];
    }
  }
  std::string name() const override { return spectral_.name(); }

 private:
  const Brdf& spectral_;
  std::vector<Channel> channels_ = rgb_channels();
};

}  // namespace

// Direction pairs of the exporter's own estimate of E (the lookup of a built file against the
// data).
constexpr std::size_t kEstimatePairs = 40000;

std::vector<uint8_t> build_rgl(const Brdf& material, const RglExportOptions& opts,
                               RglExportReport* report) {
  opts.validate();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Channel>& in = material.channels();
  std::vector<std::size_t> order;
  std::vector<Channel> out_channels;
  std::vector<std::string> notes;
  const bool rgb_data = in.size() == 1 || (in.size() == 3 && in[0].name == "R" &&
                                           in[1].name == "G" && in[2].name == "B");
  if (opts.spectral && !rgb_data) {
    for (const Channel& c : in)
      if (!c.wavelength_nm)
        throw Error("a spectral .bsdf needs a wavelength for every channel; channel " + c.name +
                    " has none");
    order.resize(in.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return *in[a].wavelength_nm < *in[b].wavelength_nm;
    });
    for (std::size_t k : order) out_channels.push_back(in[k]);
    for (std::size_t k = 1; k < out_channels.size(); ++k)
      if (!(*out_channels[k].wavelength_nm > *out_channels[k - 1].wavelength_nm))
        throw Error("a spectral .bsdf needs distinct wavelengths; two channels are at " +
                    std::to_string(*out_channels[k].wavelength_nm) + " nm");
  } else if (in.size() == 3) {
    order = {0, 1, 2};
    out_channels = in;
  } else if (in.size() == 1) {
    order = {0, 0, 0};
    out_channels = rgb_channels();
    notes.push_back("channel " + in[0].name + " written as R, G and B (an RGB .bsdf holds 3)");
  } else {
    throw Error("an RGB .bsdf holds 3 channels (R, G, B) or 1 (grey); the data has " +
                std::to_string(in.size()) + " (write a spectral file for more)");
  }
  const ChannelView channel_view(material, order, out_channels);
  // Spectral files of RGB data hold the upsampled spectra (E is measured back in RGB).
  const bool upsample = opts.spectral && rgb_data;
  const SpectralView spectral_view(channel_view);
  const Brdf& view = upsample ? static_cast<const Brdf&>(spectral_view) : channel_view;
  if (upsample) {
    out_channels = spectral_view.channels();
    notes.push_back("RGB upsampled to spectra at " + std::to_string(kUpsampleNm.size()) +
                    " wavelengths from 400 to 670 nm (docs/rgl.md)");
  }
  const std::size_t channels = out_channels.size();
  const auto estimate = [&](const std::vector<uint8_t>& bytes) {
    const RglMaterial m = RglMaterial::parse(bytes, "built file");
    const RglBrdf file(m);
    if (upsample) return fidelity_error(RgbOfSpectra(file), channel_view, kEstimatePairs);
    return fidelity_error(file, view, kEstimatePairs);
  };

  // The NDF: from the retro-reflection (the paper's) or from the lobe nearer grazing, with the
  // paper's warps, a shared one (the VNDF at normal incidence) or a shared one built from the
  // data, whichever a coarse file reproduces best.
  std::vector<double> lobe_candidates = {0.0, 45.0, 70.0};
  if (opts.ndf_lobe_theta_d_deg) lobe_candidates = {*opts.ndf_lobe_theta_d_deg};
  const std::vector<float> data_density = data_warp_density(view, opts.vndf_resolution);
  Parameterisation p;
  double lobe_theta_d = lobe_candidates[0];
  double best_coarse = 0;
  bool first = true;
  enum class WarpKind { Paper, SharedVndf, SharedData };
  for (const WarpKind kind : {WarpKind::Paper, WarpKind::SharedVndf, WarpKind::SharedData})
    for (double candidate : lobe_candidates) {
      Parameterisation pc = make_parameterisation(view, opts.ndf_resolution, deg_to_rad(candidate),
                                                  kind != WarpKind::Paper);
      if (kind == WarpKind::SharedData) pc.shared_density = data_density;
      const double e = estimate(build_once(view, pc, opts, 64, 12, out_channels, nullptr, false));
      if (first || e < best_coarse) {
        best_coarse = e;
        p = std::move(pc);
        lobe_theta_d = candidate;
        first = false;
      }
    }

  // The ladder of (N, elevations) tried when not given, smallest first.
  struct Rung {
    int n, elevations;
  };
  std::vector<Rung> ladder;
  if (opts.resolution || opts.incident_elevations) {
    ladder.push_back({opts.resolution.value_or(96), opts.incident_elevations.value_or(16)});
  } else {
    for (const Rung r :
         {Rung{64, 12}, Rung{96, 16}, Rung{128, 20}, Rung{144, 22}, Rung{160, 18}, Rung{112, 36}})
      if (file_bytes(r.n, r.elevations, channels, opts.vndf_resolution, opts.ndf_resolution) <=
          opts.max_bytes)
        ladder.push_back(r);
    if (ladder.empty()) ladder.push_back({32, 8});
  }
  std::vector<uint8_t> best;
  double best_error = 0;
  Rung best_rung{};
  std::vector<float> best_theta;
  for (const Rung& r : ladder) {
    std::vector<float> theta;
    std::vector<uint8_t> bytes =
        build_once(view, p, opts, r.n, r.elevations, out_channels, &theta, false);
    const double e = ladder.size() > 1 || report ? estimate(bytes) : 0.0;
    if (best.empty() || e < best_error) {
      best = std::move(bytes);
      best_error = e;
      best_rung = r;
      best_theta = theta;
    }
    if (e <= 0.8 * opts.target_error) break;
  }
  // The values fitted to the measure (fit_values): asked for, or no rung's sampled values met
  // the target; the best rung rebuilt with them, kept when its estimate is lower (or when asked).
  const bool chosen = !opts.resolution && !opts.incident_elevations;
  bool fitted = false;
  if (opts.fit_values.value_or(chosen && best_error > 0.8 * opts.target_error)) {
    std::vector<uint8_t> bytes =
        build_once(view, p, opts, best_rung.n, best_rung.elevations, out_channels, nullptr, true);
    const double e = ladder.size() > 1 || report ? estimate(bytes) : 0.0;
    if (opts.fit_values.value_or(false) || e < best_error) {
      best = std::move(bytes);
      best_error = e;
      fitted = true;
    }
  }
  if (report) {
    report->resolution = best_rung.n;
    report->ndf_lobe_theta_d_deg = lobe_theta_d;
    report->shared_warp = p.shared_warp;
    report->data_warp = !p.shared_density.empty();
    report->fitted = fitted;
    report->theta_i_deg.clear();
    for (float t : best_theta) report->theta_i_deg.push_back(rad_to_deg(t));
    report->bytes = best.size();
    report->error = best_error;
    report->error_pairs = kEstimatePairs;
    report->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    report->notes.insert(report->notes.end(), notes.begin(), notes.end());
    if (best_error > opts.target_error)
      report->notes.push_back("estimated E " + std::to_string(best_error) + " above the target " +
                              std::to_string(opts.target_error) + " at N " +
                              std::to_string(best_rung.n) + " (the file's interpolation limits " +
                              "sharp lobes)");
  }
  return best;
}

namespace {

// Scattered isotropic samples as a material: inverse-distance weighting of the nearest samples
// in (sqrt(theta_h / (pi/2)), theta_d / (pi/2), phi_d / (pi/2)) with phi_d folded into [0, pi/2]
// (reciprocity and the mirror symmetry of isotropic materials), found through a grid of buckets.
class ScatteredBrdf final : public Brdf {
 public:
  explicit ScatteredBrdf(const SampleSet& s) : channels_(s.channels()) {
    const std::size_t n = s.size();
    points_.reserve(n);
    values_.reserve(n * channels_.size());
    for (std::size_t i = 0; i < n; ++i) {
      const DirectionPair d = s.direction(i);
      if (!(std::cos(d.theta_i) > 0) || !(std::cos(d.theta_o) > 0)) continue;
      points_.push_back(coords(d.wi(), d.wo()));
      for (std::size_t c = 0; c < channels_.size(); ++c) values_.push_back(s.value(c)[i]);
    }
    if (points_.empty()) throw Error("no samples above the horizon");
    buckets_.assign(static_cast<std::size_t>(kGrid) * kGrid * kGrid, {});
    for (std::size_t i = 0; i < points_.size(); ++i)
      buckets_[bucket(points_[i])].push_back(static_cast<uint32_t>(i));
  }
  const std::vector<Channel>& channels() const override { return channels_; }
  std::string name() const override { return "scattered"; }

  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    std::fill(fr.begin(), fr.end(), 0.0);
    if (!(wi.z() > 0) || !(wo.z() > 0)) return;
    const std::array<double, 3> q = coords(wi, wo);
    const int cx = cell(q[0]), cy = cell(q[1]), cz = cell(q[2]);
    // The nearest kNeighbours, growing the searched block of buckets until it holds them and the
    // farthest of them lies within the block.
    std::array<std::pair<double, uint32_t>, kNeighbours> best;
    std::size_t found = 0;
    for (int ring = 0; ring < kGrid; ++ring) {
      for (int x = cx - ring; x <= cx + ring; ++x)
        for (int y = cy - ring; y <= cy + ring; ++y)
          for (int z = cz - ring; z <= cz + ring; ++z) {
            if (std::max({std::abs(x - cx), std::abs(y - cy), std::abs(z - cz)}) != ring) continue;
            if (x < 0 || y < 0 || z < 0 || x >= kGrid || y >= kGrid || z >= kGrid) continue;
            for (uint32_t i : buckets_[(static_cast<std::size_t>(x) * kGrid + y) * kGrid + z]) {
              const auto& p = points_[i];
              const double d2 = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                (p[2] - q[2]) * (p[2] - q[2]);
              if (found < kNeighbours) {
                best[found++] = {d2, i};
                std::push_heap(best.begin(), best.begin() + found);
              } else if (d2 < best[0].first) {
                std::pop_heap(best.begin(), best.end());
                best.back() = {d2, i};
                std::push_heap(best.begin(), best.end());
              }
            }
          }
      const double reach = static_cast<double>(ring) / kGrid;
      if (found == kNeighbours && best[0].first <= reach * reach) break;
    }
    double total = 0;
    for (std::size_t k = 0; k < found; ++k) {
      const double w = 1.0 / (best[k].first + 1e-8);
      total += w;
      for (std::size_t c = 0; c < channels_.size() && c < fr.size(); ++c)
        fr[c] += w * values_[best[k].second * channels_.size() + c];
    }
    if (total > 0)
      for (double& v : fr) v /= total;
  }

 private:
  static constexpr int kGrid = 24;
  static constexpr std::size_t kNeighbours = 8;
  static std::array<double, 3> coords(const Vec3& wi, const Vec3& wo) {
    const HalfDiff hd = to_half_diff(wi, wo);
    double phi = std::fmod(std::abs(hd.phi_d), kPi);
    if (phi > kPi / 2) phi = kPi - phi;
    return {std::sqrt(std::max(0.0, hd.theta_h) / (kPi / 2)), hd.theta_d / (kPi / 2),
            phi / (kPi / 2)};
  }
  static int cell(double v) { return std::clamp(static_cast<int>(v * kGrid), 0, kGrid - 1); }
  static std::size_t bucket(const std::array<double, 3>& p) {
    return (static_cast<std::size_t>(cell(p[0])) * kGrid + cell(p[1])) * kGrid + cell(p[2]);
  }
  std::vector<Channel> channels_;
  std::vector<std::array<double, 3>> points_;
  std::vector<double> values_;
  std::vector<std::vector<uint32_t>> buckets_;
};

}  // namespace

BrdfPtr dataset_material(const Dataset& data, std::vector<std::string>* notes) {
  if (data.isotropic) return std::make_shared<TabulatedBrdf>(*data.isotropic);
  if (data.samples && data.samples->size() > 0) {
    if (notes)
      notes->push_back(std::to_string(data.samples->size()) +
                       " scattered samples interpolated (inverse-distance weighting of the 8 "
                       "nearest in the Rusinkiewicz angles, isotropic)");
    return std::make_shared<ScatteredBrdf>(*data.samples);
  }
  if (data.anisotropic)
    throw Error("anisotropic data: the RGL exporter writes isotropic materials");
  throw Error("no samples: an RGL file of them would hold nothing");
}

RglExportReport export_rgl(const Dataset& data, const std::filesystem::path& out,
                           const RglExportOptions& opts) {
  opts.validate();
  check_output_path(out);
  RglExportReport report;
  const BrdfPtr material = dataset_material(data, &report.notes);
  const std::vector<uint8_t> bytes = build_rgl(*material, opts, &report);
  write_output_file(out,
                    std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  report.file = out;
  return report;
}

}  // namespace gonio::store
