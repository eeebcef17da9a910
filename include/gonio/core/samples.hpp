// Measured or synthetic 4D BRDF samples, stored column-wise (millions of samples fit comfortably).
// Angles are radians; values are f_r in 1/sr, one column per channel, with optional 1-sigma
// columns.
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio {

// A named spectral band, e.g. {"R", 630}.
struct Channel {
  std::string name;
  std::optional<double> wavelength_nm;
  bool operator==(const Channel&) const = default;
};

// The usual RGB set: R 630 nm, G 532 nm, B 465 nm.
std::vector<Channel> rgb_channels();

// Columns of equal length in one allocation: column c starts at data() + c * stride(), so a set's
// values (or sigmas) are one strided block that other code (NumPy) can view without a copy.
class ColumnBlock {
 public:
  ColumnBlock() = default;
  explicit ColumnBlock(std::size_t columns) : columns_(columns) {}
  std::size_t columns() const { return columns_; }
  std::size_t rows() const { return rows_; }
  std::size_t stride() const { return stride_; }  // elements from one column to the next
  const double* data() const { return data_.data(); }
  std::span<const double> column(std::size_t c) const {
    return {data_.data() + c * stride_, rows_};
  }
  std::span<double> column(std::size_t c) { return {data_.data() + c * stride_, rows_}; }
  void reserve(std::size_t rows);
  void resize(std::size_t rows);                // new rows are zero
  void push_back(std::span<const double> row);  // one value per column

 private:
  void restride(std::size_t stride);
  std::size_t columns_ = 0, rows_ = 0, stride_ = 0;
  std::vector<double> data_;
};

class SampleSet {
 public:
  SampleSet() = default;
  SampleSet(std::vector<Channel> channels, bool has_sigma);

  std::size_t size() const { return theta_i_.size(); }
  bool empty() const { return theta_i_.empty(); }
  std::size_t channel_count() const { return channels_.size(); }
  const std::vector<Channel>& channels() const { return channels_; }
  bool has_sigma() const { return has_sigma_; }

  void reserve(std::size_t n);
  void resize(std::size_t n);
  // Appends one sample; values (and sigma, when the set has sigma) hold one entry per channel.
  void push_back(const DirectionPair& d, std::span<const double> values,
                 std::span<const double> sigma = {});

  DirectionPair direction(std::size_t i) const {
    return {theta_i_[i], phi_i_[i], theta_o_[i], phi_o_[i]};
  }
  void set_direction(std::size_t i, const DirectionPair& d);

  std::span<const double> theta_i() const { return theta_i_; }
  std::span<const double> phi_i() const { return phi_i_; }
  std::span<const double> theta_o() const { return theta_o_; }
  std::span<const double> phi_o() const { return phi_o_; }
  std::span<const double> value(std::size_t channel) const { return values_.column(channel); }
  std::span<double> value(std::size_t channel) { return values_.column(channel); }
  // All channels' values (or sigmas: no columns when the set has no sigma) as one block.
  const ColumnBlock& value_block() const { return values_; }
  const ColumnBlock& sigma_block() const { return sigmas_; }
  // Empty when the set has no sigma.
  std::span<const double> sigma(std::size_t channel) const;
  std::span<double> sigma(std::size_t channel);

  // Whether negative f_r values are legitimate here (noise around zero in measured data).
  bool allow_negative() const { return allow_negative_; }
  void set_allow_negative(bool allow) { allow_negative_ = allow; }

 private:
  std::vector<Channel> channels_;
  bool has_sigma_ = false;
  bool allow_negative_ = false;
  std::vector<double> theta_i_, phi_i_, theta_o_, phi_o_;
  ColumnBlock values_;
  ColumnBlock sigmas_;
};

}  // namespace gonio
