// The PM100-class radiometer over SCPI/USBTMC: identity, wavelength, averaging, range, dark zero
// and power readings, with numeric SCPI suffixes addressing the channels of multi-channel meters.
#include "gonio/drivers/pm100.hpp"

#include <algorithm>
#include <cmath>

namespace gonio::drivers::pm100 {

bool is_supported(const UsbIdentity& id) {
  if (id.vid != kVendorId) return false;
  return std::find(std::begin(kProductIds), std::end(kProductIds), id.pid) != std::end(kProductIds);
}

std::string model_name(std::uint16_t pid) {
  switch (pid) {
    case kPidPm100Usb:
      return "PM100USB";
    case kPidPm100D:
      return "PM100D";
    case kPidPm101U:
      return "PM101U";
    case kPidPm16_120:
      return "PM16-120";
    default:
      return "PM100-class";
  }
}

}  // namespace gonio::drivers::pm100

namespace gonio::drivers {

using namespace pm100;

namespace {

std::string meter_label(const UsbIdentity& id) {
  return usbtmc::device_label(id, model_name(id.pid) + " power meter");
}

}  // namespace

Pm100Radiometer::Pm100Radiometer(std::unique_ptr<UsbtmcDevice> device, Options options, UsbBus* bus,
                                 std::shared_ptr<Clock> clock)
    : device_(std::move(device)),
      options_(options),
      bus_(bus),
      clock_(clock ? std::move(clock) : system_clock()),
      scpi_(*device_) {
  if (options_.channels < 1 || options_.channels > 16)
    throw Error(device_->name() + ": channel count must be between 1 and 16");
  const auto& id = device_->transport().identity();
  serial_ = id.serial;
  pid_ = id.pid;
  configured_for_read_.assign(static_cast<std::size_t>(options_.channels), false);
  fixed_range_.assign(static_cast<std::size_t>(options_.channels), std::nullopt);
}

std::unique_ptr<Pm100Radiometer> Pm100Radiometer::open(UsbBus& bus, const std::string& serial,
                                                       Options options,
                                                       std::shared_ptr<Clock> clock) {
  std::vector<UsbIdentity> meters;
  for (auto& id : bus.list())
    if (is_supported(id)) meters.push_back(std::move(id));
  const UsbIdentity* match = nullptr;
  for (const auto& id : meters)
    if (serial.empty() || id.serial == serial) {
      if (match && serial.empty())
        throw DeviceError(DeviceError::Kind::NotFound,
                          "several PM100-class power meters are connected; choose one by serial");
      match = &id;
      if (!serial.empty()) break;
    }
  if (!match) {
    std::string found;
    for (const auto& id : meters) found += (found.empty() ? "" : ", ") + id.serial;
    throw DeviceError(DeviceError::Kind::NotFound,
                      (serial.empty() ? std::string("no PM100-class power meter")
                                      : "no PM100-class power meter with serial " + serial) +
                          " is connected (VID 1313)" +
                          (found.empty() ? std::string() : "; found: " + found));
  }
  const std::string label = meter_label(*match);
  auto transport = bus.open(match->vid, match->pid, match->serial);
  auto device = std::make_unique<UsbtmcDevice>(std::move(transport), options.usbtmc, label);
  try {
    device->clear();
  } catch (const DeviceError& e) {
    // Some firmware stalls INITIATE_CLEAR when idle; anything worse shows on the first query.
    if (e.kind() == DeviceError::Kind::Disconnected) throw;
  }
  return std::make_unique<Pm100Radiometer>(std::move(device), options, &bus, std::move(clock));
}

std::string Pm100Radiometer::suffix(int channel) const {
  if (channel < 0 || channel >= options_.channels)
    throw Error(name() + ": no channel " + std::to_string(channel + 1) + " (the meter has " +
                std::to_string(options_.channels) + ")");
  return options_.channels == 1 ? std::string() : std::to_string(channel + 1);
}

RadiometerInfo Pm100Radiometer::info() {
  const auto idn = scpi::parse_idn(scpi_.query("*IDN?"), name());
  RadiometerInfo info;
  info.manufacturer = idn.manufacturer;
  info.model = idn.model;
  info.serial = idn.serial;
  info.firmware = idn.firmware;
  info.channels = options_.channels;
  try {
    info.sensor = std::string(scpi::trim(scpi_.query("SYST:SENS:IDN?")));
  } catch (const DeviceError& e) {
    if (e.kind() != DeviceError::Kind::Timeout) throw;
    scpi_.drain_errors();  // a meter without the query queues an error instead of answering
  }
  return info;
}

void Pm100Radiometer::set_wavelength(int channel, double nm) {
  if (!std::isfinite(nm) || nm <= 0 || nm > 1e5)
    throw Error(name() + ": wavelength " + std::to_string(nm) + " nm is not plausible");
  scpi_.command("SENS" + suffix(channel) + ":CORR:WAV " + scpi::format_number(nm));
}

double Pm100Radiometer::wavelength(int channel) {
  return scpi_.query_number("SENS" + suffix(channel) + ":CORR:WAV?");
}

void Pm100Radiometer::set_averaging(int channel, int count) {
  if (count < 1 || count > 1000000)
    throw Error(name() + ": averaging count " + std::to_string(count) + " is out of range");
  scpi_.command("SENS" + suffix(channel) + ":AVER:COUN " + std::to_string(count));
}

void Pm100Radiometer::set_range(int channel, double watts) {
  if (!std::isfinite(watts) || watts <= 0)
    throw Error(name() + ": power range must be a positive number of watts");
  scpi_.command("SENS" + suffix(channel) + ":POW:RANG " + scpi::format_number(watts));
  fixed_range_[static_cast<std::size_t>(channel)] = watts;
}

void Pm100Radiometer::set_auto_range(int channel, bool on) {
  scpi_.command("SENS" + suffix(channel) + ":POW:RANG:AUTO " + (on ? "ON" : "OFF"));
  if (on) fixed_range_[static_cast<std::size_t>(channel)].reset();
}

double Pm100Radiometer::range(int channel) {
  return scpi_.query_number("SENS" + suffix(channel) + ":POW:RANG?");
}

void Pm100Radiometer::zero(int channel) {
  const std::string base = "SENS" + suffix(channel) + ":CORR:COLL:ZERO";
  const std::string status = base + ":STAT?";
  // The state before starting is the idle one, whichever value the firmware uses for it.
  const long long idle = scpi_.query_integer(status);
  scpi_.command(base + ":INIT");
  const auto start = clock_->now();
  while (scpi_.query_integer(status) != idle) {
    if (clock_->now() - start > options_.zero_timeout)
      throw DeviceError(DeviceError::Kind::Timeout,
                        name() + ": dark zero of channel " + std::to_string(channel + 1) +
                            " did not finish within " +
                            std::to_string(options_.zero_timeout.count()) + " ms");
    clock_->sleep_for(options_.zero_poll_interval);
  }
  scpi_.check_errors(base + ":INIT");
}

double Pm100Radiometer::query_power(int channel) {
  const std::string s = suffix(channel);
  if (options_.read_command == ReadCommand::Read) {
    if (!configured_for_read_[static_cast<std::size_t>(channel)]) {
      scpi_.command("CONF" + s + ":POW");
      configured_for_read_[static_cast<std::size_t>(channel)] = true;
    }
    command_ = "READ" + s + "?";
  } else {
    command_ = "MEAS" + s + ":POW?";
  }
  return scpi_.query_number(command_);
}

double Pm100Radiometer::read_power(int channel) {
  double watts = 0;
  for (int attempt = 0;; ++attempt) {
    try {
      watts = query_power(channel);
      break;
    } catch (const DeviceError& e) {
      if (e.kind() != DeviceError::Kind::Timeout || attempt >= options_.read_retries) throw;
    }
  }
  if (std::fabs(watts) >= kOverRange)
    throw DeviceError(
        DeviceError::Kind::OverRange,
        name() + ": channel " + std::to_string(channel + 1) + " saturated (reading over range)");
  if (options_.check_errors_after_read) scpi_.check_errors(command_);
  return watts;
}

void Pm100Radiometer::reopen() {
  if (!bus_) throw Error(name() + ": cannot reopen a meter that was not opened through a bus");
  device_->close_transport();
  auto transport = bus_->open(pm100::kVendorId, pid_, serial_);
  device_->replace_transport(std::move(transport));
  try {
    device_->clear();
  } catch (const DeviceError& e) {
    if (e.kind() == DeviceError::Kind::Disconnected) throw;
  }
  std::fill(configured_for_read_.begin(), configured_for_read_.end(), false);
}

}  // namespace gonio::drivers
