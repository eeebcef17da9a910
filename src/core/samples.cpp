// Column-wise sample storage.
#include "gonio/core/samples.hpp"

#include "gonio/core/error.hpp"

namespace gonio {

std::vector<Channel> rgb_channels() { return {{"R", 630.0}, {"G", 532.0}, {"B", 465.0}}; }

SampleSet::SampleSet(std::vector<Channel> channels, bool has_sigma)
    : channels_(std::move(channels)),
      has_sigma_(has_sigma),
      values_(channels_.size()),
      sigmas_(has_sigma ? channels_.size() : 0) {}

void SampleSet::reserve(std::size_t n) {
  for (auto* c : {&theta_i_, &phi_i_, &theta_o_, &phi_o_}) c->reserve(n);
  for (auto& v : values_) v.reserve(n);
  for (auto& s : sigmas_) s.reserve(n);
}

void SampleSet::resize(std::size_t n) {
  for (auto* c : {&theta_i_, &phi_i_, &theta_o_, &phi_o_}) c->resize(n);
  for (auto& v : values_) v.resize(n);
  for (auto& s : sigmas_) s.resize(n);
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
  for (std::size_t c = 0; c < channels_.size(); ++c) values_[c].push_back(values[c]);
  if (has_sigma_)
    for (std::size_t c = 0; c < channels_.size(); ++c) sigmas_[c].push_back(sigma[c]);
}

void SampleSet::set_direction(std::size_t i, const DirectionPair& d) {
  theta_i_[i] = d.theta_i;
  phi_i_[i] = d.phi_i;
  theta_o_[i] = d.theta_o;
  phi_o_[i] = d.phi_o;
}

std::span<const double> SampleSet::sigma(std::size_t channel) const {
  if (!has_sigma_) return {};
  return sigmas_[channel];
}

std::span<double> SampleSet::sigma(std::size_t channel) {
  if (!has_sigma_) return {};
  return sigmas_[channel];
}

}  // namespace gonio
