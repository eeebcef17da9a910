// What `gonio sensor --serial S info|read|zero` does, over any UsbBus so that the same logic runs
// against real hardware (LibusbBus), the in-process simulation and libusb under umockdev.
#pragma once

#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/drivers/usb.hpp"

namespace gonio::cli {

enum class SensorAction { Info, Read, Zero };

struct SensorCommandOptions {
  std::string serial;
  SensorAction action = SensorAction::Info;
  int channel = 1;   // 1-based, as on the command line
  int channels = 0;  // 0: max(1, channel)
  std::optional<double> wavelength_nm;
  int count = 1;  // readings for `read`
  bool json = false;
  drivers::pm100::Options meter;
  std::shared_ptr<drivers::Clock> clock;  // null: the system clock
};

// Runs one sensor action and prints its result to `out`. Throws UsageError for a channel or count
// the command line cannot take, DeviceError / Error for the meter's failures (exit 1).
void run_sensor_command(drivers::UsbBus& bus, const SensorCommandOptions& options,
                        std::ostream& out);

}  // namespace gonio::cli
