// The physics of a simulated PM100-class meter: the meter's configuration, and per channel the
// settings that shape a reading (wavelength, averaging, range, dark zero) and the reading itself:
// the power the optical bench delivers for the channel's wavelength plus the detector's dark
// offset and drift, shot and read noise and range-dependent saturation. Noise is a pure function
// of (seed, geometry, channel, index of the reading in the current run at that geometry; a run
// restarts when the geometry changes), never of how channels or readings interleave, or of
// timing. Not thread-safe: the device (pm100_device.hpp) calls it under its lock.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/sim/faults.hpp"
#include "gonio/sim/optical_bench.hpp"

namespace gonio::sim {

struct Pm100SimConfig {
  drivers::UsbIdentity identity = default_identity();
  drivers::UsbEndpoints endpoints{0x02, 0x81, 0x83, 64};
  std::string firmware = "1.7.0";
  std::string sensor_idn = "S120C,00000001,01-Jan-2026,1,18,289";
  int channels = 1;  // 1 or 3 (any 1..8 works)
  // At most this many data bytes per reply transfer, besides the host's TransferSize (0: no
  // limit of its own); long answers then take several transfers.
  std::size_t max_reply_data = 0;
  // Power ranges in watts, ascending; auto range picks the smallest holding the signal.
  std::vector<double> ranges_w = {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1};
  // A reading above range * this factor is over range (reported as 9.9E37).
  double over_range_factor = 1.1;
  double wavelength_nm = 635;  // initial wavelength of every channel
  double min_wavelength_nm = 400, max_wavelength_nm = 1100;
  // Clock time one averaged sample takes; a reading takes averaging * this.
  std::chrono::nanoseconds sample_time{0};
  std::chrono::nanoseconds zero_duration{std::chrono::milliseconds(50)};
  // What SENS:CORR:COLL:ZERO:STAT? reads when no zero adjustment runs (the other value while it
  // runs); real firmware differs on this.
  int zero_idle_value = 0;
  // Detector: dark offset and its linear drift with clock time, shot noise (variance
  // shot_noise_w * P) and read noise (sigma read_noise_rel * range), both divided by sqrt of the
  // averaging count.
  double dark_offset_w = 0;
  double dark_drift_w_per_s = 0;
  double shot_noise_w = 0;
  double read_noise_rel = 0;
  double responsivity_a_per_w = 0.5;  // for MEAS:CURR?
  std::uint64_t seed = 1;
  std::size_t error_queue_size = 10;
  std::size_t max_input = 64 * 1024;  // bytes of one command message
  Pm100SimFaults faults;

  static drivers::UsbIdentity default_identity();
};

// Reading over range, as the meter reports it.
inline constexpr double kPm100OverRange = 9.9e37;

// Channels are 0-based here.
class Pm100Physics {
 public:
  // Keeps a reference to `config` (owned by the device, whose faults may change).
  Pm100Physics(const Pm100SimConfig& config, std::shared_ptr<OpticalBench> bench,
               std::shared_ptr<drivers::Clock> clock);

  // Every channel back to its power-up settings.
  void reset();
  std::size_t channel_count() const { return channels_.size(); }

  double wavelength(std::size_t channel) const;
  // False (nothing changes) outside the meter's wavelength range.
  bool set_wavelength(std::size_t channel, double nm);
  int averaging(std::size_t channel) const;
  // False (nothing changes) unless a whole number from 1 to 1e6.
  bool set_averaging(std::size_t channel, double count);
  bool auto_range(std::size_t channel) const;
  // Turning auto range off keeps the range it had picked for the signal now.
  void set_auto_range(std::size_t channel, bool on);
  // The range in use for the signal now, in watts.
  double range(std::size_t channel) const;
  // The smallest range holding `watts`, auto range off; false (nothing changes) when none does.
  bool set_range(std::size_t channel, double watts);
  // The dark zero: stores what the detector sees now (shutter closed: dark + ambient); it runs
  // for zero_duration of clock time.
  void start_zero(std::size_t channel);
  bool zeroing(std::size_t channel) const;
  double zero_offset(std::size_t channel) const;

  // One reading in watts (kPm100OverRange when over range); takes averaging x sample_time of
  // clock time.
  double measure(std::size_t channel);
  // The reading without noise, now (for tests).
  double expected_reading(std::size_t channel) const;

  OpticalBench& bench() { return *bench_; }

 private:
  struct ChannelState {
    double wavelength_nm = 635;
    int averaging = 1;
    bool auto_range = true;
    std::size_t range_index = 0;
    double zero_offset_w = 0;
    std::chrono::nanoseconds zeroing_until{0};
    std::uint64_t last_key = 0;
    std::uint64_t repeat = 0;
    bool has_key = false;
  };

  double true_detector_power(const ChannelState& ch, std::size_t channel) const;
  std::size_t auto_range_index(double watts) const;
  double current_range(const ChannelState& ch, double watts) const;
  std::optional<std::size_t> range_index_for(double watts) const;
  double seconds_now() const;

  const Pm100SimConfig& config_;
  std::shared_ptr<OpticalBench> bench_;
  std::shared_ptr<drivers::Clock> clock_;
  std::vector<ChannelState> channels_;
};

}  // namespace gonio::sim
