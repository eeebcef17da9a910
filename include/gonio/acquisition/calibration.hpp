// Radiometric calibration: dark levels per meter range, the incident-beam reference (absolute
// method) or a diffuse reference of known reflectance (relative method), the detector solid angle,
// and the conversion of a raw power reading into f_r in 1/sr with a 1-sigma uncertainty propagated
// from the reading noise (shot, read, dark drift). Saved in the session folder as JSON.
#pragma once

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "gonio/core/error.hpp"
#include "gonio/drivers/devices.hpp"

namespace gonio::acquisition {

// Exact solid angle of a circular aperture of radius r seen from distance d on its axis:
// 2 pi (1 - d / sqrt(d^2 + r^2)). Units cancel (both lengths in the same unit).
double aperture_solid_angle(double radius, double distance);

enum class CalibrationMethod { Absolute, Relative };
std::string to_string(CalibrationMethod m);
CalibrationMethod parse_calibration_method(const std::string& s);

// The dark level of one meter range, from repeated readings with the source blocked.
struct DarkLevel {
  double range_w = 0;       // the range as the meter reports it
  double mean_w = 0;        // V_d
  double read_sigma_w = 0;  // standard deviation of one reading (read noise)
  int readings = 0;
};

// Per meter channel: the darks and the reference reading.
struct ChannelCalibration {
  std::vector<DarkLevel> darks;  // one per range, ascending
  // Reference: the incident beam (absolute) or the diffuse reference (relative), dark-subtracted
  // mean and the variance of that mean.
  double reference_range_w = 0;
  double reference_w = 0;  // V_ref - V_d (or V_i - V_d)
  double reference_variance_w2 = 0;
  // Shot-noise coefficient: the variance of one reading grows by shot_w * signal (W^2 per W);
  // given, or estimated from the spread of the reference readings beyond the read noise.
  double shot_w = 0;

  // The dark of the range closest to `range_w`; throws Error when there is none.
  const DarkLevel& dark(double range_w) const;
};

struct Calibration {
  CalibrationMethod method = CalibrationMethod::Absolute;
  double solid_angle_sr = 0;            // Omega_d
  double reference_reflectance = 0.99;  // rho (relative method)
  double reference_cos_theta_o = 1;     // cos theta_o of the reference reading (relative method)
  // 1-sigma drift of the dark level between calibration and a reading, relative to the range.
  double dark_drift_rel = 0;
  std::vector<ChannelCalibration> channels;
};

// One calibrated value.
struct CalibratedValue {
  double fr = 0;  // 1/sr
  // 1-sigma of the reading noise (shot, read, dark drift), independent between samples; 1/sr.
  double sigma = 0;
  // 1-sigma of the calibration's own errors (the dark mean of the range and the reference
  // mean), common to every sample read on the same range with the same calibration, so not a
  // scatter between samples and not part of sigma; 1/sr.
  double systematic = 0;
};

// f_r from a raw reading V_s (watts) taken on `range_w`, with the detector at cos theta_o:
//   absolute: f_r = (V_s - V_d) / ((V_i - V_d) Omega_d cos theta_o)
//   relative: f_r = (rho / pi) (V_s - V_d) / (V_ref - V_d) cos theta_o,ref / cos theta_o
// sigma propagates the variance of the reading (shot * signal + read^2 + drift^2) to first
// order; `systematic` that of the dark mean and of the reference mean.
CalibratedValue calibrate(const Calibration& cal, std::size_t channel, double reading_w,
                          double range_w, double cos_theta_o);

nlohmann::json to_json(const Calibration& cal);
Calibration calibration_from_json(const nlohmann::json& j, const std::string& source);
Calibration read_calibration(const std::filesystem::path& path);

// What the calibration procedure needs from the bench besides the meter: closing the source
// shutter and putting the reference (the direct beam or the diffuse reference) in front of the
// detector. A simulated bench does it itself; on hardware the operator is asked.
class CalibrationFixture {
 public:
  enum class Target { Sample, Reference };
  virtual ~CalibrationFixture() = default;
  virtual void set_shutter(bool open) = 0;
  // Reference is the incident beam (absolute method: sample removed, detector in the beam) or the
  // diffuse reference (relative method).
  virtual void set_target(Target t) = 0;
  // Which reference set_target(Target::Reference) is to present: the incident beam (absolute
  // method) or a diffuse reference of this reflectance (relative method). The procedure calls it
  // before the reference readings; a fixture that presents nothing itself may ignore it.
  virtual void select_reference(CalibrationMethod /*method*/, double /*reflectance*/) {}
};

// Thrown by measure_calibration when a stop was requested during the procedure (nothing of the
// calibration is kept; it is measured again from the start).
class CalibrationInterrupted : public Error {
 public:
  using Error::Error;
};

struct CalibrationOptions {
  CalibrationMethod method = CalibrationMethod::Absolute;
  std::vector<double> ranges_w = {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2};
  // 64 readings estimate a read noise to about 9% and a mean to 1/8 of the read noise, for a
  // few seconds of rig time per range.
  int dark_readings = 64;
  int reference_readings = 64;
  double reference_reflectance = 0.99;
  double reference_cos_theta_o = 1;
  double dark_drift_rel = 0;
  double solid_angle_sr = 0;
  // The detector's shot-noise coefficient when known (data sheet, or the simulated detector);
  // otherwise it is estimated from the reference spread, and taken as 0 when that spread is not
  // resolved above the read noise.
  std::optional<double> shot_w;
  // Called before each reading with a running count, so a simulated meter can key its noise.
  std::function<void(std::uint64_t)> before_reading;
  // Asked before every reading and fixture step: true stops the procedure (Ctrl-C) with
  // CalibrationInterrupted.
  std::function<bool()> stop_requested;

  // Throws InvalidOption naming the first field out of its domain ("dark_readings must be at
  // least 2, got 1"). measure_calibration calls it.
  void validate() const;
};

// Runs the procedure: darks on every range with the shutter closed, then the reference readings
// on the smallest range that holds the reference without saturating, then restores the sample
// and opens the shutter. Meter channels are numbered from 0, as in the Radiometer interface; the
// session passes a meter that retries and reopens on faults. The options are validated first
// (InvalidOption); the relative method needs a reference reflectance in (0, 1]. A stop request ends
// the procedure at the next reading with CalibrationInterrupted, leaving the fixture as it was (a
// new calibration sets it up from the start).
Calibration measure_calibration(drivers::Radiometer& meter, int channel_count,
                                CalibrationFixture& fixture, const CalibrationOptions& opts);

}  // namespace gonio::acquisition
