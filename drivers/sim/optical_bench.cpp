// The virtual optical bench: detector power P_i f_r cos(theta_o) Omega_d from the ground-truth
// BRDF at the geometry the rig reports, plus stray and ambient light.
#include "gonio/sim/optical_bench.hpp"

#include <array>
#include <cmath>

#include "gonio/core/error.hpp"
#include "gonio/core/random.hpp"

namespace gonio::sim {

OpticalBench::OpticalBench(OpticalBenchConfig config, BrdfPtr sample, GeometryFn geometry)
    : config_(std::move(config)) {
  if (config_.source_power_w.empty()) throw Error("optical bench: no source power given");
  for (const double p : config_.source_power_w)
    if (!std::isfinite(p) || p < 0) throw Error("optical bench: source power must be >= 0");
  if (!std::isfinite(config_.detector_solid_angle_sr) || config_.detector_solid_angle_sr <= 0 ||
      config_.detector_solid_angle_sr > 2 * kPi)
    throw Error("optical bench: detector solid angle must be in (0, 2 pi] sr");
  if (!std::isfinite(config_.stray_fraction) || config_.stray_fraction < 0 ||
      !std::isfinite(config_.ambient_w) || config_.ambient_w < 0)
    throw Error("optical bench: stray fraction and ambient light must be >= 0");
  set_sample(std::move(sample));
  set_geometry(std::move(geometry));
}

void OpticalBench::set_sample(BrdfPtr sample) {
  if (!sample || sample->channels().empty()) throw Error("optical bench: no sample BRDF");
  sample_ = std::move(sample);
}

void OpticalBench::set_geometry(GeometryFn geometry) {
  if (!geometry) throw Error("optical bench: no geometry source");
  geometry_ = std::move(geometry);
}

double OpticalBench::source_power(std::size_t channel) const {
  const auto& p = config_.source_power_w;
  return p.size() == 1 ? p[0] : p.at(channel);
}

double OpticalBench::signal_power(std::size_t channel) const {
  if (channel >= channel_count())
    throw Error("optical bench: no BRDF channel " + std::to_string(channel));
  const DirectionPair d = geometry_();
  const double cos_o = std::cos(d.theta_o);
  if (cos_o <= 0 || std::cos(d.theta_i) <= 0) return 0.0;
  // A local buffer keeps the bench usable from several meters at once.
  std::array<double, 16> small{};
  std::vector<double> large;
  std::span<double> values(small.data(), channel_count());
  if (channel_count() > small.size()) {
    large.assign(channel_count(), 0.0);
    values = large;
  }
  sample_->eval(d.wi(), d.wo(), values);
  const double fr = std::isfinite(values[channel]) ? std::max(0.0, values[channel]) : 0.0;
  return source_power(channel) * fr * cos_o * config_.detector_solid_angle_sr;
}

double OpticalBench::detector_power(std::size_t channel) const {
  double p = config_.ambient_w;
  if (shutter_open_) p += signal_power(channel) + config_.stray_fraction * source_power(channel);
  return p;
}

std::size_t OpticalBench::channel_for_wavelength(double nm, std::size_t fallback) const {
  const auto& chans = sample_->channels();
  std::size_t best = chans.size();
  double best_distance = 0;
  for (std::size_t c = 0; c < chans.size(); ++c) {
    if (!chans[c].wavelength_nm) continue;
    const double distance = std::fabs(*chans[c].wavelength_nm - nm);
    if (best == chans.size() || distance < best_distance) {
      best = c;
      best_distance = distance;
    }
  }
  if (best != chans.size()) return best;
  return std::min(fallback, chans.size() - 1);
}

std::uint64_t OpticalBench::geometry_key() const {
  const DirectionPair d = geometry_();
  // Quantised to 1e-9 rad so that the same commanded geometry always gives the same key.
  std::uint64_t key = 0x6A09E667F3BCC909ull;
  for (const double a : {d.theta_i, d.phi_i, d.theta_o, d.phi_o}) {
    const double q = std::isfinite(a) ? std::round(a * 1e9) : 0.0;
    key = splitmix64(key ^ static_cast<std::uint64_t>(static_cast<std::int64_t>(q)));
  }
  return key;
}

}  // namespace gonio::sim
