// Thorlabs PM100-class optical power meters (USBTMC + SCPI) as a gonio::Radiometer, opened by
// serial through any UsbBus (libusb, the in-process simulation, or libusb under umockdev).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/scpi.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/drivers/usbtmc_device.hpp"

namespace gonio::drivers::pm100 {

inline constexpr std::uint16_t kVendorId = 0x1313;
inline constexpr std::uint16_t kPidPm100Usb = 0x8072;
inline constexpr std::uint16_t kPidPm100D = 0x8078;
inline constexpr std::uint16_t kPidPm101U = 0x8076;
inline constexpr std::uint16_t kPidPm16_120 = 0x807B;
inline constexpr std::uint16_t kProductIds[] = {kPidPm100Usb, kPidPm100D, kPidPm101U, kPidPm16_120};

bool is_supported(const UsbIdentity& id);
// The model name of a supported PID ("PM100USB", ...), or "PM100-class".
std::string model_name(std::uint16_t pid);

// SCPI answers at or above this magnitude are the instrument's over-range (+/- 9.9E37) marker.
inline constexpr double kOverRange = 9.0e37;

enum class ReadCommand { Measure, Read };  // MEAS:POW? or CONF:POW once, then READ?

struct Options {
  // Channels of the meter. A single-channel meter is addressed without numeric suffixes; a
  // multi-channel one with MEAS1, SENS2, ... (channel arguments are 0-based: channel c uses
  // suffix c + 1).
  int channels = 1;
  ReadCommand read_command = ReadCommand::Measure;
  // Check SYST:ERR? after every power reading (costs a round trip per reading).
  bool check_errors_after_read = false;
  // A timed-out reading is retried this many times (the USBTMC layer has already aborted the
  // pending transfer).
  int read_retries = 1;
  std::chrono::milliseconds zero_timeout{10000};
  std::chrono::milliseconds zero_poll_interval{20};
  UsbtmcOptions usbtmc;
};

}  // namespace gonio::drivers::pm100

namespace gonio::drivers {

class Pm100Radiometer final : public Radiometer {
 public:
  // Takes an open link; `bus` (optional, must outlive this object) allows reopen(). Waits use
  // `clock` (the system clock when null; the simulation's virtual clock in simulations).
  Pm100Radiometer(std::unique_ptr<UsbtmcDevice> device, pm100::Options options,
                  UsbBus* bus = nullptr, std::shared_ptr<Clock> clock = {});
  // Finds the meter with this serial (any supported PID; empty serial: the only one present) and
  // opens it. Throws DeviceError(NotFound) naming the serial and what was found instead.
  static std::unique_ptr<Pm100Radiometer> open(UsbBus& bus, const std::string& serial,
                                               pm100::Options options = {},
                                               std::shared_ptr<Clock> clock = {});

  RadiometerInfo info() override;
  int channel_count() const override { return options_.channels; }
  void set_wavelength(int channel, double nm) override;
  double wavelength(int channel);
  void set_averaging(int channel, int count) override;
  void set_range(int channel, double watts) override;
  void set_auto_range(int channel, bool on) override;
  double range(int channel) override;
  // SENS:CORR:COLL:ZERO:INIT, then polls SENS:CORR:COLL:ZERO:STAT? until the state returns to
  // the one read before starting (meters disagree on whether "done" reads 0 or 1).
  void zero(int channel) override;
  double read_power(int channel) override;
  void reopen() override;
  std::string serial() const override { return serial_; }

  ScpiClient& scpi() { return scpi_; }
  UsbtmcDevice& device() { return *device_; }
  const std::string& name() const { return device_->name(); }

 private:
  // "" for single-channel meters, else "1", "2", ...; validates the channel.
  std::string suffix(int channel) const;
  double query_power(int channel);

  std::unique_ptr<UsbtmcDevice> device_;
  pm100::Options options_;
  UsbBus* bus_;
  std::shared_ptr<Clock> clock_;
  ScpiClient scpi_;
  std::string serial_;
  std::uint16_t pid_ = 0;
  std::vector<bool> configured_for_read_;
  std::vector<std::optional<double>> fixed_range_;
  std::string command_;
};

}  // namespace gonio::drivers
