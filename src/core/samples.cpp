// Column-wise sample storage.
#include "gonio/core/samples.hpp"

#include <algorithm>

#include "gonio/core/error.hpp"

namespace gonio {

void ColumnBlock::restride(std::size_t stride) {
  std::vector<double> data(columns_ * stride, 0.0);
  for (std::size_t c = 0; c < columns_; ++c)
    std::copy_n(data_.data() + c * stride_, rows_, data.data() + c * stride);
  data_ = std::move(data);
  stride_ = stride;
}

void ColumnBlock::reserve(std::size_t rows) {
  if (rows > stride_) restride(rows);
}

void ColumnBlock::resize(std::size_t rows) {
  if (rows > stride_) restride(rows);
  for (std::size_t c = 0; c < columns_; ++c)
    if (rows > rows_) std::fill_n(data_.data() + c * stride_ + rows_, rows - rows_, 0.0);
  rows_ = rows;
}

void ColumnBlock::push_back(std::span<const double> row) {
  if (rows_ == stride_) restride(std::max<std::size_t>(16, 2 * stride_));
  for (std::size_t c = 0; c < columns_; ++c) data_[c * stride_ + rows_] = row[c];
  ++rows_;
}

std::vector<Channel> rgb_channels() {
  return {{"R", 630.0}, {"G", 532.0}, {"B", 465.0}};
}

SampleSet::SampleSet(std::vector<Channel> channels, bool has_sigma)
    : channels_(std::move(channels)),
      has_sigma_(has_sigma),
      values_(channels_.size()),
      sigmas_(has_sigma ? channels_.size() : 0) {}

void SampleSet::reserve(std::size_t n) {
  for (auto* c : {&theta_i_, &phi_i_, &theta_o_, &phi_o_}) c->reserve(n);
  values_.reserve(n);
  sigmas_.reserve(n);
}

void SampleSet::resize(std::size_t n) {
  for (auto* c : {&theta_i_, &phi_i_, &theta_o_, &phi_o_}) c->resize(n);
  values_.resize(n);
  sigmas_.resize(n);
}

void SampleSet::push_back(const DirectionPair& d, std::span<const double> values,
                          std::span<const double> sigma) {
  if (values.size() != channels_.size())
    throw Error("sample has " + std::to_string(values.size()) + " values for " +
                std::to_string(channels_.size()) + " channels");
  if (has_sigma_ && sigma.size() != channels_.size())
    throw Error("sample has " + std::to_string(sigma.size()) + " sigmas for " +
                std::to_string(channels_.size()) + " channels");
  theta_i_.push_back(d.theta_i);
  phi_i_.push_back(d.phi_i);
  theta_o_.push_back(d.theta_o);
  phi_o_.push_back(d.phi_o);
  values_.push_back(values);
  if (has_sigma_) sigmas_.push_back(sigma);
}

void SampleSet::set_direction(std::size_t i, const DirectionPair& d) {
  theta_i_[i] = d.theta_i;
  phi_i_[i] = d.phi_i;
  theta_o_[i] = d.theta_o;
  phi_o_[i] = d.phi_o;
}

std::span<const double> SampleSet::sigma(std::size_t channel) const {
  if (!has_sigma_) return {};
  return sigmas_.column(channel);
}

std::span<double> SampleSet::sigma(std::size_t channel) {
  if (!has_sigma_) return {};
  return sigmas_.column(channel);
}

}  // namespace gonio
