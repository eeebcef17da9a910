// The virtual optical bench behind the simulated power meter: a fixed source of known power, the
// sample's ground-truth BRDF, the measurement geometry supplied by whoever assembles the rig
// (computed from the simulated stage positions), a detector aperture of known solid angle, and
// source-correlated stray light plus ambient light.
//
// Radiometry (absolute method, detector seeing the whole illuminated spot): a beam of power P_i
// lights a spot of area A_spot (larger than the beam section by 1 / cos(theta_i)), so the
// irradiance on the sample is E = P_i / A_spot, the reflected radiance L = f_r E, and the detector
// of solid angle Omega_d viewing the spot at theta_o collects L * A_spot * cos(theta_o) * Omega_d:
//     P_d = P_i * f_r(wi, wo) * cos(theta_o) * Omega_d,
// independent of the spot size; the cos(theta_i) foreshortening is inside f_r's definition.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/geometry.hpp"

namespace gonio::sim {

struct OpticalBenchConfig {
  // Source power per BRDF channel in watts; one entry applies to every channel.
  std::vector<double> source_power_w = {1e-3};
  double detector_solid_angle_sr = 1e-3;
  // Source light reaching the detector regardless of the sample, as a fraction of the source
  // power (scatter off the rig); not removed by a dark zero taken with the shutter open.
  double stray_fraction = 0;
  // Room light reaching the detector, in watts; present with the shutter closed too.
  double ambient_w = 0;
};

class OpticalBench {
 public:
  using GeometryFn = std::function<DirectionPair()>;
  // Whether the geometry is changing now (the stages move); none: it never does.
  using MotionFn = std::function<bool()>;

  OpticalBench(OpticalBenchConfig config, BrdfPtr sample, GeometryFn geometry);

  // Optical power arriving at the detector for BRDF channel `channel`, in watts (noiseless).
  double detector_power(std::size_t channel) const;
  // The sample term alone: P_i f_r cos(theta_o) Omega_d.
  double signal_power(std::size_t channel) const;
  // The source power of a channel.
  double source_power(std::size_t channel) const;

  // The BRDF channel whose wavelength is closest to `nm` (channels without a wavelength match
  // by index: `fallback`).
  std::size_t channel_for_wavelength(double nm, std::size_t fallback) const;
  std::size_t channel_count() const { return sample_->channels().size(); }

  // A key identifying the current geometry (quantised), so noise is a function of the sample.
  std::uint64_t geometry_key() const;
  DirectionPair geometry() const { return geometry_(); }

  // The source shutter; closed, only ambient light reaches the detector.
  void set_shutter_open(bool open) { shutter_open_ = open; }
  bool shutter_open() const { return shutter_open_; }

  void set_sample(BrdfPtr sample);
  void set_geometry(GeometryFn geometry);
  void set_motion(MotionFn moving) { moving_ = std::move(moving); }
  bool moving() const { return moving_ && moving_(); }
  const OpticalBenchConfig& config() const { return config_; }
  const Brdf& sample() const { return *sample_; }

 private:
  OpticalBenchConfig config_;
  BrdfPtr sample_;
  GeometryFn geometry_;
  MotionFn moving_;
  bool shutter_open_ = true;
};

}  // namespace gonio::sim
