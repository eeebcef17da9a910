// The physics of the simulated PM100 meter (pm100_physics.hpp): channel settings, ranges, the
// dark zero and noisy readings of the optical bench's power.
#include "gonio/sim/pm100_physics.hpp"

#include <algorithm>
#include <cmath>

#include "gonio/core/random.hpp"
#include "gonio/drivers/pm100.hpp"

namespace gonio::sim {

namespace {

constexpr std::uint64_t kNoiseStream = stream_id("pm100sim.noise");

}  // namespace

drivers::UsbIdentity Pm100SimConfig::default_identity() {
  drivers::UsbIdentity id;
  id.vid = drivers::pm100::kVendorId;
  id.pid = drivers::pm100::kPidPm100Usb;
  id.bcd_device = 0x0100;
  id.serial = "P0000001";
  id.manufacturer = "Thorlabs";
  id.product = "PM100USB";
  id.interface_class = 0xFE;
  id.interface_subclass = 0x03;
  id.interface_protocol = 0x01;
  id.interface_number = 0;
  return id;
}

Pm100Physics::Pm100Physics(const Pm100SimConfig& config, std::shared_ptr<OpticalBench> bench,
                           std::shared_ptr<drivers::Clock> clock)
    : config_(config), bench_(std::move(bench)), clock_(std::move(clock)) {
  reset();
}

void Pm100Physics::reset() {
  ChannelState initial;
  initial.wavelength_nm = config_.wavelength_nm;
  initial.range_index = config_.ranges_w.size() - 1;
  channels_.assign(static_cast<std::size_t>(config_.channels), initial);
}

double Pm100Physics::wavelength(std::size_t channel) const {
  return channels_.at(channel).wavelength_nm;
}

bool Pm100Physics::set_wavelength(std::size_t channel, double nm) {
  if (nm < config_.min_wavelength_nm || nm > config_.max_wavelength_nm) return false;
  channels_.at(channel).wavelength_nm = nm;
  return true;
}

int Pm100Physics::averaging(std::size_t channel) const {
  return channels_.at(channel).averaging;
}

bool Pm100Physics::set_averaging(std::size_t channel, double count) {
  if (count < 1 || count > 1e6 || count != std::floor(count)) return false;
  channels_.at(channel).averaging = static_cast<int>(count);
  return true;
}

bool Pm100Physics::auto_range(std::size_t channel) const {
  return channels_.at(channel).auto_range;
}

void Pm100Physics::set_auto_range(std::size_t channel, bool on) {
  ChannelState& ch = channels_.at(channel);
  if (on) {
    ch.auto_range = true;
    return;
  }
  ch.range_index = auto_range_index(true_detector_power(ch, channel));
  ch.auto_range = false;
}

double Pm100Physics::range(std::size_t channel) const {
  const ChannelState& ch = channels_.at(channel);
  return current_range(ch, true_detector_power(ch, channel));
}

bool Pm100Physics::set_range(std::size_t channel, double watts) {
  const auto index = range_index_for(watts);
  if (!index) return false;
  ChannelState& ch = channels_.at(channel);
  ch.range_index = *index;
  ch.auto_range = false;
  return true;
}

void Pm100Physics::start_zero(std::size_t channel) {
  ChannelState& ch = channels_.at(channel);
  ch.zero_offset_w = true_detector_power(ch, channel);
  ch.zeroing_until = clock_->now() + config_.zero_duration;
}

bool Pm100Physics::zeroing(std::size_t channel) const {
  return clock_->now() < channels_.at(channel).zeroing_until;
}

double Pm100Physics::zero_offset(std::size_t channel) const {
  return channels_.at(channel).zero_offset_w;
}

double Pm100Physics::expected_reading(std::size_t channel) const {
  const ChannelState& ch = channels_.at(channel);
  return true_detector_power(ch, channel) - ch.zero_offset_w;
}

double Pm100Physics::seconds_now() const {
  return std::chrono::duration<double>(clock_->now()).count();
}

double Pm100Physics::true_detector_power(const ChannelState& ch, std::size_t channel) const {
  const std::size_t bench_channel = bench_->channel_for_wavelength(ch.wavelength_nm, channel);
  return bench_->detector_power(bench_channel) + config_.dark_offset_w +
         config_.dark_drift_w_per_s * seconds_now();
}

std::size_t Pm100Physics::auto_range_index(double watts) const {
  for (std::size_t i = 0; i < config_.ranges_w.size(); ++i)
    if (std::fabs(watts) <= config_.ranges_w[i]) return i;
  return config_.ranges_w.size() - 1;
}

double Pm100Physics::current_range(const ChannelState& ch, double watts) const {
  return config_.ranges_w[ch.auto_range ? auto_range_index(watts) : ch.range_index];
}

std::optional<std::size_t> Pm100Physics::range_index_for(double watts) const {
  if (!(watts > 0)) return std::nullopt;
  for (std::size_t i = 0; i < config_.ranges_w.size(); ++i)
    if (watts <= config_.ranges_w[i] * (1 + 1e-9)) return i;
  return std::nullopt;
}

double Pm100Physics::measure(std::size_t channel) {
  ChannelState& ch = channels_.at(channel);
  if (config_.sample_time.count() > 0) clock_->sleep_for(config_.sample_time * ch.averaging);
  const double truth = true_detector_power(ch, channel);
  const double range = current_range(ch, truth);
  if (config_.faults.saturate || truth > range * config_.over_range_factor) return kPm100OverRange;

  // Noise index: the geometry and how many readings this channel took at it.
  const std::uint64_t key = bench_->geometry_key();
  if (!ch.has_key || ch.last_key != key) {
    ch.last_key = key;
    ch.repeat = 0;
    ch.has_key = true;
  }
  const std::uint64_t index = splitmix64(key ^ splitmix64(ch.repeat++));
  const double variance =
      config_.shot_noise_w * std::max(truth, 0.0) + std::pow(config_.read_noise_rel * range, 2);
  double noise = 0;
  if (variance > 0) {
    const CounterRng rng(config_.seed, kNoiseStream);
    noise = rng.normal(index, channel) * std::sqrt(variance / ch.averaging);
  }
  return truth + noise - ch.zero_offset_w;
}

}  // namespace gonio::sim
