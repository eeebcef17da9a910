// What `gonio devices` and `gonio stage` do, callable with any UsbBus so that the same logic
// runs against real hardware (LibusbBus), the in-process simulation, or libusb under umockdev.
#pragma once

#include <chrono>
#include <memory>
#include <ostream>
#include <string>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/usb.hpp"

namespace gonio::cli {

// One line per supported device: kind, VID:PID, serial, product. Returns how many were listed.
// A device whose serial cannot be read (no permission) is listed with "?" and the udev hint
// goes to `err`.
int list_devices(drivers::UsbBus& bus, std::ostream& out, std::ostream& err);

struct StageCommand {
  std::string serial;
  std::string action;  // info | home | move | status
  double degrees = 0;  // for move (absolute)
  std::string stage_model = "K10CR1";
  std::chrono::milliseconds timeout{120000};
};

// Runs one stage action and prints its result; throws DeviceError (device missing, timeout,
// limit, ...) or UsageError (unknown action).
void run_stage_command(drivers::UsbBus& bus, const StageCommand& command, std::ostream& out,
                       std::shared_ptr<drivers::Clock> clock = nullptr);

}  // namespace gonio::cli
